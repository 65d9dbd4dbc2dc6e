"""Every message on the bus, as a typed struct (msgspec).

Rules (docs/architecture.md, "Messages and keys"):

- JSON on the wire, so a person can type a command with ``zenoh put``.
- Strict validation on decode: wrong types, missing fields, unknown fields, NaN/inf and
  oversized strings are rejected with a :class:`DecodeError` that says which field and why.
- Every message published by a service carries a :class:`Header`. Commands typed by a
  person (``cmd/*``) may leave it out.
- :func:`json_schema` gives each type's JSON Schema: the recorder writes it as the MCAP
  channel schema (encoding ``jsonschema``).

Frames: world frame is x forward along the map, y left, z up, origin at the map corner.
Units are SI unless a field says otherwise. Per-robot arrays are indexed by robot - 1.

Why one file of over 400 lines: it is the bus's schema, one flat struct per key with its
units, and :func:`json_schema` and :func:`decode` need the whole set in one place.
"""

from __future__ import annotations

import ast
import functools
import inspect
import itertools
import textwrap
from typing import Annotated, Any, Literal, TypeVar

import msgspec
from msgspec import Meta

from common.errors import Rejected

# -- constrained scalars ---------------------------------------------------------------------

MAX_MAGNITUDE = 1e9
"""Largest magnitude of any number on the bus (m, s, N, kg, rad alike): far beyond any
physical value of a table-carrying pair, far below where arithmetic on it overflows."""
TEXT_MAX = 2048
"""Longest free text (reasons), characters."""
REASON_MAX = 256
"""Longest reason a person types on a command, characters: what a service adds around it
stays within :data:`TEXT_MAX`."""
MAX_TICK = 10**9
"""Largest tick on the bus (193 days at 60 Hz)."""

Float = Annotated[
    float,
    Meta(ge=-MAX_MAGNITUDE, le=MAX_MAGNITUDE, description="finite float, |x| <= 1e9"),
]
Name = Annotated[str, Meta(max_length=64, pattern=r"^[A-Za-z0-9_./-]*$")]
Text = Annotated[str, Meta(max_length=TEXT_MAX)]
Reason = Annotated[str, Meta(max_length=REASON_MAX)]
RobotId = Annotated[int, Meta(ge=1, le=2)]
NonNeg = Annotated[float, Meta(ge=0.0, le=MAX_MAGNITUDE)]
Tick = Annotated[int, Meta(ge=0, le=MAX_TICK)]
Angle = Annotated[float, Meta(ge=-100.0, le=100.0, description="rad, |yaw| <= 100")]
"""A heading a person or a process sends: wrapped to [-π, π) by its receiver, refused
beyond ±100 rad (a unit or typing error, not a turn)."""
Vec2 = Annotated[list[Float], Meta(min_length=2, max_length=2)]
Vec3 = Annotated[list[Float], Meta(min_length=3, max_length=3)]
Quat = Annotated[list[Float], Meta(min_length=4, max_length=4, description="w, x, y, z")]
Series = Annotated[list[Float], Meta(max_length=10_000)]
MAX_ENTRIES = 64
"""Most entries of a per-joint, per-foot or per-robot list or mapping."""


class Message(msgspec.Struct, forbid_unknown_fields=True, kw_only=True, omit_defaults=False):
    """Base of every bus message."""


class Header(Message, kw_only=True):
    stamp: NonNeg
    """Simulation time of the tick this message belongs to, s."""
    tick: Tick
    """Control tick k (T = 1/60 s)."""
    sender: Name
    """Publishing service, e.g. ``robot_agent.1``."""
    seq: Annotated[int, Meta(ge=0, le=2**62)]
    """Per-publisher sequence number (gap = lost messages)."""


# -- user commands (cmd/*) -------------------------------------------------------------------


class Goal(Message, kw_only=True):
    """``tandem/cmd/goal``: where the object's centre must go."""

    x: Float
    """m, world frame."""
    y: Float
    """m, world frame."""
    yaw: Angle = 0.0
    """Heading of the carrying axis, rad (the planner wraps it to [-π, π))."""
    header: Header | None = None


