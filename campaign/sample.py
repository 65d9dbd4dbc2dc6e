"""One trial's scenario drawn from a campaign spec: room, route, load and faults.

A trial is a pure function of (spec, campaign seed, trial seed): every draw comes from
``numpy.random.default_rng([campaign_seed, trial_seed])``, in a fixed order. A room, start
or goal the planner refuses (start or goal in collision, no path, a footstep on an
obstacle) or a plan longer than ``route.max_plan_s`` (an L-turn room's:
``route.l_turn_max_plan_s``) is drawn again from the same generator; the row counts the
re-draws.

A trial's first draw fixes its kind: an L-turn trial (that draw's ``l_turn`` feature,
:mod:`campaign.l_turn`) re-draws L-turn rooms only, any other trial re-draws a draw whose
feature says L-turn. So the share of L-turn trials is the share of first draws that are
L-turns (``room.l_turn_probability`` × (1 − ``room.corridor_probability``)), whatever the
planner refuses, and a trial that is no L-turn makes the draws it made before L-turn rooms
existed.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import msgspec
import numpy as np

from campaign.l_turn import l_turn_room, pair_reach
from campaign.rooms import room_obstacles
from campaign.spec import CampaignSpec, FaultsSpec
from common import config as cfg
from common.geometry import wrap_angle
from services.planner.errors import PlanningError
from services.planner.footsteps import plan_footsteps
from services.planner.search import Planner

HAND_SPAN = 0.2
"""model.L − table length: the two hand offsets (x1_href − x2_href), m."""
WALL_MARGIN = 0.7
"""Start and goal centres keep this far from the room's border, m (half the pair + some)."""


class SamplingError(RuntimeError):
    """No plannable room, start and goal within ``route.max_redraws`` re-draws."""


@dataclass(frozen=True)
class Trial:
    """A sampled trial: its scenario and the sampled parameters (a row's columns)."""

    scenario: cfg.Scenario
    params: dict[str, float | int | str]
    """Flat, CSV-ready: sizes m, angles rad, masses kg, forces N, times s."""
    plan_end_s: float
    """Sim time the plan's last step ends, s."""


def _uniform(rng: np.random.Generator, span: tuple[float, float]) -> float:
    return float(rng.uniform(span[0], span[1]))


def _integer(rng: np.random.Generator, span: tuple[int, int]) -> int:
    return int(rng.integers(span[0], span[1] + 1))


def _direction(rng: np.random.Generator, magnitude: float) -> tuple[float, float]:
    angle = float(rng.uniform(-math.pi, math.pi))
    return magnitude * math.cos(angle), magnitude * math.sin(angle)


def sample_faults(rng: np.random.Generator, spec: FaultsSpec, duration_s: float) -> list[cfg.Fault]:
    """Slips, pushes and dropouts at times uniform in [0, duration_s], sorted by time."""
    faults = []
    for _ in range(_integer(rng, spec.slip.count)):
        at, robot = _uniform(rng, (0.0, duration_s)), _integer(rng, (1, 2))
        dx, dy = _direction(rng, _uniform(rng, spec.slip.magnitude))
        faults.append(cfg.Fault(at_s=at, kind="slip", robot=robot, dx=dx, dy=dy))
    for _ in range(_integer(rng, spec.push.count)):
        at, robot = _uniform(rng, (0.0, duration_s)), _integer(rng, (1, 2))
        fx, fy = _direction(rng, _uniform(rng, spec.push.force))
        dur = _uniform(rng, spec.push.duration)
        faults.append(cfg.Fault(at_s=at, kind="push", robot=robot, fx=fx, fy=fy, duration_s=dur))
    for _ in range(_integer(rng, spec.dropout.count)):
        at, robot = _uniform(rng, (0.0, duration_s)), _integer(rng, (1, 2))
        ticks = _integer(rng, spec.dropout.ticks)
        faults.append(cfg.Fault(at_s=at, kind="dropout", robot=robot, ticks=ticks))
    return sorted(faults, key=lambda f: f.at_s)


def _fault_columns(faults: list[cfg.Fault]) -> dict[str, float | int | str]:
    slips = [math.hypot(f.dx, f.dy) for f in faults if f.kind == "slip"]
    pushes = [math.hypot(f.fx, f.fy) for f in faults if f.kind == "push"]
    drops = [f.ticks for f in faults if f.kind == "dropout"]
    return {
        "slip_count": len(slips),
        "slip_max_m": max(slips, default=0.0),
        "push_count": len(pushes),
        "push_max_n": max(pushes, default=0.0),
        "dropout_count": len(drops),
        "dropout_max_ticks": max(drops, default=0),
        "faults": json.dumps([msgspec.to_builtins(f) for f in faults], sort_keys=True),
    }


