"""The G1 walks forward on its own controller (ZMP preview, pink whole-body IK, inverse-
dynamics feed-forward, DCM ankle stabilizer, leg-kinematics + IMU state): research status,
docs/g1.md. One 20 s walk (about 16 s of wall time) shared by the tests."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from common.config import SCENARIO_DIR, load_scenario
from common.g1 import source

pytestmark = pytest.mark.slow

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


@pytest.fixture(scope="module")
def walk() -> Walk:
    scenario = load_scenario(SCENARIO_DIR / "g1_walk_forward.toml")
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


def test_the_g1_walks_1_5_m_forward_without_falling(walk):
    assert walk.fell_at is None
    assert walk.distance > 1.5
    assert walk.estimate_error < 0.05  # m: leg kinematics + IMU, no truth


@pytest.mark.xfail(
    strict=False,
    reason="research (docs/g1.md): the walk reaches about 1.6 of the planned 2.05 m, and the "
    "CoP rides the sole's edge (≥ 5 mm inside on about 60 % of ticks, not 99 %)",
)
def test_the_g1_walks_2_m_with_the_cop_5_mm_inside_its_feet_on_99_percent_of_ticks(walk):
    assert walk.fell_at is None
    assert walk.distance >= 2.0
    assert np.mean(walk.margins >= 0.005) >= 0.99
