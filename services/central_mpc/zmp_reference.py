"""ZMP reference of one robot from its footstep plan, sampled over the horizon (section 8.1).

The reference sits at the middle of the support foot (section 8.1: "keep the ZMP in the
middle of the support foot"). Steps overlap in time during double support; over an overlap
the reference moves from the foot that leaves first to the foot that stays, along a
smoothstep (C¹, zero velocity at both ends); feet that landed together start the transfer
from their middle, feet that stay together end it there. Before the first step and after
the last one it rests between the two first / two last feet.

Also here: :class:`ReferenceOffset`, the Fig. 14 fix — shift the reference by a detected
position error at once instead of waiting for the preview window to reach re-planned steps.
All positions are world frame, m; times are sim time, s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from common.messages import Footstep

Array = npt.NDArray[np.float64]


def _smoothstep(s: float) -> float:
    s = min(1.0, max(0.0, s))
    return s * s * (3.0 - 2.0 * s)


def _xy(step: Footstep) -> Array:
    return np.array([step.x, step.y])


def zmp_reference_at(steps: Sequence[Footstep], t: float) -> Array:
    """Reference ZMP (x, y), m, world, at sim time t."""
    if not steps:
        raise ValueError("no footsteps: the ZMP reference is undefined")
    if len(steps) == 1:
        return _xy(steps[0])
    active = [s for s in steps if s.t_start <= t <= s.t_end]
    if not active:
        by_start = sorted(steps, key=lambda s: s.t_start)
        if t < by_start[0].t_start:
            return 0.5 * (_xy(by_start[0]) + _xy(by_start[1]))
        by_end = sorted(steps, key=lambda s: s.t_end)
        if t > by_end[-1].t_end:
            return 0.5 * (_xy(by_end[-1]) + _xy(by_end[-2]))
        # a gap in the plan (flight phase does not exist in walking): hold the last foot
        before = [s for s in steps if s.t_end < t]
        return _xy(max(before, key=lambda s: s.t_end))
    if len(active) == 1:
        return _xy(active[0])
    # double support: from the foot that leaves first to the one that lands last
    leaving = min(active, key=lambda s: (s.t_end, s.t_start))
    staying = max((s for s in active if s is not leaving), key=lambda s: (s.t_start, s.t_end))
    mid = 0.5 * (_xy(leaving) + _xy(staying))
    # feet that landed together (initial stance) start from their middle; feet that stay
    # together (final stance) end in their middle
    start = _xy(leaving) if staying.t_start > leaving.t_start else mid
    end = _xy(staying) if staying.t_end > leaving.t_end else mid
    t0, t1 = staying.t_start, leaving.t_end
    w = 1.0 if t1 <= t0 else _smoothstep((t - t0) / (t1 - t0))
    return (1.0 - w) * start + w * end


def zmp_reference(steps: Sequence[Footstep], t0: float, T: float, N: int) -> Array:
    """Reference at t0 + T, …, t0 + N T (the horizon's k+1…k+N), N×2, m, world."""
    return np.array([zmp_reference_at(steps, t0 + (j + 1) * T) for j in range(N)])


def support_interval_at(
    steps: Sequence[Footstep], t: float, theta: float, foot_length: float, foot_width: float
) -> tuple[Array, Array]:
    """Bounds of the support polygon along the carrying axis θ and across it, m.

    Returns (lower, upper), each (along, lateral): the axis-aligned box of the feet in
    contact at t, in the carrying-axis frame (an outer approximation of the polygon when
    the feet are yawed w.r.t. the axis).
    """
    active = [s for s in steps if s.t_start <= t <= s.t_end]
    if not active:
        by_time = sorted(steps, key=lambda s: abs(0.5 * (s.t_start + s.t_end) - t))
        active = by_time[:2]
    c, s_ = math.cos(theta), math.sin(theta)
    pts = []
    for st in active:
        cy, sy = math.cos(st.yaw), math.sin(st.yaw)
        for dl in (-0.5, 0.5):
            for dw in (-0.5, 0.5):
                px = st.x + cy * dl * foot_length - sy * dw * foot_width
                py = st.y + sy * dl * foot_length + cy * dw * foot_width
                pts.append((c * px + s_ * py, -s_ * px + c * py))
    p = np.array(pts)
    return p.min(axis=0), p.max(axis=0)


@dataclass
class ReferenceOffset:
    """Fig. 14: the reference shift of one robot after detected position errors.

    A detected error (measured minus predicted CoM, m, world) shifts, at once, the
    reference of every footstep already planned when it was detected (t_start before the
    detection time plus the horizon); steps that start later are taken as re-planned from
    the measured position and are not shifted.
    """

    events: list[tuple[float, Array]] = field(default_factory=list)
    """(cutoff sim time, shift m world) per detection."""

    def add(self, error: npt.ArrayLike, t: float, horizon_s: float) -> None:
        self.events.append((t + horizon_s, np.asarray(error, dtype=float)[:2].copy()))

    def shift_for(self, step: Footstep) -> Array:
        """Total shift applied to one footstep, m, world."""
        out = np.zeros(2)
        for cutoff, err in self.events:
            if step.t_start <= cutoff:
                out += err
        return out

    def apply(self, steps: Sequence[Footstep]) -> list[Footstep]:
        """The footsteps with the shift applied (new objects; input unchanged)."""
        if not self.events:
            return list(steps)
        out = []
        for st in steps:
            d = self.shift_for(st)
            out.append(
                Footstep(
                    x=st.x + float(d[0]),
                    y=st.y + float(d[1]),
                    yaw=st.yaw,
                    side=st.side,
                    t_start=st.t_start,
                    t_end=st.t_end,
                )
            )
        return out
