"""L-turn rooms: an L-shaped hallway whose corner the pair's route turns by 90°.

In the room's own frame the corner square (where the two arms cross, ``width`` × ``width``,
m) is centred at the origin; the first arm runs from it along −x, the second along +y (a
left turn; a right turn mirrors y). The start's centre is ``leg_in`` (m) down the first arm,
the goal's ``leg_out`` (m) up the second, and each arm reaches ``overhang`` (m) past the
pair's end there (``reach``: the back of the far robot plus the planner's safety margin).
The room is the L's bounding box; one box, the *block*, fills its inner corner
(x ≤ −width/2, y ≥ width/2), so the room's free space is the L. The start heading lies
along the first arm (either way: the pair walks forward or backward), the goal heading is
the start's turned by 90° toward the turn, each off by ``l_turn_heading`` (rad).

The straight route start → goal crosses the block whenever both legs are longer than the
width (the segment from (−a, 0) to (0, b) enters x ≤ −w/2, y ≥ w/2 iff w/2·(1/a + 1/b) < 1);
the spec checks ``l_turn_leg`` low > ``l_turn_width`` high. The room is then turned to one
of the four axis directions (the map is axis-aligned) and placed with its corner at the
origin. Every draw comes from the generator given, in a fixed order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from campaign.spec import RoomSpec
from common.config import Box
from common.geometry import wrap_angle

Point = tuple[float, float]
"""x, y, m, world."""
Pose = tuple[float, float, float]
"""x, y (m), yaw (rad), world."""


@dataclass(frozen=True)
class LTurnRoom:
    """One L-turn room in world coordinates (origin at the room's corner)."""

    size: Point
    """Room extent along x and y, m."""
    start: Pose
    goal: Pose
    block: Box
    """The box filling the L's inner corner."""
    features: dict[str, float]
    """Row columns: ``l_turn`` = 1, ``l_turn_width``, ``l_turn_leg_in``, ``l_turn_leg_out``
    (m), ``l_turn_side`` (+1 left, −1 right)."""


def pair_reach(L: float, robot_depth: float, margin: float) -> float:
    """Object centre → the far end of a robot's body along the carrying axis, plus the
    planner's safety margin, m (``model.L``, ``planner.robot_depth``, ``planner.safety_margin``)."""
    return 0.5 * L + 0.5 * robot_depth + margin


def l_turn_room(rng: np.random.Generator, spec: RoomSpec, reach: float) -> LTurnRoom:
    """Draw an L-turn room for a pair whose ends reach ``reach`` (m) from its centre."""
    width = float(rng.uniform(*spec.l_turn_width))
    leg_in = float(rng.uniform(*spec.l_turn_leg))
    leg_out = float(rng.uniform(*spec.l_turn_leg))
    overhang = float(rng.uniform(*spec.l_turn_overhang))
    side = 1.0 if rng.random() < 0.5 else -1.0
    backward = rng.random() < 0.5
    yaw_in = float(rng.uniform(*spec.l_turn_heading))
    yaw_out = float(rng.uniform(*spec.l_turn_heading))
    quarter = int(rng.integers(0, 4))
    half = 0.5 * width
    # The room's own frame (left turn): the bounding box and the block, m.
    x_lo, x_hi = -(leg_in + reach + overhang), half
    y_lo, y_hi = -half, leg_out + reach + overhang
    block_x, block_y = (x_lo, -half), (half, y_hi)
    start_yaw = (math.pi if backward else 0.0) + yaw_in
    goal_yaw = start_yaw + 0.5 * math.pi + yaw_out

    rot = quarter * 0.5 * math.pi
    c, s = round(math.cos(rot)), round(math.sin(rot))

    def turned(x: float, y: float) -> Point:
        y *= side
        return c * x - s * y, s * x + c * y

    corners = [turned(x, y) for x in (x_lo, x_hi) for y in (y_lo, y_hi)]
    ox, oy = min(p[0] for p in corners), min(p[1] for p in corners)

    def place(x: float, y: float) -> Point:
        tx, ty = turned(x, y)
        return tx - ox, ty - oy

    def heading(yaw: float) -> float:
        return wrap_angle(side * yaw + rot)

    size = (
        max(p[0] for p in corners) - ox,
        max(p[1] for p in corners) - oy,
    )
    sx, sy = place(-leg_in, 0.0)
    gx, gy = place(0.0, leg_out)
    bx, by = place(0.5 * sum(block_x), 0.5 * sum(block_y))
    block = Box(
        x=bx,
        y=by,
        yaw=rot,
        size_x=block_x[1] - block_x[0],
        size_y=block_y[1] - block_y[0],
    )
    features = {
        "l_turn": 1.0,
        "l_turn_width": width,
        "l_turn_leg_in": leg_in,
        "l_turn_leg_out": leg_out,
        "l_turn_side": side,
    }
    return LTurnRoom(
        size=size,
        start=(sx, sy, heading(start_yaw)),
        goal=(gx, gy, heading(goal_yaw)),
        block=block,
        features=features,
    )