class Stop(Message, kw_only=True):
    """``tandem/cmd/stop``: stop walking and hold (any JSON object, e.g. ``{}``)."""

    reason: Reason = "user"
    """Why, plain text (logged, and in the robots' states)."""
    header: Header | None = None


class Resume(Message, kw_only=True):
    """``tandem/cmd/resume``: resume after a stop."""

    reason: Reason = "user"
    """Why, plain text (logged)."""
    header: Header | None = None


class SlipCmd(Message, kw_only=True):
    """``tandem/cmd/sim/slip``: instantaneous foot slip of one robot."""

    robot: RobotId
    dx: Float
    """m, world frame."""
    dy: Float = 0.0
    """m, world frame."""
    header: Header | None = None


class PushCmd(Message, kw_only=True):
    """``tandem/cmd/sim/push``: external force on a robot's torso."""

    robot: RobotId
    fx: Float
    """N, world frame."""
    fy: Float = 0.0
    """N, world frame."""
    duration_s: Annotated[float, Meta(gt=0.0, le=10.0)]
    """How long the force acts, s."""
    header: Header | None = None


class PayloadCmd(Message, kw_only=True):
    """``tandem/cmd/sim/payload``: set the mass on the table."""

    mass: Annotated[float, Meta(ge=0.0, le=2.23)]
    """kg (the paper's range 0 to 2.23)."""
    header: Header | None = None


class DropoutCmd(Message, kw_only=True):
    """``tandem/cmd/sim/dropout``: a robot's sensors go silent for N ticks."""

    robot: RobotId
    ticks: Annotated[int, Meta(ge=1, le=10_000)]
    """How long the sensors stay silent, ticks (T = 1/60 s)."""
    header: Header | None = None


class ReplayCmd(Message, kw_only=True):
    """``tandem/cmd/replay``: pause, resume or toggle a running ``tandem replay --to-bus``."""

    action: Literal["pause", "resume", "toggle"]
    """What the player does: stop putting messages (its clock stands), go on, or switch."""
    header: Header | None = None


class ResetCmd(Message, kw_only=True):
    """``tandem/cmd/sim/reset``: back to the scenario's start."""

    header: Header | None = None


# -- simulator -------------------------------------------------------------------------------


class Clock(Message, kw_only=True):
    """``tandem/sim/clock``: published each tick, before the sensors."""

    header: Header
    mode: Literal["lockstep", "realtime"]
    """Lockstep (waits for every command) or real time (ticks on the wall clock)."""
    deadline_misses: Tick = 0
    """Ticks whose commands missed their deadline so far, count (real time only)."""
    sensing: Annotated[list[bool], Meta(min_length=2, max_length=2)] = msgspec.field(
        default_factory=lambda: [True, True]
    )
    """Per robot: its sensors are published this tick (False during a dropout)."""


class Sensors(Message, kw_only=True):
    """``tandem/robot/{i}/sensors``: what the hardware gives, nothing more."""

    header: Header
    robot: RobotId
    joint_positions: Annotated[dict[Name, Float], Meta(max_length=MAX_ENTRIES)]
    """Arm joint encoders (12-bit quantized), rad, by joint name."""
    motor_position_errors: Annotated[dict[Name, Float], Meta(max_length=MAX_ENTRIES)]
    """q_d − q per arm joint, rad (eq. 28)."""
    imu_acc: Vec3
    """Torso accelerometer, m/s², torso frame."""
    imu_gyro: Vec3
    """Torso gyro, rad/s, torso frame."""
    odometry: Vec3
    """Torso x, y (m) and yaw (rad) in the world frame, noisy and drifting."""
    foot_forces: Annotated[dict[Name, Float], Meta(max_length=MAX_ENTRIES)]
    """Normal force per foot (``left``, ``right``), N."""
    com_reference: Vec2 | None = None
    """The CoM reference the base is holding: x, y of the last ``com_cmd`` it took, m, world
    (the setpoint a position-controlled robot reports back); None before the first one."""
    rest_delta_xc: Float | None = None
    """``ComCmd.rest_delta_xc`` of the last ``com_cmd`` the base took, m (what the robot's
    controller received from the central MPC); None before the first one."""
    step_offset: Vec2 | None = None
    """``ComCmd.step_offset`` of the last ``com_cmd`` the base took, m, world axes; None
    before the first one."""
    steps_ended: bool = False
    """The robot takes no step its agent published: its agent went silent (its liveliness
    token gone, or no arm command within ``sim.lockstep_timeout_s``), so it finished the step
    it was in and stands, until new footsteps come."""


