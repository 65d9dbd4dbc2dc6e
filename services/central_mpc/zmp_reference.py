"""ZMP reference of one robot from its footstep plan, sampled over the horizon (section 8.1).

The reference sits at the middle of the support foot (section 8.1: "keep the ZMP in the
middle of the support foot"). Steps overlap in time during double support; over an overlap
the reference moves from the foot that leaves first to the foot that stays, along a
smoothstep (C¹, zero velocity at both ends); feet that landed together start the transfer
from their middle, feet that stay together end it there. Before the first step and after
the last one it rests between the two first / two last feet. A step counts as a support
over the closed interval [t_start, t_end] (:func:`common.footsteps.in_support_closed`), for
the reference and the support polygon alike.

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

from common.arrays import Array, BoolArray, IndexArray
from common.footsteps import (
    has_landed,
    has_lifted_closed,
    landed_mask,
    lifted_mask_closed,
    steps_in_support_closed,
    support_mask_closed,
)
from common.geometry import foot_corners
from common.messages import Footstep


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
    active = steps_in_support_closed(steps, t)
    if not active:
        by_start = sorted(steps, key=lambda s: s.t_start)
        if not has_landed(by_start[0], t):
            return 0.5 * (_xy(by_start[0]) + _xy(by_start[1]))
        by_end = sorted(steps, key=lambda s: s.t_end)
        if has_lifted_closed(by_end[-1], t):
            return 0.5 * (_xy(by_end[-1]) + _xy(by_end[-2]))
        # a gap in the plan (flight phase does not exist in walking): hold the last foot
        before = [s for s in steps if has_lifted_closed(s, t)]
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
    """Reference at t0 + T, …, t0 + N T (the horizon's k+1…k+N), N×2, m, world.

    Vectorized over the samples and the steps (:func:`zmp_reference_samples`); equal, bit
    for bit, to :func:`zmp_reference_at` at each sample (the reference implementation).
    """
    return zmp_reference_samples(steps, t0 + np.arange(1, N + 1) * T)


def _ranks(*keys: Array) -> IndexArray:
    """Rank of each step in the lexicographic order of ``keys`` (first key first), ties
    broken by list order: the step Python's ``min(..., key=lambda s: keys)`` returns has
    the lowest rank among those considered."""
    order = np.lexsort((np.arange(keys[0].size), *reversed(keys)))
    rank = np.empty(order.size, dtype=np.intp)
    rank[order] = np.arange(order.size)
    return rank


def _argmin_rank(mask: BoolArray, rank: IndexArray) -> IndexArray:
    """Per row, the step of lowest rank among ``mask`` (rows must not be empty)."""
    return np.where(mask, rank, rank.size).argmin(axis=1)


def zmp_reference_samples(steps: Sequence[Footstep], ts: npt.ArrayLike) -> Array:
    """Reference ZMP (x, y), m, world, at each sim time of ``ts`` (s): len(ts)×2.

    The vectorized :func:`zmp_reference_at` (same cases, same tie-breaking — first step
    in list order — and the same floating-point operations, so bit-identical results).
    """
    t = np.asarray(ts, dtype=float).reshape(-1)
    n = len(steps)
    if n == 0:
        raise ValueError("no footsteps: the ZMP reference is undefined")
    if n == 1 or len({id(s) for s in steps}) != n:
        # one step, or the same object listed twice (identity matters in the reference)
        return np.array([zmp_reference_at(steps, float(tk)) for tk in t]).reshape(-1, 2)
    data = np.array([(s.x, s.y, s.t_start, s.t_end) for s in steps], dtype=float)
    xy, t_s, t_e = data[:, :2], data[:, 2], data[:, 3]
    out = np.empty((t.size, 2))
    active = support_mask_closed(t_s, t_e, t[:, None])  # (sample, step)
    n_active = active.sum(axis=1)

    # no step in support: before the first, after the last, or a gap
    none = np.flatnonzero(n_active == 0)
    if none.size:
        by_start = np.argsort(t_s, kind="stable")
        by_end = np.argsort(t_e, kind="stable")
        tn = t[none]
        before_all = ~landed_mask(t_s[by_start[0]], tn)
        after_all = ~before_all & lifted_mask_closed(t_e[by_end[-1]], tn)
        gap = ~before_all & ~after_all
        out[none[before_all]] = 0.5 * (xy[by_start[0]] + xy[by_start[1]])
        out[none[after_all]] = 0.5 * (xy[by_end[-1]] + xy[by_end[-2]])
        if gap.any():  # the step that ended last before t (max t_end, first in list)
            ended = lifted_mask_closed(t_e, tn[gap][:, None])
            out[none[gap]] = xy[_argmin_rank(ended, _ranks(-t_e))]

    one = np.flatnonzero(n_active == 1)
    if one.size:
        out[one] = xy[np.argmax(active[one], axis=1)]

    # double support: from the foot that leaves first to the one that lands last
    two = np.flatnonzero(n_active >= 2)
    if two.size:
        act = active[two]
        lv = _argmin_rank(act, _ranks(t_e, t_s))  # min (t_end, t_start)
        act[np.arange(two.size), lv] = False
        st = _argmin_rank(act, _ranks(-t_s, -t_e))  # max (t_start, t_end) of the others
        x_l, x_s = xy[lv], xy[st]
        mid = 0.5 * (x_l + x_s)
        start = np.where((t_s[st] > t_s[lv])[:, None], x_l, mid)
        end = np.where((t_e[st] > t_e[lv])[:, None], x_s, mid)
        t0, t1 = t_s[st], t_e[lv]
        ramp = t1 > t0
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (t[two] - t0) / (t1 - t0)
        s = np.minimum(1.0, np.maximum(0.0, s))
        w = np.where(ramp, s * s * (3.0 - 2.0 * s), 1.0)[:, None]
        out[two] = (1.0 - w) * start + w * end
    return out


def support_interval_at(
    steps: Sequence[Footstep], t: float, theta: float, foot_length: float, foot_width: float
) -> tuple[Array, Array]:
    """Bounds of the support polygon along the carrying axis θ and across it, m.

    Returns (lower, upper), each (along, lateral): the axis-aligned box of the feet in
    (closed) support at t, in the carrying-axis frame (an outer approximation of the polygon when
    the feet are yawed w.r.t. the axis).
    """
    active = steps_in_support_closed(steps, t)
    if not active:
        by_time = sorted(steps, key=lambda s: abs(0.5 * (s.t_start + s.t_end) - t))
        active = by_time[:2]
    c, s_ = math.cos(theta), math.sin(theta)
    pts = []
    for st in active:
        for px, py in foot_corners(st.x, st.y, st.yaw, foot_length, foot_width):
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
