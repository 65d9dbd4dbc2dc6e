"""Footstep schedule of one robot: nominal steps → sim time, FSM modification, hold/resume.

The planner publishes nominal footsteps timed from t = 0 (path start). The agent runs them
on a *plan clock* p (s): p starts at 0 at ``t0 = stamp + start_delay`` (rounded up to a
control tick, so both agents, which see the same planner stamp, start on the same tick),
then advances with sim time while walking and freezes while holding. A step planned at p_k
happens at sim time ``t + (p_k − p)``.

Steps are *locked* when the plan clock reaches their landing time (``t_start``): their
position is final. A step's support ends when the plan clock reaches its lift-off time
(``t_end``): supports are half-open, [t_start, t_end), as for the simulator's feet
(:func:`common.footsteps.in_support`). The next unlocked step is modified by the
synchronization FSM (section 7): its displacement along the carrying axis from the previous
step is scaled by :func:`services.robot_agent.fsm.step_scale`, by at least
``fsm.correction_step_max`` toward closing the error (a turn's steps have almost no such
displacement to scale), and the change is carried over to every later step (a cumulative
offset), since the aim is to make up the position error for good. The central MPC asks for
the offset that undoes a slip (``ComCmd.step_offset``: half the measured separation offset
δ, services/central_mpc/separation.py): in state 1 the steps move toward it, at most
``fsm.correction_step_max`` per step, and across the carrying axis in every state. So the
FSM's modifications close RP_err while it is out of its thresholds, and once it is back the
feet settle where δ says the real separation of the plan is, not where the FSM's steps left
them: at rest the CoMs part 1/(1 − a1 − a2) times as far as the feet (eqs. 8-9), and RP_err,
read during the steps, is no measure of the feet's error. Every modified footprint is
checked with ``collides`` (the scenario map) and falls back to the unmodified step when it
collides.

A plan ends in settling steps when the pair is out of sync from one tick before its end on
(the FSM not in state 1, or the ``step_offset`` not yet reached; a late slip shows in
RP_err only as the arms give): the final stand lasts ``settle_lead`` longer (the MPC's
preview horizon, so its ZMP reference sees the swings coming), then each foot steps once in
place, moved by the same bounded corrections (:meth:`_settle`), at most
``fsm.settle_rounds_max`` times per plan.

Holding (partner silent or on another plan, stop command, MPC gone) stops the robot with
both feet down as soon as it can: with both feet on the ground (double support) the plan
clock freezes at once, so no foot lifts; with a foot in the air it runs on until that foot
lands and freezes there. A hold therefore takes at most one swing
(``(1 − double_support_ratio) · step_duration``, 0.42 s by default), never a whole step.

Why one file of over 400 lines: the schedule is one state machine (the plan clock, locked
steps, the FSM's and the MPC's corrections, holds, settling) whose parts read and write the
same list of steps; split, they would share that private state across modules.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import msgspec
import numpy as np

from common.arrays import Array
from common.config import FsmConfig, GaitConfig, MpcConfig
from common.footsteps import has_landed, has_lifted
from common.messages import Footstep
from services.robot_agent.fsm import step_scale


def _nominal_xy_of(step: Footstep) -> Array:
    return np.array([step.x, step.y])


def _nominal_xy(step: _Step) -> Array:
    return _nominal_xy_of(step.nominal)


FootCollision = Callable[[float, float, float], bool]
"""(x, y, yaw) of a foot centre in the world frame (m, rad) → the footprint hits an obstacle."""


def carrying_axis(robot: int, foot_yaw: float) -> Array:
    """Unit carrying axis (robot 1 → robot 2) in the world from a foot's yaw (common.pair)."""
    sign = 1.0 if robot == 1 else -1.0  # robot 2 faces θ + π
    return sign * np.array([math.cos(foot_yaw), math.sin(foot_yaw)])


@dataclass
class _Step:
    nominal: Footstep
    """Plan-time step from the planner (times from path start)."""
    xy: Array
    """Position used (nominal + offsets), m, world."""
    t_start: float | None = None
    """Sim time of landing once locked, s."""
    t_end: float | None = None
    """Sim time support ended once past, s."""
    scale: float = 1.0
    modified: bool = False
    settling: bool = False
    """A settling step (in place at the plan's end), not the planner's."""


