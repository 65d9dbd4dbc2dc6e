"""The cart-table simulator: one MuJoCo world stepped one control tick at a time. No bus, no I/O.

Usage (what services/simulator/service.py wires to Zenoh, through :func:`world.make_world`)::

    world = SimWorld(scenario)
    world.step(com_cmds, arm_cmds, footsteps)   # one tick T = ModelConfig.T
    world.sensors(1, seq=...)                   # Sensors | None (dropout)
    world.truth(seq=...)                        # Truth
    world.hold()                                # a tick with the robots holding still
    world.apply(fault)        # SlipCmd | PushCmd | PayloadCmd | DropoutCmd | ResetCmd

Conventions:

- ``ComCmd.com/com_vel/com_acc`` is the CoM state to reach at the END of the tick (x(k+1) of
  the MPC); inside the tick the reference is extrapolated backwards with vel/acc. The planar
  base tracks it with a force-limited PD plus acceleration feed-forward (M ẍ_ref).
- Commands persist: a robot missing from ``com_cmds`` keeps its last CoM reference (extrapolated
  by nothing: it stays), from ``arm_cmds`` its last joint targets, from ``footsteps`` its last
  footstep list; a new footstep list starts from where the feet are. ``end_steps(i)``: robot
  i finishes the step it is in and takes no other (its agent is gone);
  ``settle_references()``: the bases come to rest on their references (the MPC is gone).
- Everything is deterministic: the noise of robot i at tick k is drawn from
  ``numpy.random.default_rng([seed, i, k])``, independent of how often sensors() is called.

:class:`SimWorld` steps; one module per job does the work: ``commands`` (validation),
``faults``, ``drive`` (substeps), ``sensing`` (sensor model), ``measure`` (ground truth),
``state`` (per robot), ``scene`` (the MuJoCo model).
"""

from __future__ import annotations

import mujoco
import numpy as np

from common import pair
from common.arrays import Array
from common.config import Scenario
from common.errors import Rejected
from common.messages import (
    ArmCmd,
    ComCmd,
    DropoutCmd,
    Footstep,
    Header,
    PayloadCmd,
    PushCmd,
    ResetCmd,
    Sensors,
    SlipCmd,
    Truth,
)
from common.model import planned_rest_delta_xc
from services.simulator import faults as faults_mod
from services.simulator.commands import check_commands
from services.simulator.drive import BaseDrive, yaw_inertias
from services.simulator.feet import split_by_side, steps_begun
from services.simulator.measure import Measurements
from services.simulator.scene import build_model, set_payload_mass
from services.simulator.sensing import SensorModel
from services.simulator.state import (
    SIDES,
    RobotState,
    feet_at,
    feet_in_own_frame,
    start_state,
)


