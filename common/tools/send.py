"""``tandem send KEY JSON``: put a command and wait for the answer of the service that owns it.

tandem's services answer a refused input on ``<root>/<service>/error`` and stay silent on
one they take (docs/architecture.md), so an acknowledgement is made of what can be seen:

1. **Who takes it.** Each service's status lists the keys it validates (``inputs``). A key no
   running service takes is not sent: ``no service takes KEY``, exit 1.
2. **A refusal.** An ``Error`` naming KEY from any service within ``--timeout`` seconds is
   printed, exit 1.
3. **A positive answer, where the key has one.** A goal (``cmd/goal``): the planner's path
   (``planner/path``) is the answer; a parameter (``<service>/params``): a get that reads the
   new value back (a parameter that has the value already cannot show a change: rule 4).
   Seen → ``accepted: …``, exit 0.

   A goal accepted is then followed to its end on the planner's ``planner/goal_status``
   (unless ``--no-wait``): the distance to go every few seconds, and ``goal reached: …``
   with the final distance and heading error (the agents' estimate), exit 0; another goal
   taking its place, ``superseded …``, exit 1; ``--reach-timeout`` seconds without it,
   ``not reached …``, exit 1.
4. **Otherwise** (any other command, or no positive answer yet): ``no refusal from … within
   S s`` — taken as accepted, and said to be only that; exit 0.
"""

from __future__ import annotations

import argparse
import json
import math
import queue
import threading
import time

import zenoh

from common import messages as m
from common.bus import Bus, decode
from common.geometry import wrap_angle
from common.tools.connect import BadArgument, add_options, open_bus, parse_json, resolve
from common.tools.status import gather

SUBSCRIBE_SETTLE_S = 0.2
"""Wall seconds for the error subscription to reach the router before the put."""


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="tandem send",
        description=__doc__.splitlines()[0],
        epilog='e.g. tandem send cmd/goal \'{"x": 2.1, "y": 2.1, "yaw": 1.5708}\'',
    )
    p.add_argument("key", help="the command's key, relative to the root (cmd/goal) or absolute")
    p.add_argument("payload", help="the message, JSON")
    add_options(p)
    p.add_argument("--timeout", type=float, default=3.0, help="seconds to wait for an answer")
    p.add_argument(
        "--no-wait", action="store_true", help="a goal: return once accepted, not when reached"
    )
    p.add_argument(
        "--reach-timeout",
        type=float,
        default=600.0,
        help="a goal: wall seconds to wait for it to be reached (default 600)",
    )
    return p


def takers(bus: Bus, key: str, timeout: float) -> list[str]:
    """The running services whose validated inputs include ``key``."""
    target = zenoh.KeyExpr(key)
    out = []
    for name, status in gather(bus, timeout).items():
        if isinstance(status, m.Status) and any(
            zenoh.KeyExpr(k).intersects(target) for k in status.inputs
        ):
            out.append(name)
    return out


class Answers:
    """The errors naming one key, and the newest message of a key that answers it."""

    def __init__(self, bus: Bus, key: str, answer_key: str | None) -> None:
        self.key = key
        self.errors: list[m.Error] = []
        self.answer: bytes | None = None
        self.statuses: queue.Queue[m.GoalStatus] = queue.Queue()
        """The planner's goal statuses, in arrival order (a goal's only)."""
        self.event = threading.Event()
        bus.subscribe(f"{bus.keys.root}/*/error", m.Error, self._on_error, lambda *a: None)
        if answer_key is not None:
            bus.subscribe_raw(answer_key, self._on_answer)
        if key == bus.keys.goal:
            bus.subscribe(bus.keys.goal_status, m.GoalStatus, self._on_status, lambda *a: None)

    def _on_status(self, _key: str, status: m.GoalStatus) -> None:
        self.statuses.put(status)

    def _on_error(self, _key: str, err: m.Error) -> None:
        if err.key == self.key:
            self.errors.append(err)
            self.event.set()

    def _on_answer(self, sample: zenoh.Sample) -> None:
        self.answer = sample.payload.to_bytes()
        self.event.set()


_MISSING = object()
TO_GO_EVERY_S = 5.0
"""Wall seconds between two ``… m to go`` lines while a goal is walked to."""


def same_goal(a: m.Goal, b: m.Goal) -> bool:
    """The same goal, its heading wrapped or not."""
    return abs(a.x - b.x) < 1e-9 and abs(a.y - b.y) < 1e-9 and abs(wrap_angle(a.yaw - b.yaw)) < 1e-9


