"""The central MPC controller called once per tick by the service (no bus in here).

Per tick (section 6, Fig. 14):

1. θ = heading from robot 1's CoM to robot 2's (the carrying axis, common.pair), from
   the MPC's state (step 2), not the raw odometry.
2. State of each robot: the prediction of the previous solve (the MPC's own model, as in
   the paper). With ``mpc.measured_feedback`` the measured CoM replaces it every tick.
   Otherwise a *sudden* change larger than ``mpc.jump_threshold`` of the innovation
   (measured − predicted CoM) is a detected position error: the state jumps by it, and with
   ``mpc.reference_offset`` the already-planned ZMP reference shifts by it at once. The slow
   part of the innovation (odometry drift, time constant ``mpc.drift_time_constant``) is
   tracked and never taken as an error: the odometry noise and drift are sensing errors,
   and jumping the state to them would move the commanded (real) CoM off its feet.
3. Separation: the pair's separation measured through the table (eqs. 21-22) against the
   state's (:mod:`~services.central_mpc.separation`); both axes solve on the measured one,
   which a slip changes while the odometry does not see it, the carrying axis is the real
   line, and each command asks its robot's steps to undo δ's part across it (step aside).
4. Mass update: both axis models follow the carried-mass estimate (threshold); the rest
   separation Δx_c* of the model's mass goes out with every command.
5. Both axes are solved in the carrying-axis frame: sagittal (coupled through K1, K2, L)
   and lateral (coupled through K_lateral, L = 0).
6. Output: each robot's CoM at the next tick (world position, velocity, acceleration) and
   the plan data of ``MpcPlan``.

Positions are m, world frame unless named ``*_axis``; times are sim time, s.

Why one file of over 400 lines: step, stand, hold and take_state read and write one private
state (the prediction, its drift estimate and detected jumps, δ, both axes' models); the
parts that stand alone are their own modules (axis_mpc, separation, stop, zmp_reference,
preview, outputs).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from common import messages as msg
from common.arrays import Array
from common.config import GaitConfig, ModelConfig, MpcConfig
from common.filters import low_pass, low_pass_gain
from common.geometry import Pose2, wrap_angle
from common.model import rest_delta_xc
from common.pair import from_axis_frame, to_axis_frame
from services.central_mpc.axis_mpc import AxisMpc
from services.central_mpc.outputs import ComCommand, ControlOutput, PlanData
from services.central_mpc.qp import MpcSolveError
from services.central_mpc.separation import (
    SeparationOffset,
    measured_separation,
    step_offsets,
)
from services.central_mpc.stop import stop_step
from services.central_mpc.zmp_reference import (
    ReferenceOffset,
    support_interval_at,
    zmp_reference,
)


@dataclass
class _RobotState:
    pos: Array
    vel: Array
    acc: Array


def _planar(com: npt.ArrayLike | None) -> Array | None:
    """A reading's x, y (m), or None for no reading."""
    return None if com is None else np.asarray(com, dtype=float)[:2]


def _yaws(theta: float) -> tuple[float, float]:
    return wrap_angle(theta), wrap_angle(theta + math.pi)