class SimWorld:
    """Two cart-table robots, a table and obstacles in MuJoCo, stepped per control tick.

    Args:
        scenario: the run's configuration (world, model, gait, arm gains, sim section).
    """

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.model, self.index = build_model(scenario)
        self.data = mujoco.MjData(self.model)
        self.T = scenario.model.T
        """Control period, s."""
        self.substeps = max(1, round(self.T / scenario.sim.physics_dt))
        """Physics steps per control tick."""
        self.g = scenario.model.g
        """Gravity, m/s²."""
        self._table_mass = float(self.model.body_subtreemass[self.index.table]) - float(
            self.model.body_mass[self.index.payload]
        )
        self.drive = BaseDrive(scenario, self.model, self.data, self.index)
        self.sensing = SensorModel(scenario, self.data, self.index)
        self.measure = Measurements(scenario, self.model, self.data, self.index)
        self.reset()

    # -- public API ---------------------------------------------------------------------------

    @property
    def tick(self) -> int:
        """Control ticks done since reset."""
        return self._tick

    @property
    def time(self) -> float:
        """Simulation time of the current tick, s (tick · T)."""
        return self._tick * self.T

    @property
    def payload(self) -> float:
        """Mass on the table, kg."""
        return float(self.model.body_mass[self.index.payload])

    def reset(self) -> None:
        """Back to the scenario's start: the pair at rest at its start, nominal arms, tick 0."""
        sc = self.scenario
        mujoco.mj_resetData(self.model, self.data)
        # The pair starts at rest where the MPC holds a standing pair: CoMs leaning back by
        # the rest Δx_c of the carried mass.
        lean = planned_rest_delta_xc(sc, self._table_mass + sc.world.payload)
        self._robots: dict[int, RobotState] = {}
        for robot in pair.ROBOTS:
            st = self._robots[robot] = start_state(sc, robot, lean)
            x, y = st.com_ref.tolist()
            self.data.qpos[self.index.robots[robot].base_qpos] = (x, y, st.yaw_ref)
        set_payload_mass(self.model, self.index, sc.world.payload)
        self._pending = sorted(sc.world.faults, key=lambda f: f.at_s)
        self._tick = 0
        self.drive.yaw_inertia = yaw_inertias(self.model, self.data, self.index)
        mujoco.mj_forward(self.model, self.data)
        # Let the arms take the table load before tick 0 (not counted in sim time).
        settle = round(sc.sim.settle_s / sc.sim.physics_dt)
        self.drive.run(self._robots, [self.time] * settle, t_end=None)
        self.data.time = 0.0
        self._finish_tick()

    def step(
        self,
        com_cmds: dict[int, ComCmd] | None = None,
        arm_cmds: dict[int, ArmCmd] | None = None,
        footsteps: dict[int, list[Footstep]] | None = None,
    ) -> None:
        """Apply the commands of tick k and advance the physics to tick k + 1.

        Raises:
            Rejected: a command for an unknown robot, a command whose ``robot`` field does not
                match its key, an unknown arm joint or a non-finite value; nothing is changed.
        """
        com_cmds = com_cmds or {}
        arm_cmds = arm_cmds or {}
        footsteps = footsteps or {}
        check_commands(com_cmds, arm_cmds, footsteps)
        for robot, cmd in com_cmds.items():
            st = self._robots[robot]
            st.held = False
            st.commanded = True
            st.rest_delta_xc = cmd.rest_delta_xc
            st.step_offset = cmd.step_offset
            st.com_ref = np.array(cmd.com, dtype=float)
            st.com_vel = np.array(cmd.com_vel, dtype=float)
            st.com_acc = np.array(cmd.com_acc, dtype=float)
            st.yaw_ref = float(cmd.yaw)
        for robot, cmd in arm_cmds.items():
            self._robots[robot].arm_targets.update(cmd.joint_targets)
        for robot, steps in footsteps.items():
            st = self._robots[robot]
            # A foot no step covers or precedes stays where it is now: a new list (also an
            # empty one, a restarted agent's) starts from the feet as they are.
            st.rest = feet_in_own_frame(st)
            st.steps = split_by_side(list(steps))
            st.steps_ended = False
        self._advance()

    def settle_references(self) -> None:
        """Each base comes to rest on its own (:meth:`RobotState.come_to_rest`): what a base
        does whose commander, the MPC, is gone.

        The base then rests on the reference it reports (``Sensors.com_reference``), which is
        where a restarted MPC continues from.
        """
        for st in self._robots.values():
            st.come_to_rest(self.scenario.sim)

    def end_steps(self, robot: int) -> None:
        """Robot ``robot``'s agent is gone: it finishes the step it is in (a foot in the air
        lands) and takes no other, until new footsteps come."""
        st = self._robots[robot]
        st.steps = {side: steps_begun(st.steps[side], self.time) for side in SIDES}
        st.steps_ended = True

    def hold(self) -> None:
        """One tick with both robots holding still (commands timed out).

        At the first hold() after a command, each base comes to rest on its own
        (:meth:`RobotState.come_to_rest`: the reference its PD settles on under the last
        command, with no feed-forward) and the feet stay where they are, in contact; later
        hold() calls keep that reference. The arms keep their targets.

        This is the hardware's own watchdog, for a tick whose commander said nothing for
        ``sim.lockstep_timeout_s``: a controlled stop with the base's own servo and its last
        setpoint, nothing more (a base knows no trajectory to brake along). Stopping at once
        instead (the reference on the torso, zero velocity) would decelerate a CoM walking
        at v by 2ζω·v in one tick, 1.8 m/s² at 0.03 m/s, and the measured ZMP (eq. 10) would
        leave the support polygon; the settled reference brakes from the same force, peaking
        at ω·v/e. The controllers' holds, which run first whenever a controller is alive, are
        the gradual ones (``services/central_mpc/stop.py``).
        """
        for st in self._robots.values():
            if st.held:
                continue  # keep the reference taken when the hold began (no creeping)
            st.held = True
            st.come_to_rest(self.scenario.sim)
            st.rest = feet_in_own_frame(st)
            st.steps = {"left": [], "right": []}
        self._advance()

    def apply(self, fault: object) -> None:
        """Inject a fault (see services.simulator.faults); Rejected if it is not valid."""
        faults_mod.check(fault, self.scenario.sim)
        if isinstance(fault, ResetCmd):
            self.reset()
        elif isinstance(fault, SlipCmd):
            self._slip(fault.robot, np.array([fault.dx, fault.dy]))
        elif isinstance(fault, PushCmd):
            st = self._robots[fault.robot]
            st.push = np.array([fault.fx, fault.fy])
            st.push_ticks = max(1, round(fault.duration_s / self.T))
        elif isinstance(fault, PayloadCmd):
            set_payload_mass(self.model, self.index, fault.mass)
        elif isinstance(fault, DropoutCmd):
            self._robots[fault.robot].dropout_ticks = fault.ticks

    def sensors(self, robot: int, seq: int = 0, sender: str = "simulator") -> Sensors | None:
        """What robot ``robot``'s hardware measures at the current tick; None during a dropout
        (see services.simulator.sensing).

        Raises:
            Rejected: ``robot`` is not 1 or 2.
        """
        if robot not in pair.ROBOTS:
            raise Rejected(f"robot must be 1 or 2, got {robot!r}")
        st = self._robots[robot]
        if st.dropout_ticks > 0:
            return None
        forces = self.measure.foot_forces(robot, st.feet)
        return self.sensing.read(robot, st, self._tick, self._header(seq, sender), forces)

    def truth(self, seq: int = 0, sender: str = "simulator") -> Truth:
        """Ground truth of the current tick (for logs, plots and tests only)."""
        robots = [self.measure.robot_truth(r, self._robots[r].feet) for r in pair.ROBOTS]
        table = self.measure.table_pose()
        payload = self.payload
        return Truth(
            header=self._header(seq, sender),
            robots=robots,
            table=table,
            payload=payload,
            carried_mass=self._table_mass + payload,
            collision=bool(self.data.ncon > 0),
            dropouts=[self._robots[r].dropout_ticks for r in pair.ROBOTS],
        )

    def launch_viewer(self) -> object:
        """Open MuJoCo's passive viewer on this world; call ``.sync()`` on it after each tick."""
        import mujoco.viewer  # only when asked: needs a display

        return mujoco.viewer.launch_passive(self.model, self.data)

    # -- stepping -----------------------------------------------------------------------------

    def _advance(self) -> None:
        """Apply the scenario's faults due now, run the tick's substeps, count the tick."""
        while self._pending and self._pending[0].at_s <= self.time + 1e-9:
            self.apply(faults_mod.from_config(self._pending.pop(0)))
        t0 = self.time
        dt = self.scenario.sim.physics_dt
        times = [t0 + (k + 1) * dt for k in range(self.substeps)]
        self.drive.run(self._robots, times, t_end=t0 + self.T)
        self._tick += 1
        for robot, st in self._robots.items():
            if st.push_ticks > 0:
                st.push_ticks -= 1
            if st.dropout_ticks > 0:
                st.dropout_ticks -= 1
            self.sensing.accumulate_drift(robot, st)
        self.data.time = self.time
        self._finish_tick()

    def _finish_tick(self) -> None:
        """Recompute accelerations, sensors and constraint forces at the tick's state, and
        the feet; the cached measurements are of the previous state, so they go."""
        mujoco.mj_forward(self.model, self.data)
        mujoco.mj_rnePostConstraint(self.model, self.data)
        mujoco.mj_subtreeVel(self.model, self.data)
        self.measure.clear()
        t = self.time
        for st in self._robots.values():
            st.feet = feet_at(st, t)

    def _slip(self, robot: int, delta: Array) -> None:
        """Shift robot ``robot``'s torso and feet by ``delta`` (m, world) at once."""
        st = self._robots[robot]
        ri = self.index.robots[robot]
        self.data.qpos[ri.base_qpos[:2]] += delta
        st.slip_offset = st.slip_offset + delta
        self._finish_tick()

    def _header(self, seq: int, sender: str) -> Header:
        return Header(stamp=self.time, tick=self._tick, sender=sender, seq=seq)