class RobotTruth(Message, kw_only=True):
    com: Vec3
    """True CoM position, m, world."""
    com_vel: Vec3
    """True CoM velocity, m/s, world."""
    com_acc: Vec3
    """True CoM acceleration, m/s², world."""
    yaw: Float
    """Torso heading about z, rad, world."""
    hands: Annotated[list[Vec3], Meta(max_length=2)]
    """Left, right hand positions, m, world."""
    hand_force: Vec3
    """Sum of forces the table exerts on the hands, N, world."""
    zmp: Vec2
    """Measured ZMP from the simulated physics (eq. A.7), m, world."""
    zmp_in_support: bool
    """Measured ZMP inside the current support polygon."""
    support_polygon: Annotated[list[Vec2], Meta(max_length=MAX_ENTRIES)]
    """Convex hull of the feet in contact, m, world."""
    feet: Annotated[list[Vec3], Meta(max_length=2)]
    """Left, right foot centre x, y (m) and heading (rad), world."""
    fallen: bool = False
    """The robot has fallen (a humanoid's pelvis too low or its torso too tilted,
    ``robot.fall_height`` / ``robot.fall_tilt``); the cart-table torsos never fall."""


class Truth(Message, kw_only=True):
    """``tandem/sim/truth``: ground truth for logs, plots and tests. No controller reads it."""

    header: Header
    robots: Annotated[list[RobotTruth], Meta(min_length=2, max_length=2)]
    """Robot 1's then robot 2's true state (world frame)."""
    table: Vec3
    """Table centre x, y (m) and heading of the carrying axis (rad), world."""
    payload: NonNeg
    """Mass on the table, kg."""
    carried_mass: NonNeg
    """Table + payload, kg (the model's m0)."""
    collision: bool
    """Any robot or table geom touching an obstacle."""
    dropouts: Annotated[list[Tick], Meta(max_length=2)] = msgspec.field(
        default_factory=lambda: [0, 0]
    )
    """Ticks of sensor dropout left per robot (0: publishing)."""


# -- robot agents ----------------------------------------------------------------------------


class Footstep(Message, kw_only=True):
    x: Float
    """Foot centre, m, world."""
    y: Float
    """Foot centre, m, world."""
    yaw: Float
    """Foot heading, rad, world."""
    side: Literal["left", "right"]
    """Which foot."""
    t_start: Float
    """Sim time the foot lands / support starts, s."""
    t_end: Float
    """Sim time support ends, s."""


class Footsteps(Message, kw_only=True):
    """``tandem/robot/{i}/footsteps`` and a robot's part of ``tandem/planner/footsteps``."""

    header: Header
    robot: RobotId
    steps: Annotated[list[Footstep], Meta(max_length=10_000)]
    """The footsteps from now on, in order (world frame, sim times)."""
    fsm_state: Annotated[int, Meta(ge=1, le=5)] = 1
    """Synchronization FSM state (Fig. 7), 1 to 5."""
    modified: bool = False
    """Steps were changed by the synchronization FSM."""


