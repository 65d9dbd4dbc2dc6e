"""What the launcher does with its children while the run is on and when it ends.

:func:`restart_due` starts the dead again whose restart policy says so, after their
back-off (:mod:`services.launcher.restarts`), and raises :class:`ChildDied` for a death that
is fail-stop. :func:`stop_all` stops everyone in stages on one bounded deadline.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

from common.stopping import STOP_DEADLINE_S
from services.launcher.children import Child, ChildDied, stop_stage
from services.launcher.restarts import is_router

STOP_BUDGET_S = STOP_DEADLINE_S + 3.0
"""Wall seconds from the first stop signal until the launcher kills what still runs: every
service exits by itself within :data:`~common.stopping.STOP_DEADLINE_S` of its signal."""
STAGE_WAIT_S = 5.0
"""Wall seconds the stop waits for the simulator's stage, then the controllers', before it
signals the next stage (the stragglers keep stopping meanwhile)."""


def restart_due(
    children: Sequence[Child], start: Callable[[Child], None], say: Callable[[str], None]
) -> None:
    """Start again each child whose back-off is over; schedule a restart for each newly dead
    one whose policy allows it; raise :class:`ChildDied` for the first that is fail-stop."""
    now = time.monotonic()
    for child in children:
        if child.restart_at is not None and now >= child.restart_at:
            child.restart_at = None
            child.restarts += 1
            start(child)
            assert child.popen is not None
            say(
                f"{child.name} restarted (pid {child.popen.pid}, restart {child.restarts}"
                f" of {child.policy.max_restarts})"
            )
        if not child.died():
            continue
        assert child.popen is not None
        status = child.popen.returncode
        delay = child.policy.delay(child.restarts, status)
        if delay is None:
            raise ChildDied(child)
        child.restart_at = now + delay
        say(f"{child.name} exited with status {status}: restarting in {delay:g} s; its last lines:")
        for text in list(child.tail)[-5:]:
            say(f"  | {text}")


def stop_all(children: Sequence[Child], say: Callable[[str], None]) -> None:
    """SIGINT in stages, on one deadline; SIGKILL stragglers; a second Ctrl-C kills all.

    The simulator first (no more ticks, so nobody mistakes the others' exit for a fault),
    then the controllers and the planner, then the recorder (it has seen everything), the
    router last. Each stage waits for its services together, the first two at most
    :data:`STAGE_WAIT_S`; everything still running :data:`STOP_BUDGET_S` after the first
    signal is killed, so the stop is bounded whatever has died or hangs.
    """
    routers = [c for c in children if is_router(c.name)]
    simulator = [c for c in children if c.name == "simulator"]
    recorder = [c for c in children if c.name == "recorder"]
    others = [c for c in children if c not in (*routers, *simulator, *recorder)]
    stages = [
        (simulator, STAGE_WAIT_S),
        (others, STAGE_WAIT_S),
        (recorder, STOP_BUDGET_S),
        (routers, STOP_BUDGET_S),
    ]
    for child in children:
        child.restart_at = None
    deadline = time.monotonic() + STOP_BUDGET_S
    try:
        for stage, wait_s in stages:
            stop_stage(stage, wait_s, deadline, say)
        for child in children:  # stragglers of the first stages
            child.kill(say, "did not stop in time")
    except KeyboardInterrupt:
        say("second Ctrl-C: killing every service")
        for child in children:
            child.kill(say, "still running")
