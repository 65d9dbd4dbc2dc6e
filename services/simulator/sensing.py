"""The sensor model: what a robot's hardware measures of the MuJoCo state, with its noise.

- joint encoders: the arm joint angles quantized to ``sim.encoder_resolution``, rad; motor
  position errors q_d − q (eq. 28) with the quantized q, rad;
- IMU: MuJoCo's accelerometer (m/s², with gravity) and gyro (rad/s), torso frame, plus
  Gaussian noise ``sim.imu_noise``, ``sim.gyro_noise``;
- odometry: the torso pose x, y (m), yaw (rad) in the robot's own frame (a slip is not seen),
  plus Gaussian noise ``sim.odometry_noise`` and the accumulated drift;
- foot forces: the noise-free normal force per foot (from the measurements) plus Gaussian
  noise ``sim.foot_force_noise``, N, clipped at zero;
- the CoM reference the base holds, once it took a command (its own setpoint, own frame).

The noise is deterministic: the noise of robot i at tick k is drawn from
``numpy.random.default_rng([seed, i, k])``, independent of how often it is read. The odometry
drift grows by ``sim.odometry_drift`` · T (m) per walking tick along a direction seeded per
robot by ``default_rng([seed, i])``.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from common.arrays import Array, IndexArray
from common.config import Scenario
from common.geometry import wrap_angle
from common.messages import Header, Sensors
from common.robot_model import ARM_JOINTS
from services.simulator.scene import WorldIndex, base_addresses
from services.simulator.state import RobotState

NOISE_DRAWS = 10
"""Gaussian draws per robot and tick: IMU acc (3), gyro (3), odometry x, y (2), feet (2)."""

WALKING_SPEED = 1e-3
"""Base speed above which a tick counts as walking for the odometry drift, m/s."""


class SensorModel:
    """Reads each robot's sensors off the MuJoCo state and accumulates its odometry drift.

    Args:
        scenario: the run's configuration (seed, noise levels, encoder resolution, drift, T).
        data: the MuJoCo state, read only.
        index: the scene's element indices.
    """

    def __init__(self, scenario: Scenario, data: mujoco.MjData, index: WorldIndex) -> None:
        self.scenario = scenario
        self.data = data
        self.index = index
        sc = scenario
        self._base_qpos: dict[int, int] = {}
        """qpos address of each robot's x (y, yaw follow)."""
        self._base_dof: dict[int, int] = {}
        """dof address of each robot's x (y, yaw follow)."""
        self._arm_qpos: dict[int, IndexArray] = {}
        """qpos addresses of the arm joints, in ARM_JOINTS order."""
        self._drift_step: dict[int, Array] = {}
        """Odometry drift added per walking tick, m (seeded, fixed direction per robot)."""
        for robot, ri in index.robots.items():
            self._base_qpos[robot], self._base_dof[robot], _ = base_addresses(ri)
            self._arm_qpos[robot] = np.array([ri.arm_qpos[j] for j in ARM_JOINTS], dtype=np.intp)
            angle = np.random.default_rng([sc.sim.seed, robot]).uniform(-np.pi, np.pi)
            self._drift_step[robot] = (
                sc.sim.odometry_drift * sc.model.T * np.array([math.cos(angle), math.sin(angle)])
            )

    def read(
        self,
        robot: int,
        st: RobotState,
        tick: int,
        header: Header,
        foot_forces: dict[str, float],
    ) -> Sensors:
        """Robot ``robot``'s sensors at tick ``tick`` (its state ``st``), noise included.

        ``foot_forces`` is the noise-free normal force per foot, N.
        """
        sim = self.scenario.sim
        ri = self.index.robots[robot]
        d = self.data
        # One draw of standard normals, in the order imu_acc (3), imu_gyro (3), odometry (2),
        # left foot, right foot: the same stream as successive rng.normal(0, sigma, n) calls.
        z = np.random.default_rng([sim.seed, robot, tick]).standard_normal(NOISE_DRAWS)
        z = z.tolist()
        res = sim.encoder_resolution
        q_list = (np.round(d.qpos[self._arm_qpos[robot]] / res) * res).tolist()
        q = dict(zip(ARM_JOINTS, q_list, strict=True))
        targets = st.arm_targets
        errors = {j: targets[j] - qj for j, qj in zip(ARM_JOINTS, q_list, strict=True)}
        a, gy = ri.imu_acc, ri.imu_gyro
        acc = d.sensordata[a : a + 3].tolist()
        gyro = d.sensordata[gy : gy + 3].tolist()
        s_acc, s_gyro, s_odo = sim.imu_noise, sim.gyro_noise, sim.odometry_noise
        b0 = self._base_qpos[robot]
        bx, by, byaw = d.qpos[b0 : b0 + 3].tolist()
        (sx, sy), (dx, dy) = st.slip_offset.tolist(), st.drift.tolist()
        forces = foot_forces
        s_ff = sim.foot_force_noise
        return Sensors(
            header=header,
            robot=robot,
            joint_positions=q,
            motor_position_errors=errors,
            imu_acc=[acc[i] + s_acc * z[i] for i in range(3)],
            imu_gyro=[gyro[i] + s_gyro * z[3 + i] for i in range(3)],
            odometry=[
                bx - sx + dx + s_odo * z[6],
                by - sy + dy + s_odo * z[7],
                wrap_angle(byaw),
            ],
            foot_forces={
                "left": max(0.0, forces["left"] + s_ff * z[8]),
                "right": max(0.0, forces["right"] + s_ff * z[9]),
            },
            com_reference=st.com_ref.tolist() if st.commanded else None,
            rest_delta_xc=st.rest_delta_xc,
            step_offset=st.step_offset,
            steps_ended=st.steps_ended,
        )

    def accumulate_drift(self, robot: int, st: RobotState) -> None:
        """Add one tick's odometry drift to ``st.drift`` if the base is walking."""
        v0 = self._base_dof[robot]
        vx, vy = self.data.qvel[v0 : v0 + 2].tolist()
        if math.hypot(vx, vy) > WALKING_SPEED:
            # a seeded, fixed drift direction per robot; magnitude per second of walking
            st.drift += self._drift_step[robot]