class RobotState(Message, kw_only=True):
    """``tandem/robot/{i}/state``: the agent's estimates."""

    header: Header
    robot: RobotId
    com: Vec3
    """Estimated CoM x, y (m) and yaw (rad), world (odometry)."""
    com_vel: Vec2
    """Estimated CoM velocity x, y, m/s, world (odometry)."""
    com_reference: Vec2 | None = None
    """The CoM reference this robot's base holds (``Sensors.com_reference``), m, world: a
    restarted central MPC continues from it (:meth:`CentralMpc.start_from_references`)."""
    rp_error: Vec2
    """Relative position error RP_err (x along the carrying axis, y lateral), m."""
    relative_pose: Vec3
    """Estimated partner torso pose in this torso's frame (eq. 22): x, y, yaw."""
    hand_position_error: Vec3
    """P_e of eq. 24, m, torso frame."""
    hand_orientation_error: Float
    """Angle of R_e of eq. 24, rad."""
    hand_force: Vec3
    """Estimated external force on the hands (eqs. 25-28, Kalman), N, torso frame."""
    mass_share: NonNeg
    """This robot's share of the carried mass (eq. 29), kg."""
    mass_share_std: NonNeg
    """1-sigma uncertainty of ``mass_share``, kg."""
    fsm_state: Annotated[int, Meta(ge=1, le=5)]
    """Synchronization FSM state (Fig. 7), 1 to 5."""
    walking: bool
    """The robot is stepping (not standing or held)."""
    reason: Text = ""
    """Why it is not walking (partner lost, stop command, ...)."""
    stop_requested: Text = ""
    """Non-empty while a stop is asked of this agent, its reason: a user stop (``cmd/stop``,
    not yet resumed) or the central MPC gone (its liveliness token vanished). Both agents hold
    from the tick after either one's state says so, so that the pair stops (and resumes) on
    the same tick however the news reached each of them."""
    plan_stamp: Float | None = None
    """Stamp of the planner's footsteps this agent walks, s; None before the first. Each agent
    stops while its partner's differs (:class:`~services.robot_agent.agent.RobotAgent`)."""
    object_pose: Vec3 | None = None
    """T_ob^{r_i} of eq. 21: table centre x, y (m) and yaw (rad) in this torso's frame; the
    partner combines it with its own into the relative pose (eq. 22)."""


class ArmCmd(Message, kw_only=True):
    """``tandem/robot/{i}/arm_cmd``: arm joint position targets."""

    header: Header
    robot: RobotId
    joint_targets: Annotated[dict[Name, Float], Meta(max_length=MAX_ENTRIES)]
    """rad, by joint name."""


# -- central MPC -----------------------------------------------------------------------------


class ComCmd(Message, kw_only=True):
    """``tandem/robot/{i}/com_cmd``: the CoM reference for the next tick."""

    header: Header
    robot: RobotId
    com: Vec2
    """CoM x, y, m, world."""
    com_vel: Vec2
    """CoM velocity x, y at the end of the tick, m/s, world."""
    com_acc: Vec2
    """CoM acceleration x, y at the end of the tick, m/s², world."""
    yaw: Float
    """Torso heading to hold, rad."""
    safe_stop: bool = False
    """True while the MPC holds the CoM because an input is stale or lost."""
    rest_delta_xc: Float | None = None
    """Δx_c* the MPC plans for the pair at rest with the mass its model carries, m (eqs.
    10-14 at rest, clipped by eq. 20): the separation beyond L the agents' RP_err is
    measured against."""
    step_offset: Vec2 | None = None
    """Offset the MPC asks this robot's coming steps to take, m, world axes: half the
    separation offset δ (robot 1 −δ/2, robot 2 +δ/2; across the carrying axis only beyond
    ``mpc.step_aside_deadband``), which puts both robots' feet back where the plan has
    them relative to each other after a slip (services/central_mpc/separation.py)."""


class MpcPlan(Message, kw_only=True):
    """``tandem/mpc/plan``: the horizon of this tick's solve, both axes."""

    header: Header
    com_pred: Annotated[list[Series], Meta(max_length=MAX_ENTRIES)]
    """Predicted CoM along the carrying axis, robot 1 then robot 2, m."""
    zmp_pred: Annotated[list[Series], Meta(max_length=MAX_ENTRIES)]
    """Predicted ZMP, same layout, m."""
    zmp_ref: Annotated[list[Series], Meta(max_length=MAX_ENTRIES)]
    """ZMP reference, same layout, m."""
    delta_xc: Float
    """Δx_c = x_c2 − x_c1 − L now, m."""
    solve_time_s: NonNeg
    """Wall time the QP solve took, s."""
    status: Name
    """The solver's status word (``solved``, ``closed_form``, ``hold``, ...)."""
    mass: NonNeg
    """Carried mass the model uses, kg."""
    safe_stop: bool = False
    """True while the MPC holds (an input stale or lost, a failed solve)."""


