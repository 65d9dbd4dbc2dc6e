"""Every key expression of tandem, and which message type travels on it.

All keys live under one root (default ``tandem``; environment ``TANDEM_ROOT``). Code never
writes a key string by hand: it calls :class:`Keys`.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass

from common import messages as m
from common.config import RUNTIME_PARAMS

DEFAULT_ROOT = "tandem"

SERVICES = ("planner", "central_mpc", "robot_agent.1", "robot_agent.2", "simulator", "recorder")
"""Service names as they appear in ``<root>/<service>/...`` and ``<root>/alive/<service>``."""

SIM_COMMANDS = ("slip", "push", "payload", "dropout", "reset")
"""The simulator's commands, ``<root>/cmd/sim/<name>``."""


def root_from_env() -> str:
    return os.environ.get("TANDEM_ROOT", DEFAULT_ROOT)


@dataclass(frozen=True)
class Keys:
    """Key expressions under ``root``."""

    root: str = DEFAULT_ROOT

    # user commands
    @property
    def goal(self) -> str:
        return f"{self.root}/cmd/goal"

    @property
    def stop(self) -> str:
        return f"{self.root}/cmd/stop"

    @property
    def resume(self) -> str:
        return f"{self.root}/cmd/resume"

    @property
    def replay_cmd(self) -> str:
        """Pause / resume a running ``tandem replay --to-bus``."""
        return f"{self.root}/cmd/replay"

    def sim_cmd(self, name: str) -> str:
        """One of :data:`SIM_COMMANDS`."""
        return f"{self.root}/cmd/sim/{name}"

    # simulator
    @property
    def clock(self) -> str:
        return f"{self.root}/sim/clock"

    @property
    def truth(self) -> str:
        return f"{self.root}/sim/truth"

    # per robot
    def sensors(self, robot: int) -> str:
        return f"{self.root}/robot/{robot}/sensors"

    def state(self, robot: int) -> str:
        return f"{self.root}/robot/{robot}/state"

    def footsteps(self, robot: int) -> str:
        return f"{self.root}/robot/{robot}/footsteps"

    def arm_cmd(self, robot: int) -> str:
        return f"{self.root}/robot/{robot}/arm_cmd"

    def com_cmd(self, robot: int) -> str:
        return f"{self.root}/robot/{robot}/com_cmd"

    # central
    @property
    def mpc_plan(self) -> str:
        return f"{self.root}/mpc/plan"

    @property
    def planner_path(self) -> str:
        return f"{self.root}/planner/path"

    @property
    def planner_footsteps(self) -> str:
        return f"{self.root}/planner/footsteps"

    @property
    def goal_status(self) -> str:
        """The planner's answer to a goal: distance to go, then reached."""
        return f"{self.root}/planner/goal_status"

    @property
    def planner_plan(self) -> str:
        """Queryable: a path for a goal."""
        return f"{self.root}/planner/plan"

    # service runtime
    def status(self, service: str) -> str:
        return f"{self.root}/{service}/status"

    def params(self, service: str) -> str:
        return f"{self.root}/{service}/params"

    def error(self, service: str) -> str:
        return f"{self.root}/{service}/error"

    def log(self, service: str) -> str:
        """A service's log lines (:class:`~common.messages.LogLine`)."""
        return f"{self.root}/{service}/log"

    def alive(self, service: str) -> str:
        return f"{self.root}/alive/{service}"

    @property
    def alive_all(self) -> str:
        return f"{self.root}/alive/**"

    @property
    def everything(self) -> str:
        return f"{self.root}/**"

    def message_type(self, key: str) -> type[m.Message] | None:
        """The message type published on a concrete key, or None if the key is not ours."""
        rel = key[len(self.root) + 1 :] if key.startswith(self.root + "/") else None
        if rel is None:
            return None
        for pattern, kind in _TYPES:
            if pattern.fullmatch(rel):
                return kind
        return None

    def request_type(self, key: str) -> type[m.Message] | None:
        """The payload type a get on the queryable ``key`` takes, or None if it takes none."""
        return m.PlanRequest if key == self.planner_plan else None


_TYPES: list[tuple[re.Pattern[str], type[m.Message]]] = [
    (re.compile(p), t)
    for p, t in [
        (r"cmd/goal", m.Goal),
        (r"cmd/stop", m.Stop),
        (r"cmd/resume", m.Resume),
        (r"cmd/replay", m.ReplayCmd),
        (r"cmd/sim/slip", m.SlipCmd),
        (r"cmd/sim/push", m.PushCmd),
        (r"cmd/sim/payload", m.PayloadCmd),
        (r"cmd/sim/dropout", m.DropoutCmd),
        (r"cmd/sim/reset", m.ResetCmd),
        (r"sim/clock", m.Clock),
        (r"sim/truth", m.Truth),
        (r"robot/[12]/sensors", m.Sensors),
        (r"robot/[12]/state", m.RobotState),
        (r"robot/[12]/footsteps", m.Footsteps),
        (r"robot/[12]/arm_cmd", m.ArmCmd),
        (r"robot/[12]/com_cmd", m.ComCmd),
        (r"mpc/plan", m.MpcPlan),
        (r"planner/path", m.Path),
        (r"planner/footsteps", m.PlannerFootsteps),
        (r"planner/goal_status", m.GoalStatus),
        (r"[a-z_]+(\.[12])?/error", m.Error),
        (r"[a-z_]+(\.[12])?/params", m.ParamSet),
        (r"[a-z_]+(\.[12])?/log", m.LogLine),
    ]
]


