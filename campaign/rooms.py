"""Random rooms: seeded obstacles and a corridor wall, as scenario worlds (the L-turn
hallway is :mod:`campaign.l_turn`).

Shared with the planner benchmark (:func:`random_obstacles` is its map generator). Every
function draws only from the ``rng`` it is given, in a fixed order, so a room is a pure
function of the generator's state.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from campaign.spec import RoomSpec
from common.config import Box, Cylinder

Point = tuple[float, float]
"""x, y, m, world."""
L_TURN_NONE = {
    "l_turn": 0.0,
    "l_turn_width": 0.0,
    "l_turn_leg_in": 0.0,
    "l_turn_leg_out": 0.0,
    "l_turn_side": 0.0,
}
"""The L-turn columns of a room that is not an L (:class:`campaign.l_turn.LTurnRoom`)."""


def random_obstacles(
    rng: np.random.Generator,
    count: int,
    size_x: float,
    size_y: float,
    keep_clear: Sequence[Point] = (),
    clearance: float = 1.5,
    border: float = 0.5,
    box_size: tuple[float, float] = (0.2, 0.8),
    cylinder_radius: tuple[float, float] = (0.1, 0.35),
) -> list[Box | Cylinder]:
    """``count`` obstacles, half boxes (random yaw) and half cylinders on average, with their
    centres at least ``border`` (m) inside the room and ``clearance`` (m) from every point of
    ``keep_clear`` (fewer if 1000 draws per obstacle find no room). Box sides (m) and
    cylinder radii (m) are uniform in their ranges."""
    obstacles: list[Box | Cylinder] = []
    for _ in range(1000 * count):  # bounded: a room too small for its clearances has fewer
        if len(obstacles) == count:
            break
        x, y = rng.uniform(border, size_x - border), rng.uniform(border, size_y - border)
        if any(math.hypot(x - px, y - py) < clearance for px, py in keep_clear):
            continue
        if rng.random() < 0.5:
            sx, sy = rng.uniform(*box_size, 2)
            yaw = float(rng.uniform(-math.pi, math.pi))
            obstacles.append(
                Box(x=float(x), y=float(y), yaw=yaw, size_x=float(sx), size_y=float(sy))
            )
        else:
            radius = float(rng.uniform(*cylinder_radius))
            obstacles.append(Cylinder(x=float(x), y=float(y), radius=radius))
    return obstacles


def _wall(centre: Point, yaw: float, length: float, thickness: float) -> Box:
    return Box(x=centre[0], y=centre[1], yaw=yaw, size_x=length, size_y=thickness)


def corridor_wall(
    start: Point, goal: Point, span: float, gap: float, offset: float, thickness: float
) -> list[Box]:
    """Two boxes forming a wall square to the route start → goal through its midpoint, ``span``
    (m) long on each side, with a ``gap`` (m) wide opening centred ``offset`` (m) along the
    wall from the route (positive: to the route's left)."""
    mx, my = 0.5 * (start[0] + goal[0]), 0.5 * (start[1] + goal[1])
    heading = math.atan2(goal[1] - start[1], goal[0] - start[0])
    ux, uy = -math.sin(heading), math.cos(heading)  # along the wall, the route's left
    walls = []
    for side in (1.0, -1.0):
        near = offset + side * 0.5 * gap  # the gap's edge on this side, along the wall
        far = side * span
        centre_s = 0.5 * (near + far)
        walls.append(
            _wall(
                (mx + centre_s * ux, my + centre_s * uy),
                heading + math.pi / 2,
                abs(far - near),
                thickness,
            )
        )
    return walls


def room_obstacles(
    rng: np.random.Generator, spec: RoomSpec, size: Point, start: Point, goal: Point
) -> tuple[list[Box | Cylinder], dict[str, float]]:
    """The obstacles of one room around a route, and the features drawn (columns of a
    trial's row: ``corridor``, ``l_turn`` as 0/1 and their sizes, m). With ``l_turn`` = 1
    the caller replaces the room by an L-turn room (:func:`campaign.l_turn.l_turn_room`);
    the obstacles drawn here are then unused, drawn so that the generator's next draws do
    not depend on it."""
    span = math.hypot(*size)
    features = {"corridor": 0.0, "corridor_width": 0.0, **L_TURN_NONE}
    walls: list[Box | Cylinder] = []
    # Always the same draws, whatever is used, so a feature's presence changes nothing else.
    corridor = rng.random() < spec.corridor_probability
    width = float(rng.uniform(*spec.corridor_width))
    offset = float(rng.uniform(*spec.corridor_offset))
    thickness = float(rng.uniform(*spec.wall_thickness))
    l_turn = rng.random() < spec.l_turn_probability
    # Two draws no room uses (the first L-turn design's wall), kept so that the draws after
    # them stay those of the campaigns measured before.
    rng.uniform(*spec.l_turn_overhang)
    rng.random()
    if corridor:
        walls += corridor_wall(start, goal, span, width, offset, thickness)
        features.update(corridor=1.0, corridor_width=width)
    elif l_turn:
        features.update(l_turn=1.0)
    count = int(rng.integers(spec.obstacles[0], spec.obstacles[1] + 1))
    walls += random_obstacles(
        rng,
        count,
        size[0],
        size[1],
        (start, goal),
        spec.clearance,
        0.3,
        spec.box_size,
        spec.cylinder_radius,
    )
    return walls, features
