"""Every key expression of tandem, and which message type travels on it.

All keys live under one root (default ``tandem``; environment ``TANDEM_ROOT``). Code never
writes a key string by hand: it calls :class:`Keys`.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass

from common import messages as m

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
        (r"[a-z_]+(\.[12])?/error", m.Error),
        (r"[a-z_]+(\.[12])?/params", m.ParamSet),
        (r"[a-z_]+(\.[12])?/log", m.LogLine),
    ]
]
