"""The central MPC's safety policy: one tick of control on a :class:`CentralMpc`, no bus.

Given a tick, both robots' states and footsteps (of the tick the lockstep rule reads,
:mod:`common.lockstep`) and which agents are alive, :meth:`Supervisor.tick` decides what
the pair does and does it:

- **walk**: both robots' footsteps known, no fault, no user stop: :meth:`CentralMpc.step`;
- **stand**: no fault and a robot without footsteps (no plan yet, or the plan is done):
  :meth:`CentralMpc.stand`, which keeps the MPC's state for the next walk;
- **user hold**: either robot's state has ``stop_requested`` set. The agents hold from the
  tick after either state says so, and the states read here are of that tick before, so
  the MPC holds on the same tick as the agents. :meth:`CentralMpc.stand` with
  ``safe_stop``: the readings feed the state's drift estimate, as a stand does;
- **fault hold**: an agent's liveliness gone, no state from a robot yet, a robot silent
  for more than ``mpc.stale_ticks`` ticks (one tick behind is on time), or a failed solve.
  :meth:`CentralMpc.hold` on the MPC's state alone (a reading may be missing or stale), or,
  before there is a state, on the first readings, latched;
- **take-over**: a fresh controller (its process just started) whose robots' bases already
  hold CoM references (``RobotState.com_reference``, the last commands of the MPC before):
  it continues from those references (:meth:`CentralMpc.start_from_references`), not from
  the odometry, which drifts each robot its own way while walking.

Each robot's reading (its state's CoM and table pose) feeds the MPC's state once: a tick
that reads a state already fed (the robot's sensors dropped out for a tick or more, within
``mpc.stale_ticks``; the second tick of a run, which reads the first's states again) passes
none for that robot, whose state then predicts on. Fed again, the reading would be compared
with a state predicted ticks later, and the robot's walk since then would show as a sudden
position error: the commanded CoM jumps back, and on the next new reading forward, and the
measured ZMP leaves the support polygon on those ticks.

A hold keeps the MPC's state, so control resumes from where the pair was held; re-reading
the odometry every held tick would make the robots chase their own estimate. Every hold is
a typed :class:`SafeStop`. An episode runs from a hold to the next walk or stand; its first
held tick, and a change of kind or culprit within it, carries the stop as ``report``, so the
caller says why once per episode.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from common import messages as m
from common.geometry import Pose2
from services.central_mpc.controller import CentralMpc
from services.central_mpc.outputs import ComCommand, PlanData

StopKind = Literal["user", "stale", "liveliness", "no_state", "solver"]
"""Why the pair holds: a user stop, a silent robot, an agent's liveliness gone, no state
from a robot yet, a failed solve (or a control error)."""

Mode = Literal["walk", "stand", "hold"]


@dataclass(frozen=True)
class SafeStop:
    """Why the MPC holds the pair on a tick."""

    kind: StopKind
    robot: int | None
    """The robot whose input caused it (1 or 2), None for a user stop or a solver failure."""
    reason: str
    """In words, for logs and the error topic."""

    def same_episode(self, other: SafeStop | None) -> bool:
        """The same kind of stop, of the same culprit (the reason's numbers may change)."""
        return other is not None and (self.kind, self.robot) == (other.kind, other.robot)


@dataclass(frozen=True)
class TickControl:
    """What one tick of the supervisor did."""

    mode: Mode
    commands: tuple[ComCommand, ComCommand] | None
    """Both robots' CoM commands for the next tick; None: nothing is known to hold yet
    (no state and no reading of both robots), so nothing goes out."""
    plan: PlanData | None = None
    """The solved horizon (walk only)."""
    stop: SafeStop | None = None
    """Why the pair holds (hold only)."""
    report: SafeStop | None = None
    """``stop`` on the first tick of its episode that holds, else None."""
    resumed: SafeStop | None = None
    """The episode this tick's walk or stand ends, else None."""
    took_over: tuple[list[float], list[float]] | None = None
    """The CoM references (x, y, m, world) of robots 1 and 2 a fresh controller took over
    on this tick, else None."""


class Supervisor:
    """The safety policy around one :class:`CentralMpc` (see the module docstring)."""

    def __init__(self, mpc: CentralMpc) -> None:
        self.mpc = mpc
        """The controller; a caller may swap it for one that took its state (new
        parameters)."""
        self.held: tuple[ComCommand, ComCommand] | None = None
        """The commands of the last hold, until control runs again."""
        self.episode: SafeStop | None = None
        """The stop the last hold reported, until a walk or a stand ends it."""
        self._fed: dict[int, int] = {}
        """Each robot's tick of the newest state whose reading fed the MPC's state."""

    def tick(
        self,
        stamp: float,
        tick: int,
        states: dict[int, m.RobotState],
        footsteps: dict[int, list[m.Footstep]],
        alive: dict[int, bool],
    ) -> TickControl:
        """One tick of control at sim time ``stamp`` (s): each robot's state (absent: none
        yet) and footsteps (empty: none), and whether each agent's liveliness is up."""
        fault = self._fault(tick, states, alive)
        took_over = self._take_over(states)
        user = next((s.stop_requested for s in states.values() if s.stop_requested), "")
        if fault is None and not (footsteps.get(1) and footsteps.get(2)):
            self.held = None
            com1, com2 = self._new_reading(states[1]), self._new_reading(states[2])
            commands = self.mpc.stand(com1, com2, stamp, mass=_carried_mass(states))
            resumed, self.episode = self.episode, None
            return TickControl("stand", commands, resumed=resumed, took_over=took_over)
        if fault is None and not user:
            s1, s2 = states[1], states[2]
            com1, com2 = self._new_reading(s1), self._new_reading(s2)
            out = self.mpc.step(
                com1,
                com2,
                footsteps[1],
                footsteps[2],
                _carried_mass(states),
                stamp,
                None if com1 is None else s1.com_vel,
                None if com2 is None else s2.com_vel,
                _pose(s1.object_pose, s2.object_pose) if None not in (com1, com2) else None,
            )
            self.held = None
            if not out.plan.safe_stop and _finite(out.commands):
                resumed, self.episode = self.episode, None
                return TickControl(
                    "walk", out.commands, plan=out.plan, resumed=resumed, took_over=took_over
                )
            why = out.plan.status if out.plan.safe_stop else "non-finite CoM command"
            fault = SafeStop("solver", None, f"solver failed on tick {tick}: {why}")
        if fault is None:
            return self._hold(stamp, states, SafeStop("user", None, user), took_over)
        return self._hold(stamp, states, fault, took_over)

    def fail(self, stamp: float, states: dict[int, m.RobotState], error: Exception) -> TickControl:
        """A tick whose control raised ``error``: hold, as on a failed solve."""
        return self._hold(stamp, states, SafeStop("solver", None, f"control failed: {error!r}"))

    def _fault(
        self, tick: int, states: dict[int, m.RobotState], alive: dict[int, bool]
    ) -> SafeStop | None:
        """The input fault that makes tick ``tick`` unsafe, robot 1's first, or None."""
        stale_ticks = self.mpc.cfg.stale_ticks
        for i in (1, 2):
            if not alive[i]:
                return SafeStop("liveliness", i, f"robot_agent.{i} liveliness lost")
            if i not in states:
                return SafeStop("no_state", i, f"no state from robot {i} yet")
            silent = tick - 1 - states[i].header.tick  # one tick behind is on time
            if silent > stale_ticks:
                return SafeStop("stale", i, f"robot {i} silent for {silent} ticks")
        return None

    def _new_reading(self, state: m.RobotState) -> list[float] | None:
        """``state``'s CoM reading if no tick fed it to the MPC's state yet (it is fed now),
        else None."""
        if state.header.tick <= self._fed.get(state.robot, -1):
            return None
        self._fed[state.robot] = state.header.tick
        return state.com

    def _take_over(self, states: dict[int, m.RobotState]) -> tuple[list[float], list[float]] | None:
        """A fresh controller with robots whose bases hold CoM references: start from them.
        At a run's start the bases hold none yet, and the first readings start the state."""
        if self.mpc.has_state or len(states) < 2:
            return None
        refs = states[1].com_reference, states[2].com_reference
        if refs[0] is None or refs[1] is None:
            return None
        self.mpc.start_from_references(refs, [states[i].com for i in (1, 2)])
        return list(refs[0]), list(refs[1])

    def _hold(
        self,
        stamp: float,
        states: dict[int, m.RobotState],
        stop: SafeStop,
        took_over: tuple[list[float], list[float]] | None = None,
    ) -> TickControl:
        """Bring both CoMs to rest, one tick of :meth:`CentralMpc.hold`'s critically damped
        stop, from where the MPC's state has them (a user stop first feeds the readings,
        which are both in, to the state as a stand does)."""
        if stop.kind == "user":
            com1, com2 = self._new_reading(states[1]), self._new_reading(states[2])
            self.held = self.mpc.stand(
                com1, com2, stamp, safe_stop=True, mass=_carried_mass(states)
            )
        elif self.mpc.has_state:
            self.held = self.mpc.hold()
        elif self.held is None:
            com = {i: states[i].com[:2] if i in states else None for i in (1, 2)}
            if com[1] is None or com[2] is None:
                return TickControl("hold", None, stop=stop, took_over=took_over)
            self.held = self.mpc.hold(None, com[1], com[2])
        report = None if stop.same_episode(self.episode) else stop
        if report is not None:
            self.episode = stop
        return TickControl("hold", self.held, stop=stop, report=report, took_over=took_over)


def _carried_mass(states: dict[int, m.RobotState]) -> float:
    """The carried mass the MPC models, kg: both agents' shares summed (eq. 29)."""
    return states[1].mass_share + states[2].mass_share


def _pose(
    pose1: list[float] | None, pose2: list[float] | None
) -> tuple[Pose2 | None, Pose2 | None]:
    """Both states' table poses (eq. 21) as planar poses, None where a state has none."""
    as_pose = lambda p: None if p is None else (p[0], p[1], p[2])  # noqa: E731
    return as_pose(pose1), as_pose(pose2)


def _finite(commands: tuple[ComCommand, ComCommand]) -> bool:
    return all(np.all(np.isfinite(np.r_[c.com, c.com_vel, c.com_acc])) for c in commands)
