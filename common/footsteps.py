"""Which footsteps are in support at a time: the contact rule, for every service.

A footstep (:class:`common.messages.Footstep`) is the support interval of one foot at
(x, y, yaw): the foot lands at ``t_start`` and lifts at ``t_end`` (s, on any one clock:
sim time, or the agent's plan clock). A foot is down from ``t_start`` on under both
conventions here; they differ only at the instant ``t_end``.

**Half-open, [t_start, t_end)** (:func:`in_support`, :func:`has_lifted`): the foot lifts
exactly at ``t_end``, so at that instant it bears no weight and its support is over. The
simulator's feet (services/simulator/feet.py: pose and contact) and the agent's schedule
(services/robot_agent/schedule.py: locking, end of support, hold) use it, so the agent
ends a support on the tick the simulated foot leaves the ground. Half-open intervals tile a
timeline: when one support ends as the next starts, exactly one of the two is in support at
the shared instant. A step with ``t_start == t_end`` is never in support.

**Closed, [t_start, t_end]** (:func:`in_support_closed`, :func:`has_lifted_closed`, and
their masks): the MPC's ZMP reference and support polygon
(services/central_mpc/zmp_reference.py) use it, both the same, so they count the same feet
at every horizon sample. A sample on a lift-off instant is the last sample of the double
support that ends there: the transfer has reached its end (the reference is on the staying
foot) and the ZMP bound is still the box of both feet; it shrinks to the staying foot from
the next instant. At a plan's last lift-off the reference is still on the last foot; after
it, it rests between the last two. The half-open rule there would tighten the ZMP bound at
every lift-off sample and move the reference at a plan's last lift-off, so the MPC keeps
the closed one.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from common.arrays import Array, BoolArray
from common.messages import Footstep


def has_landed(step: Footstep, t: float) -> bool:
    """The foot of ``step`` has landed on it by time ``t`` (s): ``t_start <= t`` (both
    conventions)."""
    return step.t_start <= t


def in_support(step: Footstep, t: float) -> bool:
    """The foot of ``step`` bears weight on it at time ``t`` (s), half-open:
    ``t_start <= t < t_end``."""
    return step.t_start <= t < step.t_end


def has_lifted(step: Footstep, t: float) -> bool:
    """The support of ``step`` is over at time ``t`` (s), half-open: ``t_end <= t`` (the
    foot lifts at ``t_end``)."""
    return step.t_end <= t


def in_support_closed(step: Footstep, t: float) -> bool:
    """``step`` counts as a support at time ``t`` (s), closed: ``t_start <= t <= t_end``."""
    return step.t_start <= t <= step.t_end


def has_lifted_closed(step: Footstep, t: float) -> bool:
    """The (closed) support of ``step`` is over at time ``t`` (s): ``t_end < t``."""
    return step.t_end < t


def steps_in_support_closed(steps: Iterable[Footstep], t: float) -> list[Footstep]:
    """The footsteps of ``steps`` in closed support at time ``t`` (s), in their order."""
    return [s for s in steps if in_support_closed(s, t)]


def landed_mask(t_start: Array | float, ts: Array | float) -> BoolArray:
    """:func:`has_landed`, element-wise over broadcast arrays of landing times and times, s."""
    return np.less_equal(t_start, ts)


def support_mask_closed(t_start: Array, t_end: Array, ts: Array) -> BoolArray:
    """:func:`in_support_closed`, element-wise over broadcast arrays, s.

    With the steps' times as rows (n,) and the sample times as a column (k, 1) it is the
    (sample, step) table of which steps count as supports at each sample.
    """
    return np.less_equal(t_start, ts) & np.less_equal(ts, t_end)


def lifted_mask_closed(t_end: Array | float, ts: Array | float) -> BoolArray:
    """:func:`has_lifted_closed`, element-wise over broadcast arrays of lift-off times and
    times, s."""
    return np.less(t_end, ts)