@dataclass
class FootstepSchedule:
    """Timed, FSM-modified footsteps of ``robot``; call :meth:`advance` every tick."""

    robot: int
    cfg: FsmConfig
    dt: float
    """Control period T, s."""
    collides: FootCollision | None = None
    gait: GaitConfig = field(default_factory=GaitConfig)
    """Step duration and double-support ratio of the settling steps."""
    settle_lead: float = MpcConfig().horizon_s
    """How much longer the final stand lasts before settling steps swing, s (≥ the MPC's
    preview horizon N·T)."""
    _steps: list[_Step] = field(default_factory=list)
    _settled: int = 0
    """Settling rounds this plan has taken."""
    _t0: float | None = None
    _p: float = 0.0
    _t: float | None = None
    _next: int = 0
    _first_open: int = 0
    """Index of the first step whose support has not ended."""
    """Index of the first unlocked step."""
    _offset: Array = field(default_factory=lambda: np.zeros(2))
    """Cumulative world xy offset of the locked modifications, m."""
    _pending: Array = field(default_factory=lambda: np.zeros(2))
    """Tentative increment of the next step (current FSM state), m."""
    _freeze_at: float | None = None
    _rp_err: float | None = None
    """RP_err of the last :meth:`advance`, m (None: unknown)."""
    _target: Array | None = None
    """The MPC's ``step_offset`` at the last :meth:`advance`, m, world (None: none given,
    the FSM's offsets stay as they are)."""
    _checked_cache: dict[tuple[int, float, float], Array] = field(default_factory=dict)
    """Collision-checked positions by (step, offset): a modified plan is checked once."""
    hold_reason: str = ""

    # -- plan ----------------------------------------------------------------------------

    def load(self, nominal: Sequence[Footstep], stamp: float) -> None:
        """New nominal plan (times from path start), published at sim time ``stamp`` (s)."""
        self._steps = [_Step(nominal=s, xy=np.array([s.x, s.y])) for s in nominal]
        self._checked_cache.clear()
        start = stamp + self.cfg.start_delay
        self._t0 = math.ceil(start / self.dt - 1e-9) * self.dt
        self._p, self._t, self._next, self._first_open = 0.0, None, 0, 0
        self._offset = np.zeros(2)
        self._pending = np.zeros(2)
        self._freeze_at = None if not self.hold_reason else 0.0
        self._settled = 0

    def clear(self) -> None:
        """Forget the plan: no steps, the feet stay where they are (a hold stays asked)."""
        self.load([], 0.0)
        self._t0 = None

    @property
    def start_time(self) -> float | None:
        """Sim time the first step's plan clock starts, s."""
        return self._t0

    @property
    def plan_time(self) -> float:
        """Plan clock p, s."""
        return self._p

    @property
    def done(self) -> bool:
        return bool(self._steps) and has_lifted(self._steps[-1].nominal, self._p)

    @property
    def holding(self) -> bool:
        return self._freeze_at is not None

    @property
    def walking(self) -> bool:
        """Steps are being executed (started, not finished, not frozen by a hold)."""
        if not self._steps or self._t0 is None or self._t is None or self._t < self._t0:
            return False
        if self.done:
            return False
        return self._freeze_at is None or self._p < self._freeze_at

    @property
    def locked_count(self) -> int:
        """Steps that have landed (executed or current), by index."""
        return self._next

    @property
    def modified(self) -> bool:
        return bool(np.any(self._offset != 0.0) or np.any(self._pending != 0.0))

    # -- hold / resume -------------------------------------------------------------------

    def hold(self, reason: str) -> None:
        """Stop with both feet down — now in double support, else at the swing foot's
        landing — and stay there until :meth:`resume`."""
        self.hold_reason = reason
        if self._freeze_at is None:
            nxt = self._next
            if nxt >= len(self._steps) or self._foot_down(nxt):
                self._freeze_at = self._p  # both feet down: lift neither
            else:
                self._freeze_at = max(self._steps[nxt].nominal.t_start, self._p)

    def _foot_down(self, k: int) -> bool:
        """The foot of step ``k`` has not lifted yet to swing there at the plan clock p: that
        foot's previous support (the initial stance is a step) is not over. False if the foot
        has no previous support."""
        side = self._steps[k].nominal.side
        for prev in reversed(self._steps[:k]):
            if prev.nominal.side == side:
                return not has_lifted(prev.nominal, self._p)
        return False

    def resume(self) -> None:
        self.hold_reason = ""
        self._freeze_at = None

    # -- tick ----------------------------------------------------------------------------

    def advance(
        self,
        t: float,
        fsm_state: int,
        rp_err: float | None = None,
        step_offset: Sequence[float] | None = None,
    ) -> None:
        """Move the plan clock to sim time ``t`` (s), lock landed steps, modify the next one.

        ``rp_err`` (m, along the carrying axis; None: unknown) bounds the modification: a
        step adds no more separation than this robot's half of the error still needs, once
        the modifications already planned but not yet walked are counted
        (:meth:`_bounded`). ``step_offset`` (m, world; None: none) is the MPC's offset the
        steps move toward (:meth:`_stepped_toward`).
        """
        self._rp_err = rp_err
        self._target = None if step_offset is None else np.asarray(step_offset, dtype=float)
        if self._t0 is None:
            self._t = t
            return
        if t >= self._t0 - 1e-9:
            elapsed = t - max(self._t0, self._t if self._t is not None else self._t0)
            p = self._p + max(0.0, elapsed)
            if self._freeze_at is not None:
                p = min(p, max(self._freeze_at, self._p))
            self._p = p
        self._t = t
        if self._settle_due(fsm_state):
            self._settle()
        # Tentative modification of the next step, from the FSM state now.
        self._pending = self._increment(self._next, fsm_state)
        started = t >= self._t0 - 1e-9
        while (
            started
            and self._next < len(self._steps)
            and has_landed(self._steps[self._next].nominal, self._p)
        ):
            step = self._steps[self._next]
            step.xy = self._checked(step.nominal, self._offset + self._pending)
            step.modified = bool(np.any(step.xy != [step.nominal.x, step.nominal.y]))
            self._offset = step.xy - [step.nominal.x, step.nominal.y]
            step.t_start = t - (self._p - step.nominal.t_start)
            self._next += 1
            self._pending = self._increment(self._next, fsm_state)
        for step in self._steps[self._first_open : self._next]:
            if step.t_end is None and has_lifted(step.nominal, self._p):
                step.t_end = t - (self._p - step.nominal.t_end)
        while self._first_open < self._next and self._steps[self._first_open].t_end is not None:
            self._first_open += 1

    def _increment(self, k: int, fsm_state: int) -> Array:
        """Offset change of step k, m, world: in state 1, toward the MPC's ``step_offset``
        (:meth:`_stepped_toward`); in states 2-5, (scale − 1) × its displacement along the
        carrying axis, at least ``fsm.correction_step_max`` toward closing RP_err
        (:meth:`_at_least_a_correction`), and across it toward the ``step_offset``
        (:meth:`_stepped_aside`)."""
        if k == 0 or k >= len(self._steps):
            return np.zeros(2)
        cur, prev = self._steps[k].nominal, self._steps[k - 1].nominal
        axis = carrying_axis(self.robot, cur.yaw)
        if fsm_state == 1:
            return self._stepped_toward()
        aside = self._stepped_aside(axis)
        # A settling step is in place: it has no displacement of its own to scale.
        moved = [cur.x - prev.x, cur.y - prev.y]
        along = 0.0 if self._steps[k].settling else float(np.dot(moved, axis))
        scale = step_scale(fsm_state, self.robot, along, self.cfg)
        scaled = self._at_least_a_correction((scale - 1.0) * along * axis, axis)
        return self._bounded(scaled, axis) + aside

    def _at_least_a_correction(self, increment: Array, axis: Array) -> Array:
        """The FSM's scaled change ``increment`` (m, world, along ``axis``), or
        ``fsm.correction_step_max`` toward closing this robot's half of RP_err where that
        closes more (:meth:`_bounded` then cuts either to what is needed).

        The paper's scales change a step's length along the carrying axis, so a step with
        little of it — a turn's, whose feet mostly rotate, or a settling step in place — has
        almost nothing to change, and RP_err would wait for the walk to straighten out while
        the coupled model's rest gain (eqs. 8-9) grows it past the next threshold. RP_err
        unknown: the scaled change alone.
        """
        if self._rp_err is None:
            return increment
        closing = math.copysign(1.0, self._need_along(axis)) * self._separating(axis)
        if float(np.dot(increment, closing)) >= self.cfg.correction_step_max:
            return increment
        return self.cfg.correction_step_max * closing

    def _separating(self, axis: Array) -> Array:
        """The direction in which this robot's foot moving adds to the pair's separation."""
        return axis if self.robot == 2 else -axis

    def _need_along(self, axis: Array) -> float:
        """Separation this robot's coming steps still have to add, m: its half of −RP_err
        less what its planned but not yet walked offsets add (0 if RP_err is unknown)."""
        if self._rp_err is None:
            return 0.0
        planned = float(np.dot(self._offset - self._walked(), self._separating(axis)))
        return -0.5 * self._rp_err - planned

    def _settle_due(self, fsm_state: int) -> bool:
        """The plan is one tick from its end or past it, out of sync, with settling rounds
        left."""
        if (
            not self._steps
            or self._freeze_at is not None
            or self._settled >= self.cfg.settle_rounds_max
            or self._next < len(self._steps)
        ):
            return False
        if self._p < self._steps[-1].nominal.t_end - self.dt - 1e-9:
            return False
        off_target = (
            0.0 if self._target is None else float(np.linalg.norm(self._target - self._offset))
        )
        return fsm_state != 1 or off_target > 1e-3

    def _settle(self) -> None:
        """Stand ``settle_lead`` longer, then step each foot once in place: the foot that
        landed first lifts, lands (1 − r)·Ts later, the other follows one Ts after it, and
        both stand Ts (r = gait.double_support_ratio, Ts = gait.step_duration)."""
        ts, r = self.gait.step_duration, self.gait.double_support_ratio
        first, second = self._steps[-2], self._steps[-1]
        lift = max(first.nominal.t_end, self._p) + self.settle_lead
        end = lift + ts + (1.0 - r) * ts + ts
        first.nominal = msgspec.structs.replace(first.nominal, t_end=lift)
        second.nominal = msgspec.structs.replace(second.nominal, t_end=lift + ts)
        # Past the plan's end the final stance is open again: its feet never left the floor.
        first.t_end = second.t_end = None
        self._first_open = min(self._first_open, len(self._steps) - 2)
        for prev, land in ((first, lift + (1.0 - r) * ts), (second, lift + ts + (1.0 - r) * ts)):
            step = msgspec.structs.replace(prev.nominal, t_start=land, t_end=end)
            self._steps.append(_Step(nominal=step, xy=_nominal_xy_of(step), settling=True))
        self._checked_cache.clear()  # keyed by the nominal steps' ids, two of which changed
        self._settled += 1

    def _stepped_toward(self) -> Array:
        """The move toward the MPC's ``step_offset`` from the locked steps' offset, at most
        ``fsm.correction_step_max`` long, m, world (none without one)."""
        if self._target is None:
            return np.zeros(2)
        need = self._target - self._offset
        length = float(np.linalg.norm(need))
        cap = self.cfg.correction_step_max
        return need if length <= cap else need * (cap / length)

    def _stepped_aside(self, axis: Array) -> Array:
        """The part across ``axis`` of the move toward the MPC's ``step_offset``, from the
        locked steps' offset, at most ``fsm.correction_step_max``, m, world (none without
        one)."""
        if self._target is None:
            return np.zeros(2)
        across = np.array([-axis[1], axis[0]])
        need = float(np.dot(self._target - self._offset, across))
        cap = self.cfg.correction_step_max
        return float(np.clip(need, -cap, cap)) * across

    def _bounded(self, increment: Array, axis: Array) -> Array:
        """``increment`` (m, world) cut to what closes RP_err and no more.

        A modified step moves the ZMP reference at once, but the CoMs, and so the measured
        RP_err, follow only as the robots walk onto it: an FSM that keeps modifying until
        RP_err is back overshoots by the steps modified meanwhile, and with scale factors
        whose change per step exceeds the thresholds' band it never settles. So each robot
        takes half of the remaining error, −RP_err minus the separation its own planned but
        not yet supported modifications add (the partner mirrors it), the paper's scales
        (``fsm.step_scale_fast``/``_slow``) bounding how much one step may take.
        """
        if self._rp_err is None or not np.any(increment):
            return increment
        effect = float(np.dot(increment, self._separating(axis)))
        need = self._need_along(axis)
        if effect * need <= 0.0:
            return np.zeros(2)  # what is planned already closes the error
        return increment * min(1.0, abs(need) / abs(effect))

    def _walked(self) -> Array:
        """The offset of the step in support now: what the CoM already walked onto, m."""
        support = self._steps[min(self._first_open, self._next - 1)] if self._next else None
        return np.zeros(2) if support is None else support.xy - _nominal_xy(support)

    def _checked(self, nominal: Footstep, offset: Array) -> Array:
        """Position nominal + offset, or a fallback that does not collide (then the nominal)."""
        base = np.array([nominal.x, nominal.y])
        if self.collides is None or not np.any(offset):
            return base + offset  # unmodified: the planner checked its own steps
        key = (id(nominal), float(offset[0]), float(offset[1]))
        cached = self._checked_cache.get(key)
        if cached is not None:
            return cached
        xy = base  # the planner's own step, if every modification collides
        for cand in (offset, self._offset):
            trial = base + cand
            if not self.collides(float(trial[0]), float(trial[1]), nominal.yaw):
                xy = trial
                break
        if len(self._checked_cache) > 100_000:
            self._checked_cache.clear()
        self._checked_cache[key] = xy
        return xy

    # -- output --------------------------------------------------------------------------

    def footsteps(self) -> list[Footstep]:
        """Current and upcoming steps in sim time, modified (support not yet ended)."""
        if self._t0 is None or not self._steps:
            return []
        t = self._t if self._t is not None else self._t0
        # Before the start, sim time = t0 + plan time.
        now_p, now_t = (self._p, t) if t >= self._t0 else (0.0, self._t0)
        out: list[Footstep] = []
        # The swing source: a foot whose last landed step has ended is in the air (or the
        # plan is over). Its ended step is published too, so the simulator interpolates the
        # swing from where the foot lifted off (services.simulator.feet.foot_pose) and keeps
        # it there after the last step. Without it the simulator saw no earlier step of that
        # foot and put it back at its rest pose (the start stance), in contact, for the whole
        # swing: wrong feet, wrong support polygon and foot forces. The ZMP reference ignores
        # it (only steps in support at t count there).
        last_landed: dict[str, int] = {}
        for k in range(self._next):
            last_landed[self._steps[k].nominal.side] = k
        for k in sorted(last_landed.values()):
            step = self._steps[k]
            if step.t_end is not None and step.t_start is not None:
                out.append(
                    Footstep(
                        x=float(step.xy[0]),
                        y=float(step.xy[1]),
                        yaw=step.nominal.yaw,
                        side=step.nominal.side,
                        t_start=float(step.t_start),
                        t_end=float(step.t_end),
                    )
                )
        upcoming = self._offset + self._pending
        for k in range(self._first_open, len(self._steps)):
            step = self._steps[k]
            n = step.nominal
            if step.t_end is not None:
                continue
            if k < self._next:
                xy, t_start = step.xy, step.t_start if step.t_start is not None else now_t
            else:
                t_start = now_t + (n.t_start - now_p)
                if t_start > now_t + self.cfg.publish_horizon:
                    break
                xy = self._checked(n, upcoming)
            t_end = now_t + (max(n.t_end, now_p) - now_p)
            if self._freeze_at is not None and not has_lifted(n, self._freeze_at):
                # Holding: support lasts at least until the next planning tick.
                t_end = max(t_end, now_t + self.dt)
            out.append(
                Footstep(
                    x=float(xy[0]),
                    y=float(xy[1]),
                    yaw=n.yaw,
                    side=n.side,
                    t_start=float(t_start),
                    t_end=float(t_end),
                )
            )
        return out
