"""A delayed link's round trip: through the link relay at 5 ± 3 ms against a direct
loopback connection, measured in the same run.

``python -m benchmarks.bench_link [--round-trips 1000] [--delay-ms 5] [--jitter-ms 3]``

An echo server on 127.0.0.1; a client sends 64-byte messages one at a time (TCP_NODELAY)
and times each round trip, first straight to the echo server, then through a
:class:`services.launcher.link_relay.Relay` in front of it. Each round trip crosses the
relay twice, so its ideal is 2 × delay with the spread of two uniform draws (a triangle:
p50 at 2 × delay, p99 at 2 × delay + 2 × jitter × (1 − √0.02)). The peer is the direct
connection: the ratio says what the relay adds; the excess over 2 × delay is the relay's
own cost (threads, the GIL, timer slack).
"""

from __future__ import annotations

import argparse
import socket
import statistics
import threading
import time

from benchmarks.machine import machine_summary
from services.launcher.link_relay import Delay, Relay

MESSAGE = b"x" * 64


def echo_server() -> socket.socket:
    """A TCP echo server on 127.0.0.1 (one connection at a time, until EOF), no Nagle delay;
    close it to stop."""
    server = socket.create_server(("127.0.0.1", 0))

    def serve() -> None:
        while True:
            try:
                conn, _ = server.accept()
            except OSError:
                return
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            with conn:
                while data := conn.recv(65536):
                    conn.sendall(data)

    threading.Thread(target=serve, daemon=True).start()
    return server


def round_trips(address: tuple[str, int], n: int) -> list[float]:
    """``n`` round trip times to the echo at ``address``, s."""
    client = socket.create_connection(address)
    client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    times = []
    with client:
        for _ in range(n):
            start = time.perf_counter()
            client.sendall(MESSAGE)
            got = 0
            while got < len(MESSAGE):
                got += len(client.recv(65536))
            times.append(time.perf_counter() - start)
    return times


def _line(name: str, times: list[float]) -> tuple[float, float]:
    cuts = statistics.quantiles(times, n=100)
    p50, p99 = statistics.median(times) * 1e3, cuts[98] * 1e3
    print(
        f"  {name:<28} p50 {p50:8.3f} ms  p99 {p99:8.3f} ms  "
        f"mean {statistics.fmean(times) * 1e3:8.3f} ms"
    )
    return p50, p99


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_link", description=__doc__)
    parser.add_argument("--round-trips", type=int, default=1000)
    parser.add_argument("--delay-ms", type=float, default=5.0)
    parser.add_argument("--jitter-ms", type=float, default=3.0)
    parser.add_argument("--quick", action="store_true", help="200 round trips")
    args = parser.parse_args(argv)
    n = 200 if args.quick else args.round_trips
    server = echo_server()
    echo = server.getsockname()[:2]
    direct = round_trips(echo, n)
    delay = Delay(args.delay_ms / 1e3, args.jitter_ms / 1e3)
    with Relay(("127.0.0.1", 0), echo, delay, seed=0) as relay:
        relayed = round_trips(relay.address, n)
    server.close()
    print(machine_summary())
    print(
        f"link relay at {args.delay_ms:g} ± {args.jitter_ms:g} ms (uniform), {n} round trips"
        f" of {len(MESSAGE)} B each, loopback"
    )
    d50, d99 = _line("direct loopback", direct)
    r50, r99 = _line("through the relay (2 legs)", relayed)
    ideal99 = 2 * args.delay_ms + 2 * args.jitter_ms * (1 - 0.02**0.5)  # two uniforms' sum
    print(f"  ideal through the relay: p50 {2 * args.delay_ms:.3f} ms  p99 {ideal99:.3f} ms")
    print(
        f"  relay excess over 2 × delay: p50 {r50 - 2 * args.delay_ms:+.3f} ms;"
        f" ratio relay / direct: p50 {r50 / d50:.0f}×  p99 {r99 / d99:.0f}×"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
