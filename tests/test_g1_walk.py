"""The G1 walks forward on its own controller (ZMP preview, pink whole-body IK, inverse-
dynamics feed-forward, DCM ankle stabilizer, leg-kinematics + IMU state), docs/g1.md. Each
walk is 20-24 s of sim time, about 15 s of wall time."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from common.config import SCENARIO_DIR, load_scenario, set_param
from common.g1 import source

pytestmark = [pytest.mark.slow, pytest.mark.composition]

try:
    source.description_dir()
except source.G1Unavailable as exc:  # the guard only: run.py installs the g1 extra
    pytest.skip(str(exc), allow_module_level=True)
pytest.importorskip("pink")

from services.robot_agent.g1.controller import WalkController  # noqa: E402
from services.simulator.humanoid_world import HumanoidWorld  # noqa: E402
from services.simulator.world import make_world  # noqa: E402
from services.simulator.zmp import polygon_margin  # noqa: E402


@dataclass(frozen=True)
class Walk:
    distance: float
    """CoM travel along x, m."""
    fell_at: float | None
    """Sim time of the fall, s (None: no fall)."""
    margins: np.ndarray
    """CoP margin inside the support polygon per tick, m."""
    estimate_error: float
    """Largest |estimated − true| horizontal CoM, m."""


def _walk(changes: dict[str, float]) -> Walk:
    scenario = load_scenario(SCENARIO_DIR / "g1_walk_forward.toml")
    for dotted, value in changes.items():
        scenario = set_param(scenario, dotted, value)
    world = make_world(scenario)
    assert isinstance(world, HumanoidWorld)
    start = world.truth().robots[0]
    pelvis = world.data.qpos[:2]
    ctl = WalkController(scenario, world.readings(1), (float(pelvis[0]), float(pelvis[1])))
    margins, errors, fell_at = [], [], None
    while not ctl.done(world.time):
        cmd = ctl.step(world.readings(1))
        world.command_joints(1, cmd.targets, cmd.torques)
        world.step()
        truth = world.truth().robots[0]
        margins.append(polygon_margin(truth.zmp, truth.support_polygon))
        assert ctl.estimate is not None
        errors.append(float(np.linalg.norm(ctl.estimate.com[:2] - np.array(truth.com[:2]))))
        if truth.fallen:
            fell_at = world.time
            break
    return Walk(
        distance=truth.com[0] - start.com[0],
        fell_at=fell_at,
        margins=np.array(margins),
        estimate_error=max(errors),
    )


@pytest.mark.parametrize(
    "changes",
    [{}, {"g1_walk.step_length": 0.12}, {"g1_walk.single_support_s": 0.9}],
    ids=["nominal", "longer_steps", "slower_swings"],
)
def test_the_g1_walks_2_m_forward_with_the_cop_5_mm_inside_its_feet_on_99_percent_of_ticks(
    changes,
):
    walk = _walk(changes)
    assert walk.fell_at is None
    assert walk.distance >= 2.0
    assert np.mean(walk.margins >= 0.005) >= 0.99
    assert walk.estimate_error < 0.05  # m: leg kinematics + IMU, no truth
