"""Each failure class the standard campaign found and the controllers fixed, from the trial
that showed it (campaign seed 0, ``campaigns/standard.toml``; docs/robustness.md).

Each trial runs in the composition exactly as ``tandem campaign`` runs it, and is scored the
same way (:mod:`campaign.outcome`): it must succeed, and the figure that made it fail must be
back within bounds.
"""

from __future__ import annotations

import pytest

from campaign.spec import CAMPAIGN_DIR, load_spec
from campaign.trial import run_trial

pytestmark = [pytest.mark.slow, pytest.mark.composition]

STANDARD = CAMPAIGN_DIR / "standard.toml"


def _row(trial: int) -> dict:
    return run_trial(load_spec(STANDARD), 0, trial).row


@pytest.mark.timeout(900)
def test_late_slips_before_the_plans_end_end_in_sync_trial_23() -> None:
    """Class fsm_stuck: slips of 1.2 and 2.5 cm 1.6 s and 0.9 s before the plan's end; the
    settling steps toward the MPC's ``step_offset`` put the feet where δ says, and both
    FSMs end in state 1."""
    row = _row(23)
    assert row["success"] == 1, row["failures"]
    assert (row["fsm_final_1"], row["fsm_final_2"]) == (1, 1)


@pytest.mark.timeout(900)
def test_slips_across_the_axis_under_a_heavy_unknown_load_end_on_heading_trial_48() -> None:
    """Class goal_missed: with 1.74 kg unknown to the model, slips of 0.7 and 2.5 cm with a
    part across the carrying axis turn the table against its heading, which nothing along
    the axis undoes; the steps aside (half of δ's lateral part each) turn it back, well
    inside the 0.05 rad tolerance."""
    row = _row(48)
    assert row["success"] == 1, row["failures"]
    assert row["goal_error_rad"] < 0.01, row["goal_error_rad"]


@pytest.mark.timeout(900)
def test_a_sensor_dropout_is_not_read_as_a_position_error_trial_226() -> None:
    """Robot 1's sensors drop out for 4 ticks mid-walk (one more than ``mpc.stale_ticks``).
    The MPC feeds each state's reading once, so the state read again over the dropout is
    not compared with a state predicted ticks later; the CoM command does not jump back and
    forth, and the measured ZMP stays inside the support polygon on every tick."""
    row = _row(226)
    assert row["success"] == 1, row["failures"]
    assert (row["zmp_in_support_1"], row["zmp_in_support_2"]) == (1.0, 1.0)