class CentralMpc:
    """Both axes of the central MPC, with state prediction, reference offset and mass update."""

    def __init__(
        self,
        model_cfg: ModelConfig,
        mpc_cfg: MpcConfig,
        gait_cfg: GaitConfig | None = None,
        *,
        always_qp: bool = False,
    ) -> None:
        if not mpc_cfg.stop_rate > 0.0:
            raise ValueError(f"mpc.stop_rate must be > 0 (1/s), got {mpc_cfg.stop_rate}")
        self.model_cfg = model_cfg
        self.cfg = mpc_cfg
        self.gait = gait_cfg or GaitConfig()
        self.sagittal = AxisMpc(model_cfg, mpc_cfg, "sagittal", always_qp=always_qp)
        self.lateral = AxisMpc(model_cfg, mpc_cfg, "lateral", always_qp=always_qp)
        self.N = self.sagittal.N
        self.T = model_cfg.T
        self.offsets = (ReferenceOffset(), ReferenceOffset())
        self._state: list[_RobotState] | None = None
        self._bias = [np.zeros(2), np.zeros(2)]
        """Slow part of measured − predicted CoM per robot (odometry drift), m, world."""
        self.detected_errors: list[tuple[float, int, Array]] = []
        """(sim time, robot, error m world) of every detected position error."""
        self._rest: tuple[float, float] | None = None
        """(model mass kg, its Δx_c* m), the cache of :attr:`rest_delta_xc`."""
        self.separation = SeparationOffset(mpc_cfg, model_cfg.T)
        """δ: the pair's separation in the state against the one through the table."""
        self._step_offsets: tuple[Array, Array] = (np.zeros(2), np.zeros(2))
        """Each robot's ``step_offset`` of the last solve, m, world."""

    def take_state(self, other: CentralMpc) -> None:
        """Continue from ``other``'s state (a controller rebuilt for new parameters): its
        predicted CoMs, drift and separation estimates, reference offsets and detected
        errors. Starting from fresh odometry readings would step the commanded CoMs by each
        robot's odometry drift, which grows its own way while walking."""
        self._state = other._state
        self._bias = other._bias
        self.separation.delta = other.separation.delta
        self._step_offsets = other._step_offsets
        self.offsets = other.offsets
        self.detected_errors = other.detected_errors

    @property
    def rest_delta_xc(self) -> float:
        """Δx_c* the MPC plans for the pair at rest with the mass its sagittal model carries
        now, m (:func:`common.model.rest_delta_xc`, clipped by eq. 20 when its bounds are
        on). The MPC owns this separation: its commands carry it to the robots, whose
        agents measure RP_err against L + Δx_c*."""
        m0 = self.sagittal.m0
        if self._rest is None or self._rest[0] != m0:
            bounds = (self.cfg.e_minus, self.cfg.e_plus) if self.cfg.use_delta_bounds else None
            self._rest = (m0, rest_delta_xc(self.model_cfg, m0, bounds))
        return self._rest[1]

    @property
    def has_state(self) -> bool:
        """False until the first reading (or :meth:`start_from_references`) set the state."""
        return self._state is not None

    def start_from_references(
        self, references: Sequence[npt.ArrayLike], measured: Sequence[npt.ArrayLike]
    ) -> None:
        """A fresh controller taking over robots whose bases already hold CoM references
        (x, y, m, world: ``RobotState.com_reference``, the last commands of a controller
        before this one), with the CoMs ``measured`` by odometry: the state starts at rest on
        the references, and the drift estimate at the readings' offset from them.

        Starting from the readings would step each CoM by its odometry drift on the first
        command: after a minute of walking each robot's odometry has drifted about 2.5 cm
        its own way.
        """
        if self._state is not None:
            raise ValueError("start_from_references() on a controller that has a state")
        refs = [np.asarray(r, dtype=float)[:2].copy() for r in references]
        readings = [np.asarray(c, dtype=float)[:2] for c in measured]
        self._state = [_RobotState(r, np.zeros(2), np.zeros(2)) for r in refs]
        self._bias = [c - r for c, r in zip(readings, refs, strict=True)]

    # -- state -------------------------------------------------------------------------------

    def _update_state(
        self, measured: Sequence[Array | None], measured_vel: Sequence[Array | None], t: float
    ) -> list[_RobotState]:
        """Each robot's reading (x, y, m, world; None: no new one) into its state.

        A reading is compared with the state predicted for now, so one that is not new (a
        robot whose sensors dropped out, read again) would show the robot's motion since
        it was taken as a sudden position error; such a robot's state predicts on.
        """
        if self._state is None:
            if any(c is None for c in measured):
                raise ValueError("the first state needs both robots' readings")
            self._state = [
                _RobotState(m.copy(), np.zeros(2) if v is None else v.copy(), np.zeros(2))
                for m, v in zip(measured, measured_vel, strict=True)  # type: ignore[union-attr]
            ]
            return self._state
        for i, (m, v) in enumerate(zip(measured, measured_vel, strict=True)):
            if m is None:
                continue
            s = self._state[i]
            if self.cfg.measured_feedback:
                s.pos = m.copy()
                if v is not None:
                    s.vel = v.copy()
                continue
            # Innovation minus its slow part (drift): only a sudden change is an error.
            innovation = m - s.pos
            err = innovation - self._bias[i]
            if float(np.hypot(*err)) > self.cfg.jump_threshold:
                s.pos = s.pos + err  # the error enters the state at once (section 8.1.2)
                self.detected_errors.append((t, i + 1, err.copy()))
                if self.cfg.reference_offset:
                    self.offsets[i].add(err, t, self.cfg.horizon_s)
            else:
                a = low_pass_gain(self.T, self.cfg.drift_time_constant)
                self._bias[i] = low_pass(self._bias[i], innovation, a)
        return self._state

    # -- tick ----------------------------------------------------------------------------------

    def step(
        self,
        com1: npt.ArrayLike | None,
        com2: npt.ArrayLike | None,
        footsteps1: Sequence[msg.Footstep],
        footsteps2: Sequence[msg.Footstep],
        mass: float,
        t: float,
        com_vel1: npt.ArrayLike | None = None,
        com_vel2: npt.ArrayLike | None = None,
        object_poses: tuple[Pose2 | None, Pose2 | None] | None = None,
    ) -> ControlOutput:
        """One tick: CoMs (x, y[, yaw], m, rad, world; None: no new reading of that robot, its
        state predicts on), footsteps, carried mass (kg), sim time.

        ``object_poses``: the table's pose in each robot's torso frame (eq. 21,
        ``RobotState.object_pose``), from which the torsos' real separation updates δ
        (:mod:`~services.central_mpc.separation`); None, or a pose missing, leaves δ as it is.

        Never raises on a solver failure: the output then holds (``safe_stop``) and
        ``plan.status`` names the failure.
        """
        t_start = time.perf_counter()
        measured = _planar(com1), _planar(com2)
        vels = [None if v is None else np.asarray(v, dtype=float)[:2] for v in (com_vel1, com_vel2)]
        states = self._update_state(measured, vels, t)
        if object_poses is not None and None not in object_poses:
            d = states[1].pos - states[0].pos - self.separation.delta
            own = np.asarray([] if com1 is None else com1, dtype=float)
            yaw1 = float(own[2]) if own.size > 2 else math.atan2(d[1], d[0])
            measured = measured_separation(object_poses, yaw1)  # type: ignore[arg-type]
            self.separation.update(states[1].pos - states[0].pos, measured)
        # The carrying axis is the torsos' real line, the state's separation less δ: not the
        # raw odometry, whose drift would turn it (the commanded torso yaws and the QPs'
        # frame) off the CoM line, nor the state alone, which a slip across it turns.
        d = states[1].pos - states[0].pos - self.separation.delta
        theta = math.atan2(d[1], d[0])
        self.sagittal.set_mass(mass)
        self.lateral.set_mass(mass)

        # state in the carrying-axis frame: rows robot, columns (along, lateral)
        P = to_axis_frame(np.array([s.pos for s in states]), theta)
        V = to_axis_frame(np.array([s.vel for s in states]), theta)
        Acc = to_axis_frame(np.array([s.acc for s in states]), theta)
        # Solve where the torsos really are relative to each other: robot 1 moves +δ/2,
        # robot 2 −δ/2, with their ZMP references and bounds; the commands move back.
        delta = to_axis_frame(self.separation.delta, theta)
        shift = np.array([0.5 * delta, -0.5 * delta])
        P = P + shift
        self._step_offsets = step_offsets(delta, theta, self.cfg.step_aside_deadband)
        x_sag = np.array([P[0, 0], V[0, 0], Acc[0, 0], P[1, 0], V[1, 0], Acc[1, 0]])
        x_lat = np.array([P[0, 1], V[0, 1], Acc[0, 1], P[1, 1], V[1, 1], Acc[1, 1]])

        steps = [self.offsets[0].apply(footsteps1), self.offsets[1].apply(footsteps2)]
        refs = [
            to_axis_frame(zmp_reference(s, t, self.T, self.N), theta) + shift[i]
            for i, s in enumerate(steps)
        ]
        ref_sag = np.column_stack([refs[0][:, 0], refs[1][:, 0]])
        ref_lat = np.column_stack([refs[0][:, 1], refs[1][:, 1]])
        b_sag = b_lat = None
        if self.cfg.zmp_constraints:
            lo = np.zeros((self.N, 2, 2))  # (sample, robot, axis)
            hi = np.zeros((self.N, 2, 2))
            for i, s in enumerate(steps):
                for j in range(self.N):
                    lo[j, i], hi[j, i] = (
                        support_interval_at(
                            s,
                            t + (j + 1) * self.T,
                            theta,
                            self.gait.foot_length,
                            self.gait.foot_width,
                        )
                        + shift[i]
                    )
            b_sag = (lo[:, :, 0], hi[:, :, 0])
            b_lat = (lo[:, :, 1], hi[:, :, 1])

        try:
            sag = self.sagittal.solve(x_sag, ref_sag, b_sag)
            lat = self.lateral.solve(x_lat, ref_lat, b_lat)
        except MpcSolveError as exc:
            own_x = x_sag.copy()
            own_x[[0, 3]] -= shift[:, 0]
            elapsed = time.perf_counter() - t_start
            return self._hold_output(theta, exc.status, elapsed, own_x, ref_sag - shift[:, 0])

        # next tick's state, back to world
        nxt_axis = np.array(
            [[sag.X[1, 3 * i + k], lat.X[1, 3 * i + k]] for i in range(2) for k in range(3)]
        ).reshape(2, 3, 2)  # robot, (p, v, a), axis
        nxt_axis[:, 0] -= shift  # positions back into each robot's own frame
        own = shift[:, :1]  # along-axis shift per robot, for the plan's series
        commands = []
        yaws = _yaws(theta)
        for i in range(2):
            pos, vel, acc = (from_axis_frame(nxt_axis[i, k], theta) for k in range(3))
            states[i].pos, states[i].vel, states[i].acc = pos, vel, acc
            commands.append(
                ComCommand(
                    robot=i + 1,
                    com=pos,
                    com_vel=vel,
                    com_acc=acc,
                    yaw=yaws[i],
                    rest_delta_xc=self.rest_delta_xc,
                    step_offset=self._step_offsets[i],
                )
            )
        status = (
            "solved"
            if sag.status == lat.status == "solved"
            else ("solved_unconstrained" if sag.status == lat.status else "solved_mixed")
        )
        plan = PlanData(
            com_pred=sag.X[1:, [0, 3]].T - own,
            zmp_pred=sag.zmp.T - own,
            zmp_ref=ref_sag.T - own,
            delta_xc=float(self.sagittal.model.delta_xc(x_sag)),
            solve_time_s=time.perf_counter() - t_start,
            status=status,
            mass=self.sagittal.m0,
            theta=theta,
            sagittal=sag,
            lateral=lat,
        )
        return ControlOutput(commands=(commands[0], commands[1]), plan=plan)

    def _hold_output(
        self, theta: float, status: str, elapsed: float, x_sag: Array, ref_sag: Array
    ) -> ControlOutput:
        cmds = self.hold(theta)
        com = np.tile(x_sag[[0, 3]][:, None], (1, self.N))
        plan = PlanData(
            com_pred=com,
            zmp_pred=com.copy(),
            zmp_ref=ref_sag.T.copy(),
            delta_xc=float(self.sagittal.model.delta_xc(x_sag)),
            solve_time_s=elapsed,
            status=status,
            mass=self.sagittal.m0,
            theta=theta,
            safe_stop=True,
        )
        return ControlOutput(commands=cmds, plan=plan)

    def stand(
        self,
        com1: npt.ArrayLike | None,
        com2: npt.ArrayLike | None,
        t: float,
        *,
        safe_stop: bool = False,
        mass: float | None = None,
    ) -> tuple[ComCommand, ComCommand]:
        """No footsteps to walk: hold both CoMs from where the MPC's state has them
        (:meth:`hold`: moving, they come to rest first).

        The measured CoMs (x, y, m, world; None: no new reading) at sim time ``t`` (s) go
        through the state update of :meth:`step`: the first becomes the state, later ones
        feed the drift estimate (or a detected jump moves the state). So a walk that follows
        starts from where the robots stood, as its own prediction: starting it from a fresh
        reading would step the commanded CoMs by that reading's noise
        (``sim.odometry_noise``, 2 mm per axis) and, after a walk, by the odometry drift.
        ``safe_stop`` marks the commands (a user stop). ``mass`` (kg), the carried-mass
        estimate, updates the models as :meth:`step` does, so a standing pair's
        :attr:`rest_delta_xc` follows the load it holds.
        """
        self._update_state([_planar(com1), _planar(com2)], [None, None], t)
        if mass is not None:
            self.sagittal.set_mass(mass)
            self.lateral.set_mass(mass)
        return self.hold(safe_stop=safe_stop)

    def hold(
        self,
        theta: float | None = None,
        com1: npt.ArrayLike | None = None,
        com2: npt.ArrayLike | None = None,
        *,
        safe_stop: bool = True,
    ) -> tuple[ComCommand, ComCommand]:
        """Bring each CoM to rest: the MPC's state one tick along a critically damped stop
        (:mod:`~services.central_mpc.stop`, rate ``mpc.stop_rate``), so a hold called every
        tick decelerates smoothly and then stays put. Without a state yet, hold the given
        CoMs (x, y, m, world) still. A safe stop unless ``safe_stop`` is False."""
        if self._state is not None:
            for s in self._state:
                s.pos, s.vel, s.acc = stop_step(s.pos, s.vel, s.acc, self.cfg.stop_rate, self.T)
            held = [(s.pos.copy(), s.vel.copy(), s.acc.copy()) for s in self._state]
        elif com1 is not None and com2 is not None:
            z = np.zeros(2)
            held = [(np.asarray(c, dtype=float)[:2], z, z.copy()) for c in (com1, com2)]
        else:
            raise ValueError("hold() before any state: pass the measured CoMs")
        if theta is None:
            d = held[1][0] - held[0][0]
            theta = math.atan2(d[1], d[0])
        yaws = _yaws(theta)
        return tuple(  # type: ignore[return-value]
            ComCommand(
                robot=i + 1,
                com=pos,
                com_vel=vel,
                com_acc=acc,
                yaw=yaws[i],
                safe_stop=safe_stop,
                rest_delta_xc=self.rest_delta_xc,
                step_offset=self._step_offsets[i],
            )
            for i, (pos, vel, acc) in enumerate(held)
        )