def follow_goal(answers: Answers, goal: m.Goal, timeout: float) -> int:
    """Print the way to ``goal`` from the planner's statuses until it is reached (exit status
    0), replaced by another goal or ``timeout`` wall seconds pass (1)."""
    deadline = time.monotonic() + timeout
    last: m.GoalStatus | None = None
    said = time.monotonic()
    while (left := deadline - time.monotonic()) > 0:
        try:
            status = answers.statuses.get(timeout=min(left, 0.5))
        except queue.Empty:
            continue
        if not same_goal(status.goal, goal):
            g = status.goal
            print(f"superseded: the planner follows the goal {g.x:g}, {g.y:g}, {g.yaw:g} now")
            return 1
        last = status
        if status.reached:
            print(
                f"goal reached: {status.distance_m:.3f} m and "
                f"{math.degrees(status.heading_error_rad):.1f}° from it (the agents' estimate)"
                f" at sim {status.header.stamp:.1f} s"
            )
            return 0
        if time.monotonic() - said >= TO_GO_EVERY_S:
            said = time.monotonic()
            print(f"{status.distance_m:.2f} m to go", flush=True)
    more = f": {last.distance_m:.2f} m to go" if last is not None else ""
    print(f"not reached within {timeout:g} s{more}")
    return 1


def current(bus: Bus, key: str, change: object, timeout: float) -> object:
    """For a put on ``…/params``: the named parameter's value a get reads now (or a marker
    object if the change names none, or nothing answers)."""
    if not isinstance(change, dict) or not isinstance(change.get("name"), str):
        return _MISSING
    section, _, name = change["name"].partition(".")
    for _k, payload, ok in bus.get(key, timeout=timeout):
        if ok:
            fields = decode(payload, m.Params).values.get(section)
            return fields.get(name, _MISSING) if isinstance(fields, dict) else _MISSING
    return _MISSING


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    if args.timeout <= 0 or args.reach_timeout <= 0:
        parser().error("--timeout and --reach-timeout must be positive")
    change = parse_json(args.payload, "the payload")
    with open_bus(args) as bus:
        key = resolve(bus.keys.root, args.key)
        try:
            zenoh.KeyExpr(key)
        except zenoh.ZError:
            raise BadArgument(f"invalid key {key!r}") from None
        if any(c in key for c in "*$?#"):
            raise BadArgument(f"a command goes to one key, not {key!r}")
        names = takers(bus, key, timeout=min(args.timeout, 3.0))
        if not names:
            print(f"tandem send: no service takes {key} (not sent); see tandem status")
            return 1
        is_goal, is_params = key == bus.keys.goal, key.endswith("/params")
        # A parameter that already has the value cannot show its change: the generic rule.
        before = current(bus, key, change, timeout=1.0) if is_params else _MISSING
        wanted = change.get("value", _MISSING) if isinstance(change, dict) else _MISSING
        read_back = is_params and before is not _MISSING and before != wanted
        answers = Answers(bus, key, bus.keys.planner_path if is_goal else None)
        time.sleep(SUBSCRIBE_SETTLE_S)
        bus.session.put(key, args.payload.encode())
        deadline = time.monotonic() + args.timeout
        while time.monotonic() < deadline:
            answers.event.wait(min(0.5, max(0.0, deadline - time.monotonic())))
            answers.event.clear()
            if answers.errors:
                for err in answers.errors:
                    print(f"refused by {err.service}: {err.reason}")
                return 1
            if is_goal and answers.answer is not None:
                path = decode(answers.answer, m.Path)
                print(
                    f"accepted: the planner published a path of {len(path.poses)} poses",
                    flush=True,
                )
                if args.no_wait:
                    return 0
                return follow_goal(
                    answers, decode(args.payload.encode(), m.Goal), args.reach_timeout
                )
            if read_back and current(bus, key, change, timeout=1.0) == wanted:
                print(f"accepted: {change['name']} = {json.dumps(wanted)} (read back)")  # type: ignore[index]
                return 0
        who = ", ".join(names)
        more = " (no path from the planner yet)" if is_goal else ""
        if is_params and before is not _MISSING and not read_back:
            more = f" (the value was {json.dumps(before)} already)"
        print(
            f"no refusal from {who} within {args.timeout:g} s: taken as accepted{more}"
            " (services answer refusals only)"
        )
        return 0