def _draw_world(
    rng: np.random.Generator, spec: CampaignSpec, base: cfg.Scenario, l_turn: bool | None = None
) -> tuple[cfg.Scenario, dict[str, float | int | str]]:
    """One draw of room, start, goal and load (not yet checked by the planner).

    ``l_turn`` (default: the draw's own ``l_turn`` feature) makes the room an L-turn room
    (True) or keeps the drawn one (False; its ``l_turn`` column then still says what the
    draw drew)."""
    size = (_uniform(rng, spec.room.size_x), _uniform(rng, spec.room.size_y))
    sx = float(rng.uniform(WALL_MARGIN, max(WALL_MARGIN, size[0] - WALL_MARGIN)))
    sy = float(rng.uniform(WALL_MARGIN, max(WALL_MARGIN, size[1] - WALL_MARGIN)))
    start_yaw = float(rng.uniform(-math.pi, math.pi))
    distance = _uniform(rng, spec.route.distance)
    heading = float(rng.uniform(-math.pi, math.pi))
    gx, gy = sx + distance * math.cos(heading), sy + distance * math.sin(heading)
    goal_yaw = wrap_angle(start_yaw + _uniform(rng, spec.route.turn))
    obstacles, features = room_obstacles(rng, spec.room, size, (sx, sy), (gx, gy))
    payload = _uniform(rng, spec.load.payload)
    table_mass = _uniform(rng, spec.load.table_mass)
    table_length = _uniform(rng, spec.load.table_length)
    sim_seed = int(rng.integers(0, 2**31 - 1))
    start, goal = (sx, sy, start_yaw), (gx, gy, goal_yaw)
    if bool(features["l_turn"]) if l_turn is None else l_turn:
        # The L has its own generator (spawned: the trial's generator's draws stay the same),
        # so a refused L leaves the next draw as it would be without it.
        pc = base.planner
        reach = pair_reach(table_length + HAND_SPAN, pc.robot_depth, pc.safety_margin)
        room = l_turn_room(rng.spawn(1)[0], spec.room, reach)
        size, start, goal, obstacles = room.size, room.start, room.goal, [room.block]
        features = {**features, "corridor": 0.0, "corridor_width": 0.0, **room.features}
        distance = math.hypot(goal[0] - start[0], goal[1] - start[1])
    table = msgspec.structs.replace(base.world.table, mass=table_mass, length=table_length)
    world = cfg.WorldConfig(
        size_x=size[0],
        size_y=size[1],
        obstacles=obstacles,
        start=cfg.Pose2D(x=start[0], y=start[1], yaw=start[2]),
        goal=cfg.Pose2D(x=goal[0], y=goal[1], yaw=goal[2]),
        table=table,
        payload=payload,
    )
    model = msgspec.structs.replace(base.model, L=table_length + HAND_SPAN, m0=table_mass)
    sim = msgspec.structs.replace(base.sim, seed=sim_seed)
    scenario = msgspec.structs.replace(base, world=world, model=model, sim=sim)
    params: dict[str, float | int | str] = {
        "size_x": size[0],
        "size_y": size[1],
        "obstacles": len(obstacles),
        **features,
        "start_x": start[0],
        "start_y": start[1],
        "start_yaw": start[2],
        "goal_x": goal[0],
        "goal_y": goal[1],
        "goal_yaw": goal[2],
        "route_m": distance,
        "turn_rad": wrap_angle(goal[2] - start[2]),
        "payload_kg": payload,
        "table_mass_kg": table_mass,
        "table_length_m": table_length,
        "L_m": table_length + HAND_SPAN,
        "sim_seed": sim_seed,
    }
    return scenario, params


def plan_end(scenario: cfg.Scenario) -> float:
    """Sim time the plan from start to goal ends when sent at tick 0, s.

    Raises:
        PlanningError: the planner refuses the route.
    """
    planner = Planner(scenario)
    start, goal = scenario.world.start, scenario.world.goal
    assert goal is not None
    result = planner.plan((start.x, start.y, start.yaw), (goal.x, goal.y, goal.yaw))
    steps = plan_footsteps(result.poses, scenario, planner.map)
    last = max(s.t_end for robot_steps in steps for s in robot_steps)
    return scenario.fsm.start_delay + last


def sample_trial(spec: CampaignSpec, campaign_seed: int, trial_seed: int) -> Trial:
    """The trial ``trial_seed`` of a campaign: a plannable scenario with its faults.

    Raises:
        SamplingError: no plannable draw within ``route.max_redraws`` re-draws.
    """
    base = cfg.load_scenario(cfg.SCENARIO_DIR / f"{spec.base}.toml")
    rng = np.random.default_rng([campaign_seed, trial_seed])
    reasons: list[str] = []
    l_turn: bool | None = None  # the trial's kind: its first draw's
    for redraws in range(spec.route.max_redraws + 1):
        scenario, params = _draw_world(rng, spec, base, l_turn)
        if l_turn is None:
            l_turn = bool(params["l_turn"])
        elif not l_turn and params["l_turn"]:
            reasons.append("LTurnInAnotherTrial")
            continue
        try:
            end = plan_end(scenario)
        except PlanningError as exc:
            reasons.append(type(exc).__name__)
            continue
        if end > (spec.route.l_turn_max_plan_s if l_turn else spec.route.max_plan_s):
            reasons.append("PlanTooLong")
            continue
        faults = sample_faults(rng, spec.faults, end)
        world = msgspec.structs.replace(scenario.world, faults=faults)
        name = f"{spec.name}-{campaign_seed}-{trial_seed}"
        text = f"Trial {trial_seed} of campaign {spec.name!r} (campaign seed {campaign_seed})."
        scenario = msgspec.structs.replace(scenario, world=world, name=name, description=text)
        params.update(_fault_columns(faults), plan_s=end, redraws=redraws)
        return Trial(scenario, params, end)
    raise SamplingError(
        f"no plannable room in {spec.route.max_redraws + 1} draws: {', '.join(reasons)}"
    )
