"""What a recorded run shows: the figures of ``tandem up``'s summary and of the end-to-end tests.

Everything is computed from the MCAP alone (ground truth from ``sim/truth``, estimates from
the agents' ``state``, the MPC's ``plan``), so a replayed or archived run gives the same
report as the live one.
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass, field
from pathlib import Path

import msgspec

from common import messages as m
from common.geometry import wrap_angle
from common.keys import Keys
from services.recorder.reading import RunContents, iter_run


@dataclass
class RunReport:
    """Figures of one run. Distances in m, angles in rad, masses in kg, times in s."""

    ticks: int = 0
    sim_time: float = 0.0
    goal: tuple[float, float, float] | None = None
    final_center: tuple[float, float, float] | None = None
    goal_error_xy: float = math.inf
    goal_error_yaw: float = math.inf
    zmp_in_support_ratio: float = 0.0
    """Ticks with both robots' measured ZMP inside their support polygons / all ticks."""
    min_zmp_margin_ticks: int = 0
    collision_ticks: int = 0
    com_distance_range: tuple[float, float] = (math.inf, -math.inf)
    worst_rp_error: float = 0.0
    mass_estimate: float = math.nan
    """Sum of both agents' last mass shares."""
    true_mass: float = math.nan
    mpc_mass: float = math.nan
    fsm_states_seen: set[int] = field(default_factory=set)
    realtime: bool = False
    """The simulator ticked on the wall clock (its ``sim/clock`` said so)."""
    deadline_misses: int = 0
    """Real time: ticks whose commands missed their deadline, as the last clock counts them."""
    keys: dict[str, int] = field(default_factory=dict)
    """Messages per key."""
    lost: int | None = None
    """Loss count written by the recorder at a clean close (None: killed recorder)."""
    unchecked: dict[str, int] = field(default_factory=dict)
    """Messages per key that carried no sequence number, so their loss could not be seen."""
    unreadable: dict[str, int] = field(default_factory=dict)
    """Messages per key that do not decode as their key's type (refused inputs, recorded as
    they came), left out of the figures."""
    truncated: bool = False
    truth: list[m.Truth] = field(default_factory=list, repr=False)
    states: dict[int, list[m.RobotState]] = field(
        default_factory=lambda: {1: [], 2: []}, repr=False
    )
    plans: list[m.MpcPlan] = field(default_factory=list, repr=False)
    errors: list[m.Error] = field(default_factory=list, repr=False)

    def reached(self, tol_xy: float, tol_yaw: float) -> bool:
        return self.goal_error_xy <= tol_xy and self.goal_error_yaw <= tol_yaw

    def lines(self) -> list[str]:
        lo, hi = self.com_distance_range
        goal = (
            "no goal"
            if self.goal is None
            else (
                f"goal error {self.goal_error_xy * 100:.1f} cm / "
                f"{math.degrees(self.goal_error_yaw):.1f}°"
            )
        )
        return [
            f"sim time {self.sim_time:.1f} s over {self.ticks} ticks; {goal}",
            f"measured ZMP inside the support polygon on {self.zmp_in_support_ratio * 100:.2f}% "
            f"of ticks; collisions on {self.collision_ticks} ticks",
            f"CoM distance {lo:.3f}–{hi:.3f} m; worst |RP_err| {self.worst_rp_error * 100:.1f} cm; "
            f"FSM states seen {sorted(self.fsm_states_seen)}",
            f"mass: estimated {self.mass_estimate:.3f} kg, MPC model {self.mpc_mass:.3f} kg, "
            f"true {self.true_mass:.3f} kg",
            *(
                [f"real time: {self.deadline_misses} of {self.ticks} ticks missed their deadline"]
                if self.realtime
                else []
            ),
            f"messages {sum(self.keys.values())} on {len(self.keys)} keys, lost "
            f"{'unknown (recorder killed)' if self.lost is None else self.lost}",
            *self._unchecked_lines(),
            *(
                [f"not of their key's type (left out of the figures): {self.unreadable}"]
                if self.unreadable
                else []
            ),
        ]

    def _unchecked_lines(self) -> list[str]:
        if not self.unchecked:
            return []
        keys = ", ".join(f"{k} ({n})" for k, n in sorted(self.unchecked.items()))
        total = sum(self.unchecked.values())
        return [f"no sequence numbers to check on {total} messages: {keys}"]


