"""Planner service: a goal in, the global path and both robots' nominal footsteps out.

``python -m services.planner [--scenario FILE]``

- ``<root>/cmd/goal`` (:class:`~common.messages.Goal`, typed by a person with the zenoh CLI):
  plan from the pair's current estimated pose (the agents' ``state``; the scenario's start
  until they speak) and publish ``<root>/planner/path`` and ``<root>/planner/footsteps``.
- ``<root>/planner/goal_status`` (:class:`~common.messages.GoalStatus`): the answer to the
  goal planned: its distance to go at once and every second of sim time, then ``reached``
  once the pair stands at it (:mod:`services.planner.progress`, from the agents' estimates).
- ``<root>/planner/plan`` (queryable): a path for the goal in the payload
  (:class:`~common.messages.PlanRequest`) or the selector (``?x=2;y=1;yaw=0``); nothing is
  published. Refusals are error replies.
- A goal's heading is wrapped to [-π, π] (one beyond ±100 rad is refused by the schema).
- An agent back from a restart (its state has no plan, after states that had one, on a
  clock that did not go back: not a simulator reset) gets the last goal planned again from
  where the pair stands, published like a goal's plan: both agents switch to it on the same
  tick (``fsm.plan_apply_delay``) and walk on, where the pair would otherwise hold for the
  next goal.
- Every refusal (a :class:`~common.errors.Rejected`: goal outside the map, goal or start in
  collision, no path, malformed goal) is also answered on ``<root>/planner/error`` with the
  reason; the service keeps serving.
"""

from __future__ import annotations

import argparse
import math
import threading
from pathlib import Path

import msgspec
import zenoh

from common import config as cfg
from common import messages as m
from common.bus import decode
from common.errors import Rejected
from common.geometry import wrap_angle
from common.pair import center_pose
from common.runtime import Service
from services.planner.footsteps import plan_footsteps, planner_footsteps_message
from services.planner.progress import GoalProgress, Progress
from services.planner.search import Planner, PlanResult


def heading(yaw: float) -> float:
    """A goal's heading in [-π, π], rad: wrapped (:func:`~common.geometry.wrap_angle`) when
    outside; the schema has refused non-finite and absurd ones (``messages.Angle``)."""
    return yaw if -math.pi <= yaw <= math.pi else wrap_angle(yaw)


