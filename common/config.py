"""The one typed configuration of a run: a *scenario*.

A scenario file (TOML, under ``scenarios/``) holds the world (map, obstacles, start, goal,
payload, faults) and every parameter of every service. Services never keep their own
constants: they receive the scenario and read their section.

Units are SI (m, s, kg, N, rad) unless a field says otherwise. The defaults are the paper's
Nao values (Hawley & Suleiman 2019, section 8.1) where the paper gives one.

Sections that may change while a service runs are listed in :data:`RUNTIME_PARAMS`; each
of those carries its range in its type (``Meta(ge=, le=)``), so a put on ``…/params`` and a
scenario file are checked the same way, before anything is rebuilt (NaN and infinities fall
outside every range).

Why one file of over 400 lines: it is a flat schema, one documented section per service,
and a reader looks a parameter up here by its section; split, the sections would only
import each other back into :class:`Scenario`.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Annotated, Literal

import msgspec
from msgspec import Meta

from common.errors import Rejected

SCENARIO_DIR = Path(__file__).resolve().parent.parent / "scenarios"
DEFAULT_SCENARIO = SCENARIO_DIR / "default.toml"


class Section(msgspec.Struct, forbid_unknown_fields=True, kw_only=True, frozen=True):
    """Base of every config section: unknown keys in a scenario file are an error."""


class ModelConfig(Section, kw_only=True):
    """Coupled robot-object-robot model, eqs. 4-14 (section 8.1 defaults)."""

    g: float = 9.81
    """Gravity, m/s²."""
    T: float = 1.0 / 60.0
    """Control period, s (the paper's 16.7 ms)."""
    M: float = 5.1
    """Mass of each robot, M_c1 = M_c2, kg."""
    K1: float = 100.0
    """Arm compliance stiffness of robot 1, N/m."""
    K2: float = 100.0
    """Arm compliance stiffness of robot 2, N/m."""
    m0: float = 1.0
    """Carried mass (table + payload) used by the model until estimated, kg."""
    z_c: float = 0.315
    """CoM height of each robot, m."""
    L: float = 0.20
    """Desired distance between the two CoMs along the carrying axis, m."""
    x1_href: float = 0.1
    """Reference hand position of robot 1 w.r.t. its CoM (carrying axis), m."""
    x2_href: float = -0.1
    """Reference hand position of robot 2 w.r.t. its CoM (carrying axis), m."""
    y_href: float = 0.0
    """Reference lateral hand position w.r.t. the CoM (both robots), m."""
    K_lateral: float = 100.0
    """Lateral arm stiffness of each robot (eq. 6 on the y axis), N/m."""


class MpcConfig(Section, kw_only=True):
    """ZMP-preview MPC, eqs. 17-20."""

    horizon_s: float = 1.2
    """Preview horizon N·T, s."""
    Q_e: Annotated[float, Meta(ge=0.0, le=1e4)] = 1.0
    """Weight on the ZMP tracking error e (eq. 16)."""
    R: Annotated[float, Meta(ge=1e-9, le=1e2)] = 1e-6
    """Weight on the jerk input u."""
    Q_x: float = 0.0
    """Weight on the state X."""
    Q_d: Annotated[float, Meta(ge=0.0, le=1e4)] = 0.0
    """Weight on the relative torso displacement Δx_c (eq. 19), 1/m²-scaled like Q_e."""
    e_minus: float = -0.05
    """Lower bound on Δx_c = x_c2 - x_c1 - L (eq. 20), m."""
    e_plus: float = 0.05
    """Upper bound on Δx_c (eq. 20), m."""
    use_delta_bounds: bool = True
    """Enforce eq. 20 as a hard constraint."""
    zmp_constraints: bool = False
    """Constrain the ZMP to the support polygon instead of pure tracking."""
    reference_offset: bool = True
    """Shift the ZMP reference by a detected position error at once (Fig. 14)."""
    measured_feedback: bool = False
    """Feed the measured CoM state back instead of the predicted one (paper's future work)."""
    stale_ticks: int = 3
    """A robot silent for more than this many ticks triggers a safe stop."""
    stop_rate: float = 8.0
    """Rate λ of a hold's critically damped stop, 1/s (services/central_mpc/stop.py): a CoM
    at 0.2 m/s comes to rest about 5 cm on, decelerating at most about 0.6 m/s², gently
    enough for the measured ZMP to stay on the feet (an instant stop would not)."""
    mass_change_threshold: float = 0.05
    """Rebuild the model when the estimated mass moves by more than this, kg."""
    bound_slack_weight: float = 10.0
    """L1 penalty ρ on the slack of the soft bounds (eq. 20, ZMP-in-support), 1/m. Exact:
    while the hard problem is feasible and its multipliers stay below ρ, the soft solution
    is the hard one."""
    jump_threshold: float = 0.015
    """A sudden change this large of the measured-minus-predicted CoM is a detected position
    error, m (the state jumps by it and, with reference_offset, the reference shifts).
    Well above the odometry noise (sim.odometry_noise = 2 mm per axis): a threshold within a
    few sigma of it is crossed by noise alone on a few percent of ticks, and every false
    detection jumps the state and shifts the ZMP reference for good."""
    drift_time_constant: float = 3.0
    """Time constant of the slow part of measured − predicted CoM (odometry drift), s: it is
    tracked and not taken as a position error (the commands live in the robot's own frame,
    so following the drift would move the real CoM off its feet)."""
    separation_time_constant: float = 0.5
    """Time constant of the MPC's estimate of the pair's separation measured through the
    table against its state's (services/central_mpc/separation.py), s. About one step
    (``gait.step_duration``): the FSM's first modified step lands within it, so after a slip
    the MPC takes the arms' real stretch into its model as the FSM starts closing the gap,
    neither leaning back against all of it at once (which opens the gap further) nor
    lagging the FSM's correction by seconds (which pulls the pair back out of sync)."""
    step_aside_deadband: float = 0.005
    """Lateral part of the separation offset δ (m) below which the steps are not moved
    aside. Not in the paper, whose FSM acts along the carrying axis only: a slip across the
    axis turns the table, and only the feet stepping aside turn it back (each robot half of
    δ's lateral part, through ``ComCmd.step_offset``). Along the axis δ is stepped back
    whole, with no deadband (services/central_mpc/separation.py::step_offsets)."""


class GaitConfig(Section, kw_only=True):
    """Pace gait and feet geometry, shared by the footstep planner and the simulator."""

    step_length_max: float = 0.04
    """Longest step along the carrying axis, m."""
    step_lateral_max: float = 0.03
    """Longest sidestep, m."""
    step_yaw_max: float = 0.15
    """Largest turn per step, rad."""
    step_duration: float = 0.6
    """Duration of one step (single + double support), s."""
    double_support_ratio: float = 0.3
    """Fraction of a step spent in double support."""
    foot_length: float = 0.16
    """Foot sole length, m."""
    foot_width: float = 0.088
    """Foot sole width, m."""
    foot_separation: float = 0.10
    """Distance between the two feet centres of one robot, m."""
    walking_speed: float = 0.03
    """Nominal walking speed of the pair, m/s (the paper's experiments: about 0.02)."""


class PlannerConfig(Section, kw_only=True):
    """Lattice global planner (section 3.1)."""

    resolution: float = 0.025
    """Grid cell size, m."""
    headings: int = 16
    """Number of discrete headings of the object."""
    safety_margin: Annotated[float, Meta(ge=0.0, le=0.5)] = 0.05
    """Obstacle inflation, m."""
    turn_rate: float = 0.3
    """Turning speed of the pair in place, rad/s (primitive costs)."""
    primitives: str = "primitives.json"
    """Motion primitive table, relative to services/planner/."""
    goal_tolerance_xy: float = 0.05
    """Goal reached within this distance, m."""
    goal_tolerance_yaw: float = 0.05
    """Goal reached within this heading error, rad."""
    sidestep_speed: float = 0.02
    """Lateral (sidestep) speed of the pair, m/s (primitive costs)."""
    robot_width: float = 0.30
    """Body footprint of one robot across its facing direction, m."""
    robot_depth: float = 0.20
    """Body footprint of one robot along its facing direction, m."""
    heuristic_resolution: float = 0.1
    """Cell size of the coarse 2-D obstacle-aware distance map of the A* heuristic, m."""
    path_step: float = 0.01
    """Spacing of the densified output path, m (headings every ≤ 0.05 rad)."""
    max_expansions: int = 2_000_000
    """Search budget: give up (no path) after this many expansions."""
    heuristic_weight: float = 1.1
    """A* weight w on the (admissible) heuristic: the path costs at most w × the optimum.
    1 = optimal A*; the default 1.1 is ≈ 40× faster on a 10 × 10 m map at ≤ 2.2 % measured
    excess (docs/benchmarks.md, planner)."""


class FsmConfig(Section, kw_only=True):
    """Synchronization FSM (Fig. 7). Thresholds on RP_err, m (negative: too close)."""

    eps1: float = -0.01
    """State 2 below this: too close."""
    eps2: float = -0.025
    """State 3 below this: arms near their limit."""
    eps3: float = 0.01
    """State 4 above this: too far."""
    eps4: float = 0.025
    """State 5 above this: arms extended."""
    hysteresis: Annotated[float, Meta(ge=0.0, le=0.01)] = 0.003
    """Return to a milder state only this far inside its threshold, m."""
    step_scale_fast: float = 1.5
    """Step length factor for the robot that speeds up."""
    step_scale_slow: float = 0.5
    """Step length factor for the robot that slows down."""
    start_delay: float = 0.5
    """Footsteps start this long after the planner message stamp (same tick for both agents), s."""
    plan_apply_delay: float = 0.25
    """A received plan takes effect at its stamp plus this, s (< start_delay): both agents,
    and so the MPC, switch to it on the same tick whatever the delivery delay (lockstep
    determinism). A plan that arrives later takes effect at once."""
    partner_timeout_ticks: int = 3
    """The partner's state older than this many ticks counts as silent: stop and hold. Also
    how many ticks a walking pair's plans may differ (a real-time state's lag) before the
    agent stops for a partner on another plan."""
    publish_horizon: float = 3.0
    """Publish the footsteps starting within this time ahead, s (≥ the MPC horizon N·T)."""
    footsteps_republish_s: float = 1.0
    """Footsteps go out when they change, and unchanged at least this often, s (for a
    service that (re)joins mid-run)."""
    correction_step_max: float = 0.02
    """The most one step moves to close an error its nominal displacement cannot scale, m:
    toward the MPC's ``ComCmd.step_offset`` (across the carrying axis in every FSM state,
    along it in state 1; see :attr:`MpcConfig.step_aside_deadband`), and in states 2-5 along
    the axis toward closing RP_err where the step's scaled length closes less (a turn's
    steps, a settling step in place)."""
    settle_rounds_max: int = 3
    """Settling rounds a plan may end with (0: none), each the pair stepping once in place
    with each foot to close the RP_err (state ≠ 1) or the ``step_offset`` that the
    plan's end cut short: a standing pair takes no steps for the FSM to modify. Not in the
    paper, whose walks end in sync."""


class ArmConfig(Section, kw_only=True):
    """Arm compliance controller (Fig. 15) and the PD servos of the arms."""

    stiffness: float = 50.0
    """Apparent hand stiffness of the compliance, N/m (section 8.2.1 measured 50)."""
    servo_kp: float = 8.0
    """Joint PD servo stiffness K of eq. 28, N·m/rad."""
    servo_kd: float = 0.2
    """Joint PD servo damping, N·m·s/rad."""
    Kp1: Annotated[float, Meta(ge=0.0, le=10.0)] = 0.5
    """Feedback gain: shoulder-pitch error to shoulder displacement."""
    Kp2: float = 1.0
    """Gain from shoulder displacement to hand displacement (IK stage)."""
    K_ff: Annotated[float, Meta(ge=0.0, le=0.5)] = 0.02
    """Feedforward gain: estimated F_x to hand displacement, m/N."""
    q_e_ref: float = 0.0
    """Reference shoulder-pitch position error q_e^ref, rad."""
    q_e_threshold: float = 0.005
    """Deadband on the shoulder-pitch error, rad."""
    force_threshold: float = 0.5
    """Deadband on the estimated F_x, N."""
    hand_range: float = 0.05
    """Operational range of the hands around their reference, ± m."""
    time_constant: float = 0.1
    """First-order lag of the hand offset toward its compliance target, s (smooths the loop)."""
    ik_iterations: int = 8
    """Damped least-squares iterations of the arm IK per tick (warm-started)."""
    ik_tolerance: float = 1e-7
    """The arm IK stops once every task error is below this, m (position) and rad (pitch)."""
    enabled: bool = True
    """Run the compliance controller (off: the arms hold their reference)."""
    hand_stiffness: float = 100.0
    """Passive stiffness of both hands together along the carrying axis of the simulated
    arms, N/m (the paper's 50-100 range); sets the wrist-pitch servo (common.robot_model)."""
    wrist_kd: float = 0.01
    """Wrist-pitch servo damping, N·m·s/rad."""


class EstimatorConfig(Section, kw_only=True):
    """Force and mass estimation (eqs. 25-29)."""

    force_process_noise: float = 0.5
    """Kalman process noise on the hand force, N²/s."""
    force_measurement_noise: float = 1.0
    """Kalman measurement noise on the hand force, N²."""
    mass_time_constant: float = 0.3
    """Low-pass time constant of the mass share, s."""
    force_deadband: float = 0.2
    """Forces below this are read as zero, N (section 8.2.1 deadbands)."""
    force_initial_std: float = 5.0
    """Initial 1-sigma of the hand force estimate, N."""
    force_regularization: float = 1e-6
    """Damping of the least-squares inversion of Jᵀ (eq. 27), (N·m)² per N² (near singular arms)."""
    velocity_time_constant: float = 0.1
    """Low-pass time constant of the CoM velocity from odometry differences, s."""


class SimConfig(Section, kw_only=True):
    """MuJoCo simulator."""

    physics_dt: float = 1.0 / 600.0
    """Physics step, s (10 substeps per control tick at 60 Hz)."""
    seed: int = 0
    """Seed of every noise source."""
    lockstep: bool = True
    """Wait for every command of tick k before stepping (deterministic)."""
    lockstep_timeout_s: Annotated[float, Meta(gt=0.0, le=60.0)] = 2.0
    """Wall time to wait for commands in lockstep before holding still, s."""
    encoder_resolution: float = 2.0 * 3.141592653589793 / 4096
    """Joint encoder quantum, rad (12-bit)."""
    odometry_noise: float = 0.002
    """Odometry position noise per tick, m (1 sigma)."""
    odometry_drift: float = 0.0005
    """Odometry drift per second of walking, m/s."""
    imu_noise: float = 0.01
    """IMU acceleration noise, m/s² (1 sigma)."""
    com_force_limit: float = 200.0
    """Force limit of the planar torso actuators, N."""
    com_torque_limit: float = 20.0
    """Torque limit of the torso yaw actuator, N·m."""
    com_bandwidth: float = 30.0
    """Natural frequency of the torso PD tracking the commanded CoM, rad/s."""
    com_damping_ratio: float = 1.0
    """Damping ratio of the torso PD tracking."""
    gyro_noise: float = 0.005
    """IMU gyro noise, rad/s (1 sigma)."""
    foot_force_noise: float = 0.5
    """Foot force sensor noise, N (1 sigma)."""
    swing_height: float = 0.02
    """Foot lift during swing, m."""
    slip_max: float = 0.2
    """Largest foot slip a fault may apply, m."""
    push_max: float = 200.0
    """Largest push force a fault may apply, N."""
    settle_s: float = 1.0
    """Physics time run at reset before tick 0 so the arms take the table load, s."""


class RobotConfig(Section, kw_only=True):
    """Which robot the simulator runs, and what counts as its fall."""

    model: Literal["cart_table", "g1"] = "cart_table"
    """``cart_table``: the planar cart-table torsos of services/simulator/sim.py (the
    paper's model); ``g1``: Unitree G1 humanoids on their legs
    (services/simulator/humanoid_world.py, needs the ``g1`` extra)."""
    fall_height: float = 0.5
    """A humanoid whose pelvis is lower than this has fallen, m (standing: 0.77 m)."""
    fall_tilt: float = 0.7
    """A humanoid whose torso tilts more than this from upright has fallen, rad."""


class G1WalkConfig(Section, kw_only=True):
    """The G1's walking controller (services/robot_agent/g1): a straight walk, forward,
    backward or sideways, or a turn in place."""

    steps: int = 22
    """Footsteps; the first is half a step, the last brings the feet together."""
    step_length: float = 0.10
    """Distance between successive footholds along x of the start heading, m (negative:
    backward)."""
    step_lateral: float = 0.0
    """Distance between successive footholds along y of the start heading, m (positive: to
    the left; the foot on that side steps first)."""
    turn_step: float = 0.0
    """Yaw between successive footholds, rad (positive: to the left, the left foot steps
    first); the step's x, y are along the yaw of the foot that stands."""
    start_s: float = 1.0
    """Double support before the first step (the CoM moves over the first stance foot), s."""
    single_support_s: float = 0.6
    """Swing duration of each step, s."""
    double_support_s: float = 0.2
    """Double support between steps, s."""
    end_s: float = 1.5
    """Standing after the last step, s."""
    reanchor: bool = True
    """Whether the plan, the ZMP reference and the preview's CoM follow each foothold as it
    lands (its leg-kinematics pose, services/robot_agent/g1/controller.py)."""
    zmp_ramp: bool = False
    """Whether the ZMP reference moves linearly from the standing sole to the landed one over
    each double support (False: it steps onto the landed sole at the landing), docs/g1.md."""
    swing_height: float = 0.04
    """Peak foot lift, m."""
    preview_horizon_s: float = 1.6
    """ZMP preview horizon, s (Kajita 2003)."""
    preview_R: float = 1e-6
    """Jerk weight of the preview controller (ZMP error weight 1)."""
    acc_limit: float = 30.0
    """Clip on the joint accelerations fed to the inverse dynamics, rad/s² (m/s² for the base)."""
    dcm_gain: float = 1.0
    """DCM feedback gain k of p_d = p_ref + (1 + k/ω)(ξ − ξ_ref), 1/s (the ankle
    stabilizer, services/robot_agent/g1/stabilizer.py)."""
    ankle_gain: float = 1.0
    """Fraction of the desired CoP shift p_d − p_ref the stance ankles' feed-forward torque
    applies (0: the walk runs open loop, and falls within about 4 s: docs/g1.md)."""


class Box(Section, kw_only=True, tag_field="kind", tag="box"):
    """A box obstacle; in a scenario file ``kind = "box"``."""

    x: float
    y: float
    yaw: float = 0.0
    size_x: float
    """Full length, m."""
    size_y: float
    """Full width, m."""
    height: float = 0.5


class Cylinder(Section, kw_only=True, tag_field="kind", tag="cylinder"):
    """A cylinder obstacle; in a scenario file ``kind = "cylinder"``."""

    x: float
    y: float
    radius: float
    height: float = 0.5


class Pose2D(Section, kw_only=True):
    x: float
    y: float
    yaw: float = 0.0
    """Heading of the carrying axis (robot 1 → robot 2), rad."""


class TableConfig(Section, kw_only=True):
    length: float = 0.6
    """Along the carrying axis, m."""
    width: float = 0.2
    mass: float = 0.3
    """Table alone, kg (light and rigid)."""
    height: float = 0.25
    """Table top height above the floor, m."""


class Fault(Section, kw_only=True):
    """A fault fired at a sim time: the same effect as the matching tandem/cmd/sim/* command."""

    at_s: float
    kind: Literal["slip", "push", "payload", "dropout"]
    robot: int = 2
    dx: float = 0.0
    dy: float = 0.0
    fx: float = 0.0
    fy: float = 0.0
    duration_s: float = 0.0
    mass: float = 0.0
    ticks: int = 0


class WorldConfig(Section, kw_only=True):
    size_x: float = 4.0
    """Map extent along x from 0, m."""
    size_y: float = 4.0
    """Map extent along y from 0, m."""
    obstacles: list[Box | Cylinder] = []
    start: Pose2D = Pose2D(x=0.5, y=0.5)
    """Start pose of the object's centre."""
    goal: Pose2D | None = None
    """Goal sent at start-up by the launcher (None: wait for tandem/cmd/goal)."""
    table: TableConfig = TableConfig()
    payload: float = 0.0
    """Mass on the table at start, kg (0 to 2.23)."""
    faults: list[Fault] = []


class Scenario(Section, kw_only=True):
    name: str = "default"
    description: str = ""
    world: WorldConfig = WorldConfig()
    model: ModelConfig = ModelConfig()
    mpc: MpcConfig = MpcConfig()
    gait: GaitConfig = GaitConfig()
    planner: PlannerConfig = PlannerConfig()
    fsm: FsmConfig = FsmConfig()
    arm: ArmConfig = ArmConfig()
    estimator: EstimatorConfig = EstimatorConfig()
    sim: SimConfig = SimConfig()
    robot: RobotConfig = RobotConfig()
    g1_walk: G1WalkConfig = G1WalkConfig()


RUNTIME_PARAMS: dict[str, tuple[str, ...]] = {
    "central_mpc": ("mpc.Q_e", "mpc.Q_d", "mpc.R", "mpc.reference_offset", "mpc.measured_feedback"),
    "robot_agent": ("arm.enabled", "arm.Kp1", "arm.K_ff", "fsm.hysteresis"),
    "planner": ("planner.safety_margin",),
    "simulator": ("sim.lockstep_timeout_s",),
}
"""Per service, the dotted parameters a user may change at run time by a put on …/params."""


class ConfigError(Rejected):
    """A scenario (a file, or a parameter set at run time) that cannot be used, with the
    source and the offending field."""


def load_scenario(path: str | Path | None = None) -> Scenario:
    """Read and validate a scenario file (TOML). ``None`` gives the default scenario."""
    path = Path(path) if path is not None else DEFAULT_SCENARIO
    try:
        raw = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"{path}: {exc}") from exc
    return scenario_from_dict(raw, source=str(path))


def scenario_from_dict(raw: dict, source: str = "<dict>") -> Scenario:
    """Validate a plain mapping as a scenario."""
    try:
        return msgspec.convert(raw, Scenario, strict=True)
    except msgspec.ValidationError as exc:
        raise ConfigError(f"{source}: {exc}") from exc


def scenario_to_dict(scenario: Scenario) -> dict:
    """The scenario as plain builtins (what is recorded as the MCAP attachment)."""
    return msgspec.to_builtins(scenario)


def get_param(scenario: Scenario, dotted: str) -> object:
    """Read ``section.field`` from a scenario."""
    section, _, name = dotted.partition(".")
    return getattr(getattr(scenario, section), name)


def set_param(scenario: Scenario, dotted: str, value: object) -> Scenario:
    """Return a copy of the scenario with ``section.field`` set, validated like a file."""
    raw = scenario_to_dict(scenario)
    section, _, name = dotted.partition(".")
    if section not in raw or name not in raw[section]:
        raise ConfigError(f"unknown parameter {dotted!r}")
    raw[section][name] = value
    return scenario_from_dict(raw, source=f"set {dotted}")