_DECODED = (m.Truth, m.RobotState, m.MpcPlan, m.Error, m.Clock)
_DECODERS = {kind: msgspec.json.Decoder(kind) for kind in _DECODED}


def _decoded(report: RunReport, key: str, kind: type, payload: bytes) -> object | None:
    """``payload`` as ``kind``, or None, counted in ``report.unreadable``, if it is not one."""
    try:
        return _DECODERS[kind].decode(payload)
    except (msgspec.DecodeError, RecursionError):
        report.unreadable[key] = report.unreadable.get(key, 0) + 1
        return None


def analyse(path: Path, keys: Keys | None = None, keep: bool = False) -> RunReport:
    """Read a run (one file, or any segment of a split run) and compute its report.

    ``keep`` also keeps the decoded series.
    """
    contents = RunContents()
    report = RunReport()
    in_support = 0
    last_goal: m.Goal | None = None
    last_state: dict[int, m.RobotState] = {}
    for rec in iter_run(path, contents):
        report.keys[rec.key] = report.keys.get(rec.key, 0) + 1
        keys = keys or Keys(rec.key.split("/", 1)[0])
        kind = keys.message_type(rec.key)
        msg = _decoded(report, rec.key, kind, rec.payload) if kind in _DECODERS else None
        if kind in _DECODERS and msg is None:
            continue
        if kind is m.Truth:
            truth: m.Truth = msg  # type: ignore[assignment]
            report.ticks += 1
            report.sim_time = truth.header.stamp
            in_support += all(r.zmp_in_support for r in truth.robots)
            report.collision_ticks += truth.collision
            c1, c2 = truth.robots[0].com, truth.robots[1].com
            d = math.hypot(c2[0] - c1[0], c2[1] - c1[1])
            report.com_distance_range = (
                min(report.com_distance_range[0], d),
                max(report.com_distance_range[1], d),
            )
            report.true_mass = truth.carried_mass
            report.final_center = tuple(truth.table)  # type: ignore[assignment]
            if keep:
                report.truth.append(truth)
        elif kind is m.RobotState:
            state: m.RobotState = msg  # type: ignore[assignment]
            report.worst_rp_error = max(report.worst_rp_error, abs(state.rp_error[0]))
            report.fsm_states_seen.add(state.fsm_state)
            last_state[state.robot] = state
            if keep:
                report.states[state.robot].append(state)
        elif kind is m.MpcPlan:
            plan: m.MpcPlan = msg  # type: ignore[assignment]
            report.mpc_mass = plan.mass
            if keep:
                report.plans.append(plan)
        elif kind is m.Clock:
            clock: m.Clock = msg  # type: ignore[assignment]
            report.realtime = clock.mode == "realtime"
            report.deadline_misses = clock.deadline_misses
        elif kind is m.Goal:
            with contextlib.suppress(m.DecodeError):  # a malformed goal planned nothing
                last_goal = m.decode(rec.payload, m.Goal)
        elif kind is m.Error and keep:
            report.errors.append(msg)  # type: ignore[arg-type]
    if len(last_state) == 2:
        report.mass_estimate = last_state[1].mass_share + last_state[2].mass_share
    if report.ticks:
        report.zmp_in_support_ratio = in_support / report.ticks
    if last_goal is not None:
        report.goal = (last_goal.x, last_goal.y, last_goal.yaw)
    if report.goal is not None and report.final_center is not None:
        fx, fy, fyaw = report.final_center
        report.goal_error_xy = math.hypot(fx - report.goal[0], fy - report.goal[1])
        report.goal_error_yaw = abs(wrap_angle(fyaw - report.goal[2]))
    loss = contents.metadata.get("loss")
    final = loss is not None and loss.get("final", "true") == "true"
    report.lost = int(loss["total_lost"]) if loss and final else None
    if loss:
        report.unchecked = {
            k.removeprefix("unchecked:"): int(v)
            for k, v in loss.items()
            if k.startswith("unchecked:")
        }
    report.truncated = contents.truncated
    return report
