"""The contact rule: which footsteps are in support at a time, half-open and closed."""

from __future__ import annotations

import numpy as np

from common.footsteps import (
    has_landed,
    has_lifted,
    has_lifted_closed,
    in_support,
    in_support_closed,
    landed_mask,
    lifted_mask_closed,
    steps_in_support_closed,
    support_mask_closed,
)
from common.messages import Footstep


def _step(side: str, t_start: float, t_end: float) -> Footstep:
    return Footstep(x=0.0, y=0.0, yaw=0.0, side=side, t_start=t_start, t_end=t_end)


def test_a_foot_is_in_support_from_its_landing_until_it_lifts() -> None:
    step = _step("left", 1.0, 2.0)
    assert [in_support(step, t) for t in (0.999, 1.0, 1.5, 1.999)] == [False, True, True, True]
    assert not in_support(step, 2.0)  # the foot lifts at t_end
    assert not in_support(step, 2.5)


def test_a_foot_has_landed_at_t_start_and_lifted_at_t_end() -> None:
    step = _step("left", 1.0, 2.0)
    assert (has_landed(step, 0.999), has_landed(step, 1.0)) == (False, True)
    assert (has_lifted(step, 1.999), has_lifted(step, 2.0)) == (False, True)


def test_one_support_ending_as_the_next_starts_hands_over_in_a_single_instant() -> None:
    first, second = _step("left", 0.0, 1.0), _step("left", 1.0, 2.0)
    for t in (0.5, 1.0, 1.5):
        assert in_support(first, t) + in_support(second, t) == 1


def test_a_step_of_zero_length_is_never_in_support() -> None:
    assert not in_support(_step("left", 1.0, 1.0), 1.0)
    assert in_support_closed(_step("left", 1.0, 1.0), 1.0)


def test_the_closed_support_still_counts_the_foot_at_its_lift_off() -> None:
    step = _step("left", 1.0, 2.0)
    assert in_support_closed(step, 1.0) and in_support_closed(step, 2.0)
    assert not in_support_closed(step, 0.999) and not in_support_closed(step, 2.001)
    assert (has_lifted_closed(step, 2.0), has_lifted_closed(step, 2.001)) == (False, True)


def test_the_closed_steps_in_support_keep_their_order_and_count_both_feet_at_a_lift_off() -> None:
    leaving, staying = _step("left", 0.0, 1.0), _step("right", 0.5, 2.0)
    assert steps_in_support_closed([staying, leaving], 1.0) == [staying, leaving]
    assert steps_in_support_closed([staying, leaving], 1.5) == [staying]
    assert steps_in_support_closed([staying, leaving], 2.5) == []


def test_the_masks_equal_the_rule_step_by_step_at_every_sample() -> None:
    steps = [_step("left", 0.0, 1.0), _step("right", 0.5, 2.0), _step("left", 1.4, 1.4)]
    t_s = np.array([s.t_start for s in steps])
    t_e = np.array([s.t_end for s in steps])
    ts = np.array([-0.5, 0.0, 0.5, 0.7, 1.0, 1.2, 1.4, 2.0, 2.5])
    table = support_mask_closed(t_s, t_e, ts[:, None])
    assert table.shape == (ts.size, len(steps))
    for i, t in enumerate(ts.tolist()):
        assert table[i].tolist() == [in_support_closed(s, t) for s in steps]
        assert landed_mask(t_s, t).tolist() == [has_landed(s, t) for s in steps]
        assert lifted_mask_closed(t_e, t).tolist() == [has_lifted_closed(s, t) for s in steps]
