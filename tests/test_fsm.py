"""Synchronization FSM (Fig. 7): states, transitions and hysteresis, table-driven."""

import pytest

from common.config import FsmConfig
from services.robot_agent.fsm import SyncFsm, classify, step_scale

CFG = FsmConfig(eps1=-0.01, eps2=-0.025, eps3=0.01, eps4=0.025, hysteresis=0.003)

# (RP_err sequence in m, expected state after each sample)
SEQUENCES = {
    "small error stays in 1": ([0.0, 0.009, -0.009, 0.0], [1, 1, 1, 1]),
    "too close 1-2-1": ([-0.005, -0.011, -0.012, -0.0085, -0.006], [1, 2, 2, 2, 1]),
    "arms limit close 1-2-3-2-1": (
        [-0.011, -0.026, -0.023, -0.021, -0.008, -0.006],
        [2, 3, 3, 2, 2, 1],
    ),
    "too far 1-4-1": ([0.011, 0.0085, 0.0065], [4, 4, 1]),
    "arms extended 4-5-4-1": ([0.02, 0.026, 0.023, 0.021, 0.0065], [4, 5, 5, 4, 1]),
    "jump 1-3 and 3-1": ([-0.03, 0.0], [3, 1]),
    "jump close to far 3-5": ([-0.03, 0.03], [3, 5]),
}


@pytest.mark.parametrize("name", list(SEQUENCES))
def test_fsm_sequence_visits_expected_states(name):
    rp, expected = SEQUENCES[name]
    fsm = SyncFsm(CFG)
    assert [fsm.update(v) for v in rp] == expected


def test_hysteresis_prevents_chatter_on_noise_around_threshold():
    fsm = SyncFsm(CFG)
    # ±1 mm noise around ε1: enters state 2 once, never leaves while inside the band.
    states = [fsm.update(CFG.eps1 + d) for d in [-0.001, 0.001, -0.001, 0.001, 0.0015, -0.001]]
    assert states == [2] * 6
    # Memoryless classification would chatter on the same samples.
    assert len({classify(CFG.eps1 + d, -0.01, -0.025, 0.01, 0.025) for d in [-0.001, 0.001]}) == 2


@pytest.mark.parametrize(
    ("state", "robot", "motion", "scale"),
    [
        (1, 2, 0.02, 1.0),
        (2, 2, 0.02, CFG.step_scale_fast),  # leader (robot 2) longer steps
        (2, 1, 0.02, CFG.step_scale_slow),  # follower shorter
        (3, 2, 0.02, CFG.step_scale_fast),
        (3, 1, 0.02, 0.0),  # follower stops
        (4, 2, 0.02, CFG.step_scale_slow),
        (4, 1, 0.02, CFG.step_scale_fast),
        (5, 2, 0.02, 0.0),  # leader stops
        (5, 1, 0.02, CFG.step_scale_fast),
        (2, 1, -0.02, CFG.step_scale_fast),  # walking along −θ: robot 1 leads
        (5, 1, -0.02, 0.0),
    ],
)
def test_step_scale_follows_section_7(state, robot, motion, scale):
    assert step_scale(state, robot, motion, CFG) == scale
