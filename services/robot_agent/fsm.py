"""Synchronization FSM of the local planner (section 7, Fig. 7).

Five states from the relative position error RP_err along the carrying axis (m, positive:
the robots are too far apart, negative: too close):

=====  ==========================  =============================================
state  condition                   footstep modification (leader, follower)
=====  ==========================  =============================================
1      ε1 ≤ RP_err ≤ ε3            none
2      RP_err < ε1  (too close)    leader longer steps, follower shorter
3      RP_err < ε2  (arms limit)   leader longer steps, follower stops
4      RP_err > ε3  (too far)      leader shorter steps, follower longer
5      RP_err > ε4  (arms limit)   leader stops, follower longer steps
=====  ==========================  =============================================

with ε2 < ε1 < 0 < ε3 < ε4 (:class:`common.config.FsmConfig`). The paper's leader is robot 2
(the pair walks along +θ, robot 2 walks backward ahead of robot 1); :func:`step_scale`
generalizes to the pair walking along −θ, where robot 1 leads.

Hysteresis (not in the paper, added so the state does not chatter on a noisy RP_err): a
threshold the current state lies beyond is moved ``hysteresis`` toward state 1, so a state
is left only once RP_err is that far back inside its threshold.
"""

from __future__ import annotations

from dataclasses import dataclass

from common.config import FsmConfig

STATES = (1, 2, 3, 4, 5)


def classify(rp_err: float, eps1: float, eps2: float, eps3: float, eps4: float) -> int:
    """The FSM state of Fig. 7(a) for an RP_err (m) and thresholds (m), without memory."""
    if rp_err < eps2:
        return 3
    if rp_err < eps1:
        return 2
    if rp_err > eps4:
        return 5
    if rp_err > eps3:
        return 4
    return 1


def shifted_thresholds(state: int, cfg: FsmConfig) -> tuple[float, float, float, float]:
    """Thresholds (ε1, ε2, ε3, ε4) seen from ``state``, with hysteresis toward state 1, m."""
    h = cfg.hysteresis
    e1, e2, e3, e4 = cfg.eps1, cfg.eps2, cfg.eps3, cfg.eps4
    # A threshold the current state is beyond must be re-crossed by h to be left.
    if state in (2, 3):
        e1 += h
    if state == 3:
        e2 += h
    if state in (4, 5):
        e3 -= h
    if state == 5:
        e4 -= h
    return e1, e2, e3, e4


@dataclass
class SyncFsm:
    """The synchronization state machine; call :meth:`update` once per tick with RP_err."""

    cfg: FsmConfig
    state: int = 1

    def update(self, rp_err: float) -> int:
        """Next state for the relative position error along the carrying axis (m)."""
        self.state = classify(rp_err, *shifted_thresholds(self.state, self.cfg))
        return self.state

    def reset(self) -> None:
        self.state = 1


def step_scale(state: int, robot: int, along_axis_motion: float, cfg: FsmConfig) -> float:
    """Factor on this robot's step length along the carrying axis in ``state`` (section 7).

    ``along_axis_motion`` is the nominal step displacement along the carrying axis (+θ, from
    robot 1 to robot 2), m: positive means the pair walks toward robot 2, so robot 2 leads
    (the paper's case); negative means robot 1 leads. A factor 0 is a stopped step (the foot
    is put down where it already is, the timing is kept so both robots stay in phase).
    """
    if state == 1 or along_axis_motion == 0.0:
        return 1.0
    leader = 2 if along_axis_motion > 0.0 else 1
    fast, slow = cfg.step_scale_fast, cfg.step_scale_slow
    # (leader, follower) per state, section 7's list.
    table = {2: (fast, slow), 3: (fast, 0.0), 4: (slow, fast), 5: (0.0, fast)}
    lead_scale, follow_scale = table[state]
    return lead_scale if robot == leader else follow_scale
