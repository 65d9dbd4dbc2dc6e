"""A paced publisher of real tandem messages, for the recorder's tests and benchmarks.

``python -m benchmarks.bus_load --key tandem/robot/1/state --count 3000 --rate 1000``

Publishes :class:`common.messages.ComCmd` messages through :class:`common.bus.Bus` (so they
carry a numbered header); ``header.stamp`` is the wall time of sending (s, epoch), which
lets a test tell how recent the last recorded message is.
"""

from __future__ import annotations

import argparse
import time

from common import messages as m
from common.bus import Bus, BusConfig


def com_cmd(header: m.Header, robot: int = 1) -> m.ComCmd:
    return m.ComCmd(
        header=header,
        robot=robot,
        com=[1.0 + header.seq * 1e-4, 0.5],
        com_vel=[0.02, 0.0],
        com_acc=[0.0, 0.0],
        yaw=0.0,
    )


def publish(bus: Bus, key: str, count: int, rate: float, sender: str) -> float:
    """Publish ``count`` messages at ``rate`` msg/s (0: flat out); returns the achieved rate."""
    pub = bus.publisher(key, m.ComCmd)
    start = time.monotonic()
    for i in range(count):
        if rate > 0:
            delay = start + i / rate - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        pub.put(com_cmd(pub.header(time.time(), i)))
    elapsed = time.monotonic() - start
    return count / elapsed if elapsed > 0 else float("inf")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bus_load", description=__doc__)
    parser.add_argument("--key", required=True)
    parser.add_argument("--count", type=int, default=1000)
    parser.add_argument("--rate", type=float, default=1000.0, help="msg/s, 0 = flat out")
    parser.add_argument("--sender", default="load")
    parser.add_argument("--linger", type=float, default=0.5, help="s to stay up after the last put")
    args = parser.parse_args(argv)
    with Bus(BusConfig.from_env(), sender=args.sender) as bus:
        time.sleep(0.3)  # let the session finish joining the router before the first put
        achieved = publish(bus, args.key, args.count, args.rate, args.sender)
        print(f"published {args.count} on {args.key} at {achieved:.0f} msg/s", flush=True)
        time.sleep(args.linger)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
