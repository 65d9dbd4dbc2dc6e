"""Nominal footsteps of both robots along a global path (the footstep planner, section 7).

Robot 1 faces +θ and walks forward, robot 2 faces θ+π and walks backward (common.pair);
their torsos follow the object-centre path at ∓L/2 along the carrying axis.

Pace gait (section 8.2.3: "legs on the same side move at the same time"): the two feet on
the same side of the carrying axis swing together — robot 1's left with robot 2's right,
then robot 1's right with robot 2's left. Both robots therefore share one timeline.

Step sampling: the torso path of each robot is cut at poses P_0 … P_n so that from one
pose to the next each robot's torso moves, in its own frame at P_{k-1}, by at most
``along`` forward, ``lateral`` sideways (inside the ellipse of both) and ``yaw`` in heading,
where each limit is the smaller of the GaitConfig step limit and what the pair's nominal
speed covers in one step (walking_speed, planner.sidestep_speed, planner.turn_rate times
step_duration). Step j puts the swing foot at P_j beside the torso (± foot_separation/2).

Timeline (t = 0 at the path start; the agents shift it to sim time), Ts = step_duration,
r = double_support_ratio: initial double support [0, Ts); step j swings from
Ts + (j-1)·Ts and lands (1-r)·Ts later, the foot then supports until it lifts again two
steps later. A last step brings the trailing foot beside the leading one at P_n; both feet
then support until one step duration after it lands. Each :class:`Footstep` has
``t_start`` = landing time (0 for the initial stance) and ``t_end`` = lift-off time.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np

from common.config import Scenario
from common.geometry import wrap_angle
from common.messages import Footstep, Footsteps, Header, PlannerFootsteps
from common.pair import robot_pose
from common.world_map import WorldMap
from services.planner.errors import FootstepCollision

Pose = tuple[float, float, float]

FIRST_SWING = {1: "left", 2: "right"}
"""Pace gait: both feet on the +lateral side of the carrying axis swing first."""


def step_limits(scenario: Scenario) -> tuple[float, float, float]:
    """Per-step torso motion (along m, lateral m, yaw rad) for the nominal pace gait."""
    g, pc = scenario.gait, scenario.planner
    ts = g.step_duration
    return (
        min(g.step_length_max, g.walking_speed * ts),
        min(g.step_lateral_max, pc.sidestep_speed * ts),
        min(g.step_yaw_max, pc.turn_rate * ts),
    )


def _densify(poses: Sequence[Pose], step: float = 0.002, yaw_step: float = 0.002) -> list[Pose]:
    """Fine (x, y, θ) interpolation of a path, θ unwrapped between consecutive poses."""
    out: list[Pose] = [tuple(map(float, poses[0]))]  # type: ignore[list-item]
    for a, b in itertools.pairwise(poses):
        dth = wrap_angle(b[2] - a[2])
        n = max(
            1,
            math.ceil(math.hypot(b[0] - a[0], b[1] - a[1]) / step),
            math.ceil(abs(dth) / yaw_step),
        )
        for k in range(1, n + 1):
            out.append(
                (a[0] + (b[0] - a[0]) * k / n, a[1] + (b[1] - a[1]) * k / n, out[-1][2] + dth / n)
            )
    return out


def _torso_paths(centres: np.ndarray, L: float) -> dict[int, np.ndarray]:
    """(N, 3) torso poses of each robot (yaw unwrapped), from object-centre poses."""
    out = {}
    for robot in (1, 2):
        p = np.array([robot_pose(tuple(c), L, robot) for c in centres])
        p[:, 2] = centres[:, 2] + (0.0 if robot == 1 else math.pi)
        out[robot] = p
    return out


def sample_stances(poses: Sequence[Pose], scenario: Scenario) -> tuple[list[int], np.ndarray]:
    """Densified path (N, 3) and the indices into it where a step lands (0 … N-1)."""
    along, lateral, yaw = step_limits(scenario)
    dense = np.array(_densify(poses))
    torsos = _torso_paths(dense, scenario.model.L)
    n = len(dense)
    idx = [0]
    while idx[-1] < n - 1:
        k = idx[-1]
        ok = np.ones(n - k - 1, dtype=bool)
        for p in torsos.values():
            d = p[k + 1 :] - p[k]
            c, s = math.cos(p[k, 2]), math.sin(p[k, 2])
            fwd, lat = c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]
            ok &= ((fwd / along) ** 2 + (lat / lateral) ** 2 <= 1.0 + 1e-9) & (
                np.abs(d[:, 2]) <= yaw + 1e-9
            )
        # Largest reachable index before the first violation (at least one dense step).
        bad = np.flatnonzero(~ok)
        last_ok = (bad[0] if bad.size else len(ok)) - 1
        idx.append(k + 1 + max(last_ok, 0))
    return idx, dense


def _foot(torso: np.ndarray, side: str, separation: float) -> Pose:
    sign = 1.0 if side == "left" else -1.0
    x, y, th = torso
    return (
        float(x - sign * 0.5 * separation * math.sin(th)),
        float(y + sign * 0.5 * separation * math.cos(th)),
        wrap_angle(float(th)),
    )


def plan_footsteps(
    poses: Sequence[Pose], scenario: Scenario, world_map: WorldMap | None = None
) -> tuple[list[Footstep], list[Footstep]]:
    """Nominal footsteps (robot 1, robot 2) along an object-centre path.

    ``poses``: (x, y m, θ rad) of the object centre, world frame, e.g. ``PlanResult.poses``.
    Every foot sole (gait.foot_length × foot_width) is checked against ``world_map``
    (default: the scenario's, inflated by planner.safety_margin); a collision raises
    :class:`FootstepCollision`.
    """
    if len(poses) == 0:
        raise ValueError("empty path")
    g = scenario.gait
    ts, r = g.step_duration, g.double_support_ratio
    idx, dense = sample_stances(poses, scenario)
    torsos = _torso_paths(dense, scenario.model.L)
    n = len(idx) - 1
    t0 = ts
    t_stop = t0 + n * ts + (1.0 - r) * ts + ts  # the closing step lands, then stand for Ts
    result: dict[int, list[Footstep]] = {}
    for robot in (1, 2):
        path = torsos[robot][idx]
        first = FIRST_SWING[robot]
        other = "right" if first == "left" else "left"
        steps: list[Footstep] = []

        def add(
            pose: Pose, side: str, t_start: float, t_end: float, steps: list[Footstep] = steps
        ) -> None:
            steps.append(
                Footstep(x=pose[0], y=pose[1], yaw=pose[2], side=side, t_start=t_start, t_end=t_end)
            )

        if n == 0:
            add(_foot(path[0], first, g.foot_separation), first, 0.0, t_stop)
            add(_foot(path[0], other, g.foot_separation), other, 0.0, t_stop)
            result[robot] = steps
            continue
        add(_foot(path[0], first, g.foot_separation), first, 0.0, t0)
        add(_foot(path[0], other, g.foot_separation), other, 0.0, t0 + ts)
        # Steps 1..n to the sampled poses, then step n+1 closes the stance at P_n.
        for j in range(1, n + 2):
            side = first if j % 2 == 1 else other
            torso = path[min(j, n)]
            land = t0 + (j - 1) * ts + (1.0 - r) * ts
            lift = t0 + (j + 1) * ts if j < n else t_stop
            add(_foot(torso, side, g.foot_separation), side, land, lift)
        result[robot] = steps

    wm = world_map if world_map is not None else WorldMap.from_scenario(scenario)
    for robot, steps in result.items():
        arr = np.array([[s.x, s.y, s.yaw] for s in steps])
        hit = wm.rects_collide(arr, g.foot_length, g.foot_width)
        if hit.any():
            k = int(np.flatnonzero(hit)[0])
            s = steps[k]
            raise FootstepCollision(
                f"robot {robot} footstep {k} ({s.side}) at ({s.x:.3f}, {s.y:.3f}) m lands within "
                f"{wm.margin} m of an obstacle or the map border"
            )
    return result[1], result[2]


def planner_footsteps_message(
    steps1: list[Footstep], steps2: list[Footstep], header: Header
) -> PlannerFootsteps:
    """Wrap both robots' footsteps as the ``tandem/planner/footsteps`` message."""
    return PlannerFootsteps(
        header=header,
        robots=[
            Footsteps(header=header, robot=1, steps=steps1),
            Footsteps(header=header, robot=2, steps=steps2),
        ],
    )