class PlannerService:
    """Wires :class:`~services.planner.search.Planner` to the bus."""

    def __init__(self, svc: Service) -> None:
        self.svc = svc
        self.planner = Planner(svc.scenario)
        start = svc.scenario.world.start
        self._estimates: dict[int, tuple[float, float, float]] = {}
        self._start_default = (start.x, start.y, start.yaw)
        self._clock = (0.0, 0)
        self._lock = threading.Lock()
        self._goal: m.Goal | None = None
        """The last goal planned (None before the first)."""
        self._last_plan: dict[int, tuple[int, bool]] = {}
        """Per robot, its latest state's tick and whether it walked a plan."""
        self._walking: dict[int, bool] = {}
        """Per robot, whether its latest state says it steps."""
        pc = svc.scenario.planner
        self.progress = GoalProgress(pc.goal_tolerance_xy, pc.goal_tolerance_yaw)
        keys = svc.keys
        # The plan is what the agents walk until the next one: latched (it blocks rather
        # than drops under congestion, common.bus.CONGESTION_LATCHED).
        self.path_pub = svc.publisher(keys.planner_path, m.Path, latched=True)
        self.steps_pub = svc.publisher(keys.planner_footsteps, m.PlannerFootsteps, latched=True)
        # The answer a person waits on: rare and small, never dropped.
        self.status_pub = svc.publisher(keys.goal_status, m.GoalStatus, latched=True)
        svc.subscribe(keys.goal, m.Goal, self.on_goal, direct=False)  # planning takes a while
        svc.subscribe(keys.clock, m.Clock, self.on_clock)
        for robot in (1, 2):
            svc.subscribe(keys.state(robot), m.RobotState, self.on_state)
        svc.queryable(keys.planner_plan, self.on_plan_query)

    # -- inputs ------------------------------------------------------------------------------

    def on_clock(self, _key: str, clock: m.Clock) -> None:
        self._clock = (clock.header.stamp, clock.header.tick)
        self.svc.set_time(*self._clock)

    def on_state(self, _key: str, state: m.RobotState) -> None:
        has_plan = state.plan_stamp is not None
        with self._lock:
            self._estimates[state.robot] = (state.com[0], state.com[1], state.com[2])
            self._walking[state.robot] = state.walking
            tick, had_plan = self._last_plan.get(state.robot, (-1, False))
            self._last_plan[state.robot] = (state.header.tick, has_plan)
            goal = self._goal
            progress = None
            if len(self._estimates) == 2:
                centre = center_pose(self._estimates[1], self._estimates[2])
                standing = not any(self._walking.values())
                progress = self.progress.update(state.header.stamp, centre, standing)
        if progress is not None:
            self._publish_status(progress, state.header.stamp, state.header.tick)
        if had_plan and not has_plan and state.header.tick >= tick and goal is not None:
            threading.Thread(
                target=self._replan, args=(state.robot, goal), name="replan", daemon=True
            ).start()

    def _replan(self, robot: int, goal: m.Goal) -> None:
        """The last goal again, from where the pair stands, for agent ``robot`` back from a
        restart; a refusal goes to ``…/error``."""
        self.svc.log.info("agent back without a plan: planning the last goal again", robot=robot)
        try:
            self.on_goal(self.svc.keys.goal, goal)
        except Rejected as exc:
            self.svc.reject(self.svc.keys.goal, m.encode(goal), str(exc))

    def current_start(self) -> tuple[float, float, float]:
        """The object centre from both agents' estimates, else the scenario's start."""
        with self._lock:
            if len(self._estimates) == 2:
                return center_pose(self._estimates[1], self._estimates[2])
        return self._start_default

    # -- planning ----------------------------------------------------------------------------

    def plan(
        self, goal: m.Goal | m.PlanRequest, start: tuple[float, float, float] | None = None
    ) -> tuple[PlanResult, tuple[list[m.Footstep], list[m.Footstep]]]:
        """Path and footsteps; raises :class:`~services.planner.errors.PlanningError` (a
        :class:`~common.errors.Rejected`) with the reason."""
        start = start or self.current_start()
        result = self.planner.plan(start, (goal.x, goal.y, goal.yaw))
        return result, plan_footsteps(result.poses, self.svc.scenario, self.planner.map)

    def path_message(self, result: PlanResult, goal: m.Goal, header: m.Header) -> m.Path:
        return m.Path(
            header=header,
            poses=[list(p) for p in result.poses],
            cost_s=result.cost_s,
            expansions=result.expansions,
            goal=goal,
        )

    def on_goal(self, key: str, goal: m.Goal) -> None:
        goal = msgspec.structs.replace(goal, yaw=heading(goal.yaw))
        result, (steps1, steps2) = self.plan(goal)  # PlanningError → error on …/error
        stamp, tick = self._clock
        self.path_pub.put(self.path_message(result, goal, self.path_pub.header(stamp, tick)))
        self.steps_pub.put(
            planner_footsteps_message(steps1, steps2, self.steps_pub.header(stamp, tick))
        )
        centre = self.current_start()
        with self._lock:
            self._goal = goal
            progress = self.progress.start((goal.x, goal.y, goal.yaw), centre, stamp)
        self._publish_status(progress, stamp, tick)
        self.svc.counters["plans"] += 1
        self.svc.log.info(
            "planned",
            goal=f"{goal.x:.3f},{goal.y:.3f},{goal.yaw:.3f}",
            cost_s=round(result.cost_s, 2),
            expansions=result.expansions,
            steps=len(steps1),
        )

    def _publish_status(self, progress: Progress, stamp: float, tick: int) -> None:
        x, y, yaw = progress.goal
        self.status_pub.put(
            m.GoalStatus(
                header=self.status_pub.header(stamp, tick),
                goal=m.Goal(x=x, y=y, yaw=yaw),
                distance_m=progress.distance_m,
                heading_error_rad=progress.heading_error_rad,
                reached=progress.reached,
            )
        )
        if progress.reached:
            self.svc.log.info(
                "goal reached",
                goal=f"{x:.3f},{y:.3f},{yaw:.3f}",
                distance_m=round(progress.distance_m, 4),
                heading_error_rad=round(progress.heading_error_rad, 4),
            )

    def on_plan_query(self, query: zenoh.Query) -> None:
        """Reply with the path; a refusal raises (the runtime replies with the error)."""
        key = str(query.key_expr)
        request = self._request_of(query)
        request = msgspec.structs.replace(request, yaw=heading(request.yaw))
        start = tuple(request.start) if request.start is not None else None
        result, _ = self.plan(request, start)  # type: ignore[arg-type]
        goal = m.Goal(x=request.x, y=request.y, yaw=request.yaw)
        stamp, tick = self._clock
        reply = self.path_message(result, goal, self.path_pub.header(stamp, tick))
        query.reply(key, m.encode(reply))

    @staticmethod
    def _request_of(query: zenoh.Query) -> m.PlanRequest:
        if query.payload is not None and query.payload.to_bytes():
            return decode(query.payload.to_bytes(), m.PlanRequest)
        params = dict(query.parameters)
        if not params:
            raise Rejected("no goal: give a PlanRequest payload or ?x=..;y=..;yaw=..")
        try:
            values = {k: float(v) for k, v in params.items()}
        except ValueError:
            raise Rejected(f"selector parameters must be numbers: {params}") from None
        try:
            return msgspec.convert(values, m.PlanRequest)
        except msgspec.ValidationError as exc:
            raise Rejected(f"invalid plan request: {exc}") from None


def build_parser(parser: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    parser = parser or argparse.ArgumentParser(prog="tandem planner", description=__doc__)
    parser.add_argument(
        "--scenario", type=Path, help="scenario file (default: scenarios/default.toml)"
    )
    return parser


def run(args: argparse.Namespace) -> int:
    scenario = cfg.load_scenario(args.scenario)
    with Service("planner", scenario, background=True) as svc:
        PlannerService(svc)
        svc.start()
        while svc.running:
            svc.wait(0.5)
    return 0


def main(argv: list[str] | None = None) -> int:
    return run(build_parser().parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
