"""Per-tick cost of the robot agent core (estimation + compliance + FSM + schedule).

Peer measured in the same run: the estimation alone (Pinocchio FK, Jacobians, gravity,
eq. 27 least squares, Kalman filter, mass share). Prints p50/p99 in µs and the ratio.

    python -m benchmarks.bench_agent [--quick]
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

from benchmarks.machine import machine_summary
from common.config import load_scenario
from common.messages import Footstep, Sensors, header
from common.pair import robot_pose
from services.robot_agent.agent import RobotAgent
from services.robot_agent.force import hand_force_least_squares, motor_torques


def _sensors(agent: RobotAgent, tick: int, rng: np.random.Generator, odom: tuple) -> Sensors:
    names = agent.arm.joint_names
    return Sensors(
        header=header(tick / 60.0, tick, "simulator", tick),
        robot=agent.robot,
        joint_positions={n: float(rng.normal(0.0, 0.01)) for n in names},
        motor_position_errors={n: float(rng.normal(0.0, 0.02)) for n in names},
        imu_acc=[0.0, 0.0, 9.81],
        imu_gyro=[0.0, 0.0, 0.0],
        odometry=list(odom),
        foot_forces={"left": 25.0, "right": 25.0},
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="300 ticks instead of 3000")
    args = ap.parse_args(argv)
    n = 300 if args.quick else 3000
    sc = load_scenario()
    rng = np.random.default_rng(0)
    a1, a2 = RobotAgent(1, sc), RobotAgent(2, sc)
    steps = [
        Footstep(
            x=0.8 + 0.02 * k,
            y=0.7,
            yaw=0.0,
            side="left" if k % 2 else "right",
            t_start=0.6 * k,
            t_end=0.6 * (k + 1.3),
        )
        for k in range(400)
    ]
    a1.set_footsteps(steps, 0.0)
    table = (sc.world.start.x, sc.world.start.y, 0.0)
    odom1, odom2 = robot_pose(table, sc.model.L, 1), robot_pose(table, sc.model.L, 2)
    partner = a2.step(_sensors(a2, 0, rng, odom2), None).state
    agent_us, est_us = [], []
    for tick in range(n):
        s = _sensors(a1, tick, rng, odom1)
        partner.header = header(tick / 60.0, tick, "robot_agent.2", tick)
        t0 = time.perf_counter()
        a1.step(s, partner)
        agent_us.append((time.perf_counter() - t0) * 1e6)
        # Peer: the estimation part alone on the same sensors.
        t0 = time.perf_counter()
        q = a1.arm.q_from_dict(s.joint_positions)
        err = a1.arm.q_from_dict(s.motor_position_errors)
        a1.arm.hand_poses(q)
        jl, jr = a1.arm.hand_jacobians(q)
        f = hand_force_least_squares(motor_torques(err, a1.kp), a1.arm.gravity(q), jl, jr, 1e-6)
        a1.observer.update(f)
        a1.mass.update(float(a1.observer.total[2]), float(a1.observer.total_variance[2]))
        est_us.append((time.perf_counter() - t0) * 1e6)
    ag, es = np.array(agent_us[10:]), np.array(est_us[10:])
    print(machine_summary())
    print(f"ticks: {len(ag)}  python {platform.python_version()}")
    for name, v in (("agent tick", ag), ("estimation", es)):
        print(f"{name:14s} p50 {np.percentile(v, 50):8.1f} us  p99 {np.percentile(v, 99):8.1f} us")
    print(f"ratio agent/estimation p50: {np.percentile(ag, 50) / np.percentile(es, 50):.2f}")
    print(f"budget used at 60 Hz (p99): {np.percentile(ag, 99) / (1e6 / 60) * 100:.1f} %")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
