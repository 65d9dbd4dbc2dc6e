"""A central MPC process killed mid-walk and started again: the pair holds, then walks on.

The launcher stops everything when a service dies (the kill tests in test_end_to_end.py);
here the services run one by one, as under docker compose or by hand, so that the MPC can
be restarted while the rest keep running. The run is judged from the recorder's MCAP.
Slow: about two minutes.
"""

from __future__ import annotations

import itertools
import math
import re
from pathlib import Path

import pytest

from common import config as cfg
from common import messages as m
from services.recorder.analysis import analyse
from services.recorder.reading import iter_run
from tests.conftest import BusEnv, Proc, start_router, wait_for
from tests.deployment import assert_transport_ok

pytestmark = pytest.mark.slow

SERVICES = {
    "recorder": ["-m", "services.recorder", "--rerun", "none"],
    "planner": ["-m", "services.planner"],
    "central_mpc": ["-m", "services.central_mpc"],
    "robot_agent.1": ["-m", "services.robot_agent", "--robot", "1"],
    "robot_agent.2": ["-m", "services.robot_agent", "--robot", "2"],
    "simulator": ["-m", "services.simulator", "--wait-for-plan"],
}


def _start(env: BusEnv, name: str) -> Proc:
    extra = ["--out", str(env.tmp / "runs")] if name == "recorder" else []
    proc = env.spawn(name, *SERVICES[name], *extra)
    with env.bus() as bus:
        wait_for(
            lambda: bus.alive(bus.keys.alive(name)) or not proc.alive(),
            timeout=60,
            what=f"{name} up",
        )
    assert proc.alive(), proc.log()[-3000:]
    return proc


def test_a_restarted_mpc_takes_over_from_the_held_commands_and_the_pair_reaches_the_goal(
    tmp_path: Path,
) -> None:
    """Killed after a minute of walking, when each robot's odometry has drifted ≈ 2.5 cm its
    own way: a fresh MPC that started from the readings stepped the commanded CoMs by that."""
    scenario = cfg.load_scenario()
    env, router = start_router(tmp_path)
    procs = {name: _start(env, name) for name in SERVICES}
    bus = env.bus()
    truth = bus.latest(bus.keys.truth, m.Truth)
    state = bus.latest(bus.keys.state(1), m.RobotState)

    def sim_time() -> float:
        latest = truth.get()
        return -1.0 if latest is None else latest.header.stamp

    try:
        goal = scenario.world.goal
        assert goal is not None
        bus.put(bus.keys.goal, m.Goal(x=goal.x, y=goal.y, yaw=goal.yaw))
        wait_for(lambda: sim_time() >= 60.0, timeout=600, interval=0.2, what="60 s of walking")
        procs["central_mpc"].kill9()
        killed_at = sim_time()
        wait_for(lambda: sim_time() >= killed_at + 1.0, timeout=60, what="1 s without the MPC")
        procs["central_mpc"] = _start(env, "central_mpc")
        restarted_at = sim_time()

        def arrived() -> bool:
            latest = state.get()
            return (
                latest is not None
                and latest.header.stamp > restarted_at + 5.0
                and not latest.walking
                and not latest.reason
            )

        wait_for(arrived, timeout=900, interval=0.5, what="the walk's end")
        took_over = procs["central_mpc"].log()
    finally:
        bus.close()
        for name in ("simulator", "robot_agent.1", "robot_agent.2", "central_mpc", "planner"):
            procs[name].stop()
        procs["recorder"].stop(60)
        router.stop()

    found = re.search(r"msg=recording file=(\S+)", procs["recorder"].log())
    assert found, procs["recorder"].log()[-3000:]
    mcap = Path(found.group(1))
    report = analyse(mcap, keep=True)
    assert report.lost == 0
    commands = [
        m.decode(r.payload, m.ComCmd) for r in iter_run(mcap) if r.key.endswith("/robot/1/com_cmd")
    ]
    # The MPC's gap: the one pause of more than half a second between two commands.
    pairs = itertools.pairwise(commands)
    gaps = [(a, b) for a, b in pairs if b.header.stamp - a.header.stamp > 0.5]
    assert len(gaps) == 1, [(a.header.stamp, b.header.stamp) for a, b in gaps]
    before, after = gaps[0]
    step = math.dist(before.com, after.com)
    stepped = f"the restarted MPC stepped robot 1's CoM by {step * 100:.2f} cm"
    assert step < 1e-3, "\n".join([stepped, *report.lines()])
    assert_transport_ok(report, scenario)
    assert report.fsm_states_seen == {1}, report.lines()  # RP_err within eps1 throughout
    for robot in (1, 2):
        gap = [s for s in report.states[robot] if killed_at + 0.5 < s.header.stamp < restarted_at]
        assert gap and not any(s.walking for s in gap), f"robot {robot} walked without the MPC"
    assert "took over the held CoM references" in took_over, took_over[-3000:]
