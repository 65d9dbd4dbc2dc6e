"""A whole run into Rerun at once, as columns: the offline replay's fast path.

:class:`~services.recorder.rerun_mapping.RerunMapper` logs one message at a time, as the live
recorder must (some 10 ``rr.log`` calls per truth, 30 µs each). A replay has the whole run:
:class:`ColumnLogger` takes the high-rate messages (``sim/truth``, ``robot/{i}/state``,
``mpc/plan``) as they are read, and :meth:`ColumnLogger.flush` sends each entity of the
same scene as one ``send_columns`` call on the ``sim_time`` timeline (s). The few others
(path, footsteps, errors) go through the mapper as they come. What the viewer shows is the
mapper's scene: the same entity paths, archetypes and values (``tests/test_replay`` reads
both back), rotations given as quaternions rather than axis-angles.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import msgspec
import numpy as np
import rerun as rr

from common import messages as m
from services.recorder.rerun_mapping import COLORS, TORSO_HALF, RerunMapper

FOOT_HALF = (0.08, 0.044, 0.005)
"""Half extents of a foot's box, m (the mapper's)."""
TABLE_HALF = (0.3, 0.1, 0.01)
"""Half extents of the table top, m (the mapper's)."""
GREEN, RED = (0, 200, 0), (230, 0, 0)
"""The ZMP marker inside / outside the support polygon."""


def sim_time_ns(times: Sequence[float]) -> np.ndarray:
    """Sim times [s] as ``timedelta64[ns]``, each rounded to the nearest nanosecond.

    Rerun's ``TimeColumn`` truncates a float array to whole nanoseconds (4.1 s becomes
    4.099999999 s), while ``set_time`` rounds; rounding here makes both paths agree.
    """
    return np.rint(np.asarray(times, dtype=float) * 1e9).astype(np.int64).astype("timedelta64[ns]")


class PlanView(msgspec.Struct):
    """The part of an ``MpcPlan`` the scene draws: decoding the rest (the horizons' series,
    checked field by field) took a tenth of a replay."""

    header: m.Header
    zmp_ref: list[list[float]]
    zmp_pred: list[list[float]]
    solve_time_s: float
    mass: float
    delta_xc: float


VIEWS: dict[type, msgspec.json.Decoder] = {m.MpcPlan: msgspec.json.Decoder(PlanView)}
"""Lighter decoders for the messages a replay only draws (they were checked when published)."""


def _yaw_quaternions(yaws: Sequence[float]) -> np.ndarray:
    """Rotations about z as quaternions (x, y, z, w): one array, where a list of
    ``rr.RotationAxisAngle`` costs 25 µs an object (a third of a replay's time)."""
    half = np.asarray(yaws, dtype=float) / 2
    zeros = np.zeros_like(half)
    return np.stack([zeros, zeros, np.sin(half), np.cos(half)], axis=1).reshape(-1, 4)


class ColumnLogger:
    """Collects high-rate messages, then sends them as columns (:meth:`flush`)."""

    def __init__(self, rec: rr.RecordingStream, mapper: RerunMapper) -> None:
        self.rec = rec
        self.mapper = mapper
        self._truths: list[m.Truth] = []
        self._states: list[m.RobotState] = []
        self._plans: list[m.MpcPlan | PlanView] = []

    def add(self, key: str, msg: m.Message | PlanView) -> None:
        """One decoded message, in file order."""
        if isinstance(msg, m.Truth):
            self._truths.append(msg)
        elif isinstance(msg, m.RobotState):
            self._states.append(msg)
        elif isinstance(msg, m.MpcPlan | PlanView):
            self._plans.append(msg)
        else:
            self.mapper.log(key, msg)

    def flush(self) -> None:
        """Send what was collected."""
        self._send_truths(self._truths)
        self._send_states(self._states)
        self._send_plans(self._plans)
        self._truths, self._states, self._plans = [], [], []

    # -- columns -----------------------------------------------------------------------------

    def _send(self, path: str, times: Sequence[float], columns: list) -> None:
        if len(times):
            self.rec.send_columns(
                path,
                indexes=[rr.TimeColumn("sim_time", duration=sim_time_ns(times))],
                columns=columns,
            )

    def _scalars(self, path: str, times: Sequence[float], values: Sequence[float]) -> None:
        self._send(path, times, [*rr.Scalars.columns(scalars=np.asarray(values, dtype=float))])

    def _send_truths(self, truths: list[m.Truth]) -> None:
        if not truths:
            return
        t = [x.header.stamp for x in truths]
        n = len(truths)
        for i in (1, 2):
            robots = [x.robots[i - 1] for x in truths]
            base = f"world/robot{i}"
            color = COLORS[i]
            self._send(
                f"{base}/torso",
                t,
                [
                    *rr.Boxes3D.columns(
                        centers=np.array([r.com for r in robots]),
                        quaternions=_yaw_quaternions([r.yaw for r in robots]),
                        half_sizes=np.tile(TORSO_HALF, (n, 1)),
                        colors=np.tile(color, (n, 1)),
                        fill_mode=[rr.components.FillMode.Solid] * n,
                    )
                ],
            )
            hands = [len(r.hands) for r in robots]
            self._send(
                f"{base}/hands",
                t,
                [
                    *rr.Points3D.columns(
                        positions=np.array([h for r in robots for h in r.hands]).reshape(-1, 3)
                    ).partition(hands),
                    *rr.Points3D.columns(radii=np.full(n, 0.015)),
                ],
            )
            feet = [len(r.feet) for r in robots]
            flat = [f for r in robots for f in r.feet]
            self._send(
                f"{base}/feet",
                t,
                [
                    *rr.Boxes3D.columns(
                        centers=np.array([(f[0], f[1], 0.005) for f in flat]).reshape(-1, 3),
                        quaternions=_yaw_quaternions([f[2] for f in flat]),
                    ).partition(feet),
                    *rr.Boxes3D.columns(
                        half_sizes=np.tile(FOOT_HALF, (n, 1)), colors=np.tile(color, (n, 1))
                    ),
                ],
            )
            with_support = [(s, r) for s, r in zip(t, robots, strict=True) if r.support_polygon]
            if with_support:
                rings = [
                    np.array(
                        [(p[0], p[1], 0.002) for p in [*r.support_polygon, r.support_polygon[0]]]
                    )
                    for _, r in with_support
                ]
                self._send(
                    f"{base}/support",
                    [s for s, _ in with_support],
                    [
                        *rr.LineStrips3D.columns(strips=rings),
                        *rr.LineStrips3D.columns(colors=np.tile(color, (len(rings), 1))),
                    ],
                )
            self._send(
                f"{base}/zmp",
                t,
                [
                    *rr.Points3D.columns(
                        positions=np.array([(r.zmp[0], r.zmp[1], 0.003) for r in robots]),
                        radii=np.full(n, 0.01),
                        colors=np.array([GREEN if r.zmp_in_support else RED for r in robots]),
                    )
                ],
            )
            self._scalars(f"plots/zmp/robot{i}/measured_x", t, [r.zmp[0] for r in robots])
            self._scalars(f"plots/zmp/robot{i}/measured_y", t, [r.zmp[1] for r in robots])
        self._send(
            "world/table",
            t,
            [
                *rr.Boxes3D.columns(
                    centers=np.array([(x.table[0], x.table[1], 0.25) for x in truths]),
                    quaternions=_yaw_quaternions([x.table[2] for x in truths]),
                    half_sizes=np.tile(TABLE_HALF, (n, 1)),
                    colors=np.tile((150, 100, 60), (n, 1)),
                    fill_mode=[rr.components.FillMode.Solid] * n,
                )
            ],
        )
        distance = [
            math.hypot(
                x.robots[1].com[0] - x.robots[0].com[0], x.robots[1].com[1] - x.robots[0].com[1]
            )
            for x in truths
        ]
        self._scalars("plots/com_distance/true", t, distance)
        self._scalars("plots/mass/true", t, [x.carried_mass for x in truths])

    def _send_states(self, states: list[m.RobotState]) -> None:
        for i in (1, 2):
            mine = [s for s in states if s.robot == i]
            t = [s.header.stamp for s in mine]
            self._scalars(f"plots/fsm/robot{i}", t, [s.fsm_state for s in mine])
            self._scalars(f"plots/com_distance/rp_error_robot{i}", t, [s.rp_error[0] for s in mine])
            self._scalars(f"plots/mass/share_robot{i}", t, [s.mass_share for s in mine])
        # The pair's estimate once per tick, when both robots' shares are in (the mapper's rule).
        latest: dict[int, tuple[int, float]] = {}
        t_est, est = [], []
        for s in states:
            latest[s.robot] = (s.header.tick, s.mass_share)
            other = latest.get(2 if s.robot == 1 else 1)
            if other is not None and other[0] == s.header.tick:
                t_est.append(s.header.stamp)
                est.append(s.mass_share + other[1])
        self._scalars("plots/mass/estimated", t_est, est)

    def _send_plans(self, plans: list[m.MpcPlan | PlanView]) -> None:
        t = [p.header.stamp for p in plans]
        for i in (1, 2):
            for name, series in (("reference", "zmp_ref"), ("predicted", "zmp_pred")):
                rows = [
                    (s, getattr(p, series)[i - 1][0])
                    for s, p in zip(t, plans, strict=True)
                    if len(getattr(p, series)) >= i and getattr(p, series)[i - 1]
                ]
                self._scalars(
                    f"plots/zmp/robot{i}/{name}", [r[0] for r in rows], [r[1] for r in rows]
                )
        self._scalars("plots/mpc/solve_time", t, [p.solve_time_s for p in plans])
        self._scalars("plots/mass/mpc_model", t, [p.mass for p in plans])
        self._scalars("plots/com_distance/delta_xc", t, [p.delta_xc for p in plans])
