"""The typed schema of a campaign spec: the distribution trials are drawn from.

Every range is ``[low, high]`` (inclusive, low ≤ high) in the unit the field names; a
sampled value is uniform in it (integers: every integer in it equally likely). Bounds that
the simulator or the paper fix (payload ≤ 2.23 kg, slip ≤ sim.slip_max, ...) are checked
when the spec is read, like a scenario (:mod:`common.config`).
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Annotated

import msgspec
from msgspec import Meta

from common.config import ConfigError

CAMPAIGN_DIR = Path(__file__).resolve().parent.parent / "campaigns"

Length = Annotated[float, Meta(ge=0.0, le=50.0)]
"""m."""
Span = tuple[float, float]
"""[low, high], in the unit of its field."""
Count = tuple[Annotated[int, Meta(ge=0, le=20)], Annotated[int, Meta(ge=0, le=20)]]
"""[low, high] number of items."""
Probability = Annotated[float, Meta(ge=0.0, le=1.0)]


def _bounded(lo: float, hi: float) -> object:
    value = Annotated[float, Meta(ge=lo, le=hi)]
    return tuple[value, value]


class SpecSection(msgspec.Struct, forbid_unknown_fields=True, kw_only=True, frozen=True):
    """Base of every spec section: unknown keys are an error; every range is ordered."""

    def __post_init__(self) -> None:
        for name in self.__struct_fields__:
            value = getattr(self, name)
            if isinstance(value, tuple) and len(value) == 2 and value[0] > value[1]:
                raise ValueError(f"{name}: low {value[0]} > high {value[1]}")


class RoomSpec(SpecSection, kw_only=True):
    """A rectangular room with random obstacles, maybe a corridor and an L-turn."""

    size_x: _bounded(1.5, 20.0) = (2.5, 4.0)  # type: ignore[valid-type]
    """Room extent along x, m."""
    size_y: _bounded(1.5, 20.0) = (2.5, 4.0)  # type: ignore[valid-type]
    """Room extent along y, m."""
    obstacles: Count = (0, 3)
    """Number of free-standing obstacles (boxes with yaw and cylinders, half each)."""
    box_size: _bounded(0.05, 2.0) = (0.2, 0.5)  # type: ignore[valid-type]
    """Side of a box obstacle (each side drawn apart), m."""
    cylinder_radius: _bounded(0.05, 1.0) = (0.1, 0.25)  # type: ignore[valid-type]
    """Radius of a cylinder obstacle, m."""
    corridor_probability: Probability = 0.0
    """Chance that a wall crosses the route at its middle, square to it, with one gap (a
    short corridor) the pair must pass."""
    corridor_width: _bounded(0.3, 5.0) = (1.2, 1.6)  # type: ignore[valid-type]
    """Width of the gap, m (the pair is 1 m long robot back to robot back)."""
    corridor_offset: _bounded(-3.0, 3.0) = (-0.3, 0.3)  # type: ignore[valid-type]
    """Gap centre along the wall from the straight route, m."""
    wall_thickness: _bounded(0.05, 1.0) = (0.1, 0.3)  # type: ignore[valid-type]
    """Thickness of the wall (the corridor's length), m."""
    l_turn_probability: Probability = 0.0
    """Chance (when no corridor is drawn) that the room is an L-shaped hallway instead
    (:mod:`campaign.l_turn`): the route turns 90° around its corner, a box filling the
    inner corner blocks the straight line start → goal. It has its own size, start, goal
    and no free-standing obstacles (one in an arm would close it)."""
    l_turn_overhang: _bounded(0.0, 3.0) = (0.2, 0.5)  # type: ignore[valid-type]
    """How far each arm of the L reaches past the pair's end at the start and at the goal
    (the far robot's back plus planner.safety_margin), m."""
    l_turn_width: _bounded(0.5, 5.0) = (0.7, 0.85)  # type: ignore[valid-type]
    """Width of each arm of the L, m (the pair is 0.3 m wide and up to 1.1 m long robot
    back to robot back; 0.4 m wide with the planner's safety margin)."""
    l_turn_leg: _bounded(0.1, 10.0) = (0.9, 1.0)  # type: ignore[valid-type]
    """Start centre → the corner square's centre, and that centre → goal centre, each drawn
    apart, m. Its low end must exceed ``l_turn_width``'s high end: then the straight route
    start → goal crosses the block."""
    l_turn_heading: _bounded(-0.5, 0.5) = (-0.1, 0.1)  # type: ignore[valid-type]
    """Start heading off the first arm's direction, and goal heading off the second's, each
    drawn apart, rad (the route's turn is ±π/2 plus both)."""
    clearance: Length = 0.7
    """Free-standing obstacles keep this far from the start and the goal centres, m."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.l_turn_leg[0] <= self.l_turn_width[1]:
            raise ValueError(
                f"l_turn_leg: low {self.l_turn_leg[0]} ≤ l_turn_width's high "
                f"{self.l_turn_width[1]}: the straight route could miss the L's block"
            )


class RouteSpec(SpecSection, kw_only=True):
    """Start and goal poses of the table's centre, drawn in the room."""

    distance: _bounded(0.0, 20.0) = (0.6, 1.4)  # type: ignore[valid-type]
    """Straight-line distance start → goal, m."""
    turn: _bounded(-3.15, 3.15) = (-1.6, 1.6)  # type: ignore[valid-type]
    """Goal heading minus start heading, rad."""
    max_plan_s: Annotated[float, Meta(gt=0.0)] = 75.0
    """Longest plan accepted (its last step's end), s: a longer route is re-drawn."""
    l_turn_max_plan_s: Annotated[float, Meta(gt=0.0)] = 90.0
    """Longest plan accepted in an L-turn room, s: its route is the two legs of the L
    (1.8–2.0 m at the pair's 0.03 m/s, plus the turn), longer than a straight one."""
    max_redraws: Annotated[int, Meta(ge=0, le=1000)] = 50
    """Re-draws of room, start and goal allowed before the trial is an exception."""


class LoadSpec(SpecSection, kw_only=True):
    """The carried object: the table (known to the model) and a payload (unknown to it)."""

    payload: _bounded(0.0, 2.23) = (0.0, 2.23)  # type: ignore[valid-type]
    """Mass on the table at start, kg (``world.payload``; the model's m0 stays the table's)."""
    table_mass: _bounded(0.05, 3.0) = (0.3, 0.3)  # type: ignore[valid-type]
    """Table alone, kg (``world.table.mass`` = ``model.m0``)."""
    table_length: _bounded(0.3, 1.5) = (0.6, 0.6)  # type: ignore[valid-type]
    """Table length along the carrying axis, m (``model.L`` = this + 0.2, the hands)."""


class SlipSpec(SpecSection, kw_only=True):
    """Foot slips (``kind = "slip"``): either robot, any direction, any time of the walk."""

    count: Count = (0, 0)
    magnitude: _bounded(0.0, 0.2) = (0.0, 0.03)  # type: ignore[valid-type]
    """Slip distance, m (≤ sim.slip_max)."""


class PushSpec(SpecSection, kw_only=True):
    """Pushes on a torso (``kind = "push"``): either robot, any direction, any time."""

    count: Count = (0, 0)
    force: _bounded(0.0, 200.0) = (0.0, 6.0)  # type: ignore[valid-type]
    """Horizontal force, N (≤ sim.push_max)."""
    duration: _bounded(0.017, 10.0) = (0.1, 0.3)  # type: ignore[valid-type]
    """How long it pushes, s."""


class DropoutSpec(SpecSection, kw_only=True):
    """Sensor dropouts (``kind = "dropout"``): a robot's sensors silent for a few ticks."""

    count: Count = (0, 0)
    ticks: Count = (1, 3)
    """Length of one dropout, ticks (1/60 s each)."""


class FaultsSpec(SpecSection, kw_only=True):
    """Mishaps during the walk; each fires at a time uniform over the plan's duration."""

    slip: SlipSpec = SlipSpec()
    push: PushSpec = PushSpec()
    dropout: DropoutSpec = DropoutSpec()


class CampaignSpec(SpecSection, kw_only=True):
    """A distribution of trials and how each runs."""

    name: str = "campaign"
    description: str = ""
    base: str = "default"
    """Scenario every trial starts from (``scenarios/<base>.toml``): all the controllers'
    parameters; its world is replaced by the sampled one."""
    trials: Annotated[int, Meta(ge=1)] = 100
    """Trials run when ``--trials`` is not given."""
    seed: int = 0
    """Campaign seed when ``--seed`` is not given."""
    settle_s: Annotated[float, Meta(ge=0.0, le=60.0)] = 3.0
    """Sim time run after the plan's last step ends before the outcome is scored, s."""
    room: RoomSpec = RoomSpec()
    route: RouteSpec = RouteSpec()
    load: LoadSpec = LoadSpec()
    faults: FaultsSpec = FaultsSpec()


def load_spec(path: str | Path) -> CampaignSpec:
    """Read and validate a campaign spec file (TOML)."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text())
        return msgspec.convert(raw, CampaignSpec, strict=True)
    except (OSError, tomllib.TOMLDecodeError, msgspec.ValidationError) as exc:
        raise ConfigError(f"{path}: {exc}") from exc