# -- planner ---------------------------------------------------------------------------------


class Path(Message, kw_only=True):
    """``tandem/planner/path``: the global path of the object's centre."""

    header: Header
    poses: Annotated[list[Vec3], Meta(max_length=100_000)]
    """x, y (m), yaw (rad), world."""
    cost_s: NonNeg
    """Path cost: its duration at the pair's speed, s."""
    expansions: Annotated[int, Meta(ge=0, le=2**62)]
    """Lattice nodes the search expanded, count."""
    goal: Goal
    """The goal this path reaches (world frame)."""


class PlannerFootsteps(Message, kw_only=True):
    """``tandem/planner/footsteps``: nominal footsteps of both robots."""

    header: Header
    robots: Annotated[list[Footsteps], Meta(min_length=2, max_length=2)]
    """Robot 1's then robot 2's nominal footsteps (world frame)."""


class GoalStatus(Message, kw_only=True):
    """``tandem/planner/goal_status``: how far the pair is from the goal it walks to.

    The planner publishes one when it accepts a goal, one a second of sim time while the
    pair walks, and one with ``reached`` (then no more until the next goal): the object's
    centre, as both agents estimate it, within ``planner.goal_tolerance_xy`` and
    ``goal_tolerance_yaw`` of the goal with both agents standing, for
    :data:`services.planner.progress.REACHED_HOLD_S`."""

    header: Header
    goal: Goal
    """The goal (world frame, heading wrapped)."""
    distance_m: NonNeg
    """Distance of the object's estimated centre to the goal, m."""
    heading_error_rad: NonNeg
    """|heading error| of the carrying axis, rad."""
    reached: bool
    """The goal is reached: this is the goal's last status."""


class PlanRequest(Message, kw_only=True):
    """Payload of a get on ``tandem/planner/plan`` (or the selector ``?x=..;y=..;yaw=..``)."""

    x: Float
    """Goal of the object's centre, m, world."""
    y: Float
    """Goal of the object's centre, m, world."""
    yaw: Angle = 0.0
    """rad (the planner wraps it to [-π, π))."""
    start: Vec3 | None = None
    """Start pose; default: the pair's current estimate."""


# -- service runtime -------------------------------------------------------------------------


class Status(Message, kw_only=True):
    """Reply of ``tandem/<service>/status``."""

    service: Name
    """The replying service."""
    uptime_s: NonNeg
    """Wall time since the service started, s."""
    tick: Tick
    """The tick the service is at (T = 1/60 s)."""
    counters: Annotated[dict[Name, int], Meta(max_length=1024)]
    """Event counts by name (messages received, errors, ...)."""
    last_error: Text = ""
    """The newest refusal or failure, plain text."""
    state: Name = "running"
    """``starting``, ``running``, ``stopping``, ``stopped`` or a service's own."""
    inputs: Annotated[list[Annotated[str, Meta(max_length=512)]], Meta(max_length=256)] = []
    """The keys whose payloads this service validates (its subscriptions and queryables)."""


class Error(Message, kw_only=True):
    """``tandem/<service>/error``: why an input was rejected."""

    header: Header
    service: Name
    """The service that refused the input."""
    key: Annotated[str, Meta(max_length=512)]
    """The key expression the refused input came on."""
    reason: Text
    """Why it was refused: the field and the limit, plain text."""
    payload_excerpt: Annotated[str, Meta(max_length=256)] = ""
    """The first 200 bytes of the refused payload, as text."""


class LogLine(Message, kw_only=True):
    """``tandem/<service>/log``: one line of a service's log (:mod:`common.logs`)."""

    header: Header
    level: Literal["debug", "info", "warning", "error"]
    """Severity."""
    line: Text
    """The logfmt line as written on stderr (``t=… level=… service=… msg=… k=v``)."""


