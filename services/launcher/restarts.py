"""The launcher's restart policy: which service ``tandem up`` starts again when it dies.

The router, the planner and the recorder restart by default: the run goes on without them
for a moment (the planner is idle once its plan is out, the recorder's file is closed every
0.5 s, and every client reconnects to a router that is back on the same port). The
simulator, the MPC and the agents are on the tick's path and keep the fail-stop behaviour
(the run stops, exit status 1) unless ``--restart`` names them (or, with no name, all).

A restart waits an exponential back-off, :data:`BACKOFF_S` doubling per restart of that
service up to :data:`BACKOFF_MAX_S`; past ``max_restarts`` restarts the next death is
fail-stop. A service that refused to start because its name is alive elsewhere
(:data:`common.runtime.EXIT_NAME_IN_USE`) is never restarted.
"""

from __future__ import annotations

from dataclasses import dataclass

from common.runtime import EXIT_NAME_IN_USE

RESTART_BY_DEFAULT = frozenset({"router", "planner", "recorder"})
"""Services restarted when they die, without ``--restart`` (and every host's router,
``router.<host>``, of a placement)."""


def is_router(name: str) -> bool:
    """The network's processes: ``router``, a placement's ``router.<host>``, or a delayed
    link's relay ``relay.<host>-<uplink>`` (started, restarted and stopped as routers)."""
    return name == "router" or name.startswith(("router.", "relay."))


BACKOFF_S = 0.5
"""Wall seconds before a service's first restart."""
BACKOFF_MAX_S = 8.0
"""Longest wait before a restart, s."""
MAX_RESTARTS = 5
"""Restarts of one service per run, by default."""


@dataclass(frozen=True)
class RestartPolicy:
    """Whether a service restarts, and how often at most."""

    restart: bool
    max_restarts: int = MAX_RESTARTS

    def delay(self, restarts: int, status: int | None) -> float | None:
        """Wall seconds to wait before restarting a service that exited with ``status``
        after ``restarts`` restarts, or None: fail-stop."""
        if not self.restart or restarts >= self.max_restarts or status == EXIT_NAME_IN_USE:
            return None
        return min(BACKOFF_S * 2.0**restarts, BACKOFF_MAX_S)


def policies(
    names: list[str], restart: list[str] | None, max_restarts: int
) -> dict[str, RestartPolicy]:
    """Each service's policy: the defaults, plus those ``--restart`` names (every one if the
    flag is given without names; ``restart`` None: not given)."""
    extra = set() if restart is None else set(restart or names)
    unknown = extra - set(names)
    if unknown:
        raise SystemExit(f"tandem up: --restart: no service {', '.join(sorted(unknown))}")
    return {
        name: RestartPolicy(
            name in RESTART_BY_DEFAULT or is_router(name) or name in extra, max_restarts
        )
        for name in names
    }