# -- who does what on the bus ----------------------------------------------------------------

OPERATOR = "operator"
"""The person's bus user: the zenoh CLI with the documented commands and read access."""
LAUNCHER = "launcher"
"""``tandem up``'s own session: sends the goal and watches the run."""


def runtime_param_services() -> tuple[str, ...]:
    """The services whose ``…/params`` take a put (:data:`common.config.RUNTIME_PARAMS`)."""
    return tuple(s for s in SERVICES if s.split(".")[0] in RUNTIME_PARAMS)


@dataclass(frozen=True)
class Grants:
    """What one bus user does on the bus: the keys (or key expressions) of each kind of act.

    The one source of who owns what: the router's access control (:mod:`common.security.acl`)
    is generated from :func:`grants`, and a user may do nothing it does not list.
    """

    puts: tuple[str, ...] = ()
    """Keys it publishes on (it owns them, commands and ``…/params`` puts aside)."""
    subscribes: tuple[str, ...] = ()
    """Key expressions it subscribes to, exactly as declared."""
    queryables: tuple[str, ...] = ()
    """Keys it answers queries on."""
    queries: tuple[str, ...] = ()
    """Key expressions it sends queries (gets) to."""
    tokens: tuple[str, ...] = ()
    """Liveliness tokens it declares."""
    watches: tuple[str, ...] = ()
    """Liveliness key expressions it subscribes to or queries."""

    def __add__(self, other: Grants) -> Grants:
        return Grants(*(getattr(self, f) + getattr(other, f) for f in Grants.__dataclass_fields__))


def _service(keys: Keys, name: str) -> Grants:
    """What every :class:`common.runtime.Service` does: its error and log keys, status and params
    queryables, a subscriber on its params, its liveliness token (and a look at it: whether
    its name is already taken)."""
    return Grants(
        puts=(keys.error(name), keys.log(name)),
        subscribes=(keys.params(name),),
        queryables=(keys.status(name), keys.params(name)),
        tokens=(keys.alive(name),),
        watches=(keys.alive(name),),
    )


def _agent(keys: Keys, robot: int) -> Grants:
    partner = 2 if robot == 1 else 1
    return _service(keys, f"robot_agent.{robot}") + Grants(
        puts=(keys.footsteps(robot), keys.arm_cmd(robot), keys.state(robot)),
        subscribes=(
            keys.clock,
            keys.sensors(robot),
            keys.state(partner),
            keys.planner_footsteps,
            keys.stop,
            keys.resume,
        ),
        watches=(keys.alive(f"robot_agent.{partner}"), keys.alive("central_mpc")),
    )


def grants(keys: Keys) -> dict[str, Grants]:
    """Per bus user (each service, the launcher, the operator), what it may do under ``keys``.

    Each service's code declares exactly these (``tests/test_security.py`` runs the
    deployment under the access control generated from this table).
    """
    both = (1, 2)
    return {
        "simulator": _service(keys, "simulator")
        + Grants(
            puts=(keys.clock, keys.truth, *(keys.sensors(i) for i in both)),
            subscribes=(
                *(k for i in both for k in (keys.com_cmd(i), keys.arm_cmd(i), keys.footsteps(i))),
                keys.planner_footsteps,
                *(keys.sim_cmd(name) for name in SIM_COMMANDS),
            ),
            watches=(keys.alive("*"),),
        ),
        "robot_agent.1": _agent(keys, 1),
        "robot_agent.2": _agent(keys, 2),
        "central_mpc": _service(keys, "central_mpc")
        + Grants(
            puts=(*(keys.com_cmd(i) for i in both), keys.mpc_plan),
            subscribes=(
                keys.clock,
                *(k for i in both for k in (keys.state(i), keys.footsteps(i))),
            ),
            watches=(keys.alive("*"),),
        ),
        "planner": _service(keys, "planner")
        + Grants(
            puts=(keys.planner_path, keys.planner_footsteps, keys.goal_status),
            subscribes=(keys.goal, keys.clock, *(keys.state(i) for i in both)),
            queryables=(keys.planner_plan,),
        ),
        "recorder": _service(keys, "recorder")
        + Grants(subscribes=(keys.everything,), watches=(keys.alive_all,)),
        LAUNCHER: Grants(
            puts=(keys.goal,),
            subscribes=(keys.truth, *(keys.state(i) for i in both), keys.goal_status),
            watches=(keys.alive("*"),),
        ),
        OPERATOR: Grants(
            puts=(
                keys.goal,
                keys.stop,
                keys.resume,
                *(keys.sim_cmd(name) for name in SIM_COMMANDS),
                *(keys.params(s) for s in runtime_param_services()),
            ),
            subscribes=(keys.everything,),
            queries=(keys.status("*"), keys.params("*"), keys.planner_plan),
            watches=(keys.alive_all,),
        ),
    }