class ParamSet(Message, kw_only=True):
    """A put on ``tandem/<service>/params``: one run-time parameter."""

    name: Name
    """Dotted, e.g. ``mpc.Q_d``."""
    value: bool | int | float | Name
    """A run-time parameter's value (:data:`common.config.RUNTIME_PARAMS`): a flag, a number
    (finite, as JSON has no other; its range is the parameter's, checked by the scenario
    schema so the reason names the parameter) or a short name."""


class Params(Message, kw_only=True):
    """Reply of a get on ``tandem/<service>/params``."""

    service: Name
    """The replying service."""
    values: dict[str, Any]
    """The scenario (:func:`common.config.scenario_to_dict`)."""
    writable: Annotated[list[Name], Meta(max_length=MAX_ENTRIES)]
    """The parameters a put on ``…/params`` may change, dotted names."""


# -- codec -----------------------------------------------------------------------------------

M = TypeVar("M", bound="Message")

_ENCODER = msgspec.json.Encoder()
_DECODERS: dict[type, msgspec.json.Decoder] = {}


class DecodeError(Rejected):
    """A payload that is not a valid message: ``str(exc)`` says which field and why."""


def encode(msg: Message) -> bytes:
    """Message → JSON bytes."""
    return _ENCODER.encode(msg)


def decode(payload: bytes | bytearray | memoryview, kind: type[M]) -> M:
    """JSON bytes → a validated message of ``kind``; raises :class:`DecodeError`.

    Non-finite numbers cannot get through: JSON has no NaN/Infinity literals (msgspec
    rejects them as malformed) and a number too large for a float is out of range.
    A payload off the bus goes through :func:`common.bus.decode` first, which bounds its
    size and nesting before any parsing.
    """
    data = bytes(payload)
    decoder = _DECODERS.get(kind)
    if decoder is None:
        decoder = _DECODERS[kind] = msgspec.json.Decoder(kind)
    try:
        msg = decoder.decode(data)
    except msgspec.ValidationError as exc:
        raise DecodeError(f"invalid {kind.__name__}: {exc}") from None
    except msgspec.DecodeError as exc:
        raise DecodeError(f"malformed JSON for {kind.__name__}: {exc}") from None
    return msg


@functools.cache
def field_docs(kind: type[Message]) -> dict[str, str]:
    """Each field's docstring (the string literal under it in the class body), by name."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(kind)))
    body = tree.body[0].body  # type: ignore[attr-defined]
    docs: dict[str, str] = {}
    for node, after in itertools.pairwise(body):
        if (
            isinstance(node, ast.AnnAssign)
            and isinstance(node.target, ast.Name)
            and isinstance(after, ast.Expr)
            and isinstance(after.value, ast.Constant)
            and isinstance(after.value.value, str)
        ):
            docs[node.target.id] = " ".join(after.value.value.split())
    return docs


SHARED_DOCS = {
    "header": "Sender, sim time of its tick (s), tick (T = 1/60 s) and sequence number.",
    "robot": "Robot number, 1 or 2.",
}
"""Descriptions of fields that many messages share, where their class says nothing."""


def json_schema(kind: type[Message]) -> dict:
    """The JSON Schema of one message type (self-contained, with ``$defs``).

    Each property's ``description`` is its field's docstring (units and frames), followed by
    the constraint its type states, if any (``finite float, |x| <= 1e9``).
    """
    schema = msgspec.json.schema(kind)
    for name, definition in schema.get("$defs", {}).items():
        struct = globals().get(name)
        if not (isinstance(struct, type) and issubclass(struct, Message)):
            continue
        docs = field_docs(struct)
        for field_name, prop in definition.get("properties", {}).items():
            doc = docs.get(field_name) or SHARED_DOCS.get(field_name)
            if doc:
                known = prop.get("description")
                prop["description"] = f"{doc} ({known})" if known else doc
    return schema


def clip_text(text: str, limit: int = TEXT_MAX) -> str:
    """``text`` cut to ``limit`` characters (a reason built from inputs stays publishable)."""
    return text if len(text) <= limit else text[: limit - 1] + "…"


def header(stamp: float, tick: int, sender: str, seq: int) -> Header:
    """Shorthand used by publishers (the bus layer fills ``seq``)."""
    return Header(stamp=stamp, tick=tick, sender=sender, seq=seq)
