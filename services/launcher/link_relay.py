"""A TCP relay that delays a link: every chunk it forwards, either way, is held for the
link's delay ± jitter before it leaves (``[[link]] delay_ms``, ``jitter_ms``).

This kernel has no ``netem`` qdisc, so a placement's link gets its delay here, in
userspace: ``tandem up --placement`` runs one relay per delayed link, in the upstream
host's namespace, and the downstream router connects to the relay instead of to the
upstream router (TLS passes through untouched: it is bytes).

Each chunk's hold is drawn from a **uniform** distribution on
[delay − jitter, delay + jitter] (standard deviation jitter/√3), by a seeded RNG of its own
per connection and direction. The stream never reorders, as on a real TCP link: a chunk
leaves no earlier than the one before it, so a chunk that arrives while an earlier one is
held longer waits for it. One reader and one writer thread per direction; the writer sleeps
until each chunk is due (``time.sleep``: nanosecond timers, no event loop's millisecond
rounding). An end's EOF reaches the other end (half close) once the held chunks are out.

``python -m services.launcher.link_relay --listen HOST:PORT --upstream HOST:PORT
--delay-ms 5 --jitter-ms 3 [--seed N]``; it stops on SIGINT or SIGTERM.
"""

from __future__ import annotations

import argparse
import contextlib
import queue
import random
import socket
import threading
import time
from dataclasses import dataclass

from common.logs import get_logger
from common.stopping import StopSignals

CHUNK = 65536
"""Most bytes read from a socket at once."""
HELD = 1024
"""Most chunks held per direction; past it the reader waits (TCP's back-pressure)."""
_EOF = b""


@dataclass(frozen=True)
class Delay:
    """A link's one-way delay, s: uniform on [mean − jitter, mean + jitter]."""

    mean_s: float
    jitter_s: float = 0.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.jitter_s <= self.mean_s:
            raise ValueError(f"delay: want 0 <= jitter <= mean, got {self.jitter_s}, {self.mean_s}")

    def sample(self, rng: random.Random) -> float:
        """One chunk's hold, s."""
        if self.jitter_s == 0.0:
            return self.mean_s
        return rng.uniform(self.mean_s - self.jitter_s, self.mean_s + self.jitter_s)


def _read(source: socket.socket, held: queue.Queue, delay: Delay, rng: random.Random) -> None:
    """Chunks from ``source`` onto ``held``, each with the time it is due (monotonic, s),
    never before the previous chunk's; then EOF."""
    last = 0.0
    with contextlib.suppress(OSError):
        while chunk := source.recv(CHUNK):
            last = max(time.monotonic() + delay.sample(rng), last)
            held.put((last, chunk))
    held.put((last, _EOF))


def _write(sink: socket.socket, held: queue.Queue, source: socket.socket) -> None:
    """Each held chunk to ``sink`` when it is due; EOF as a half close. A failed send ends
    both sockets (the other direction's reader sees EOF)."""
    try:
        while True:
            due, chunk = held.get()
            wait = due - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            if not chunk:
                sink.shutdown(socket.SHUT_WR)
                return
            sink.sendall(chunk)
    except OSError:
        for s in (sink, source):
            with contextlib.suppress(OSError):
                s.shutdown(socket.SHUT_RDWR)


def relay_pair(a: socket.socket, b: socket.socket, delay: Delay, seed: int) -> None:
    """Forward ``a`` ↔ ``b`` with ``delay`` each way until both directions end; then
    close both sockets (blocks)."""
    threads = []
    for direction, (source, sink) in enumerate(((a, b), (b, a))):
        held: queue.Queue = queue.Queue(HELD)
        rng = random.Random(f"{seed}:{direction}")
        threads += [
            threading.Thread(target=_read, args=(source, held, delay, rng), daemon=True),
            threading.Thread(target=_write, args=(sink, held, source), daemon=True),
        ]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    a.close()
    b.close()


class Relay:
    """Listens at ``listen`` (host, port; port 0: any free one); each connection it accepts
    it relays, delayed, to a new connection to ``upstream`` (a refused upstream closes the
    accepted connection, and the client retries)."""

    def __init__(
        self, listen: tuple[str, int], upstream: tuple[str, int], delay: Delay, seed: int = 0
    ) -> None:
        self.upstream = upstream
        self.delay = delay
        self.seed = seed
        self._server = socket.create_server(listen, reuse_port=False)
        self._accepted = 0
        self._thread = threading.Thread(target=self._serve, name="relay-accept", daemon=True)

    @property
    def address(self) -> tuple[str, int]:
        """Where it listens (host, port)."""
        host, port = self._server.getsockname()[:2]
        return host, port

    def start(self) -> Relay:
        self._thread.start()
        return self

    def close(self) -> None:
        """Stop accepting (relayed connections end with their ends)."""
        with contextlib.suppress(OSError):
            self._server.shutdown(socket.SHUT_RDWR)
        self._server.close()

    def __enter__(self) -> Relay:
        return self.start()

    def __exit__(self, *_: object) -> None:
        self.close()

    def _serve(self) -> None:
        while True:
            try:
                client, _ = self._server.accept()
            except OSError:
                return
            self._accepted += 1
            seed = self.seed * 1_000_003 + self._accepted
            threading.Thread(target=self._one, args=(client, seed), daemon=True).start()

    def _one(self, client: socket.socket, seed: int) -> None:
        try:
            upstream = socket.create_connection(self.upstream, timeout=5.0)
        except OSError:
            client.close()
            return
        upstream.settimeout(None)
        for s in (client, upstream):
            s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        relay_pair(client, upstream, self.delay, seed)


def _address(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    return host, int(port)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m services.launcher.link_relay")
    parser.add_argument("--listen", type=_address, required=True, help="HOST:PORT")
    parser.add_argument("--upstream", type=_address, required=True, help="HOST:PORT")
    parser.add_argument("--delay-ms", type=float, required=True)
    parser.add_argument("--jitter-ms", type=float, default=0.0)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    log = get_logger("relay")
    stop = threading.Event()
    StopSignals(stop, log).install()
    delay = Delay(args.delay_ms / 1000.0, args.jitter_ms / 1000.0)
    with Relay(args.listen, args.upstream, delay, args.seed) as relay:
        host, port = relay.address
        log.info(
            "relay up",
            listen=f"{host}:{port}",
            upstream="{}:{}".format(*args.upstream),
            delay_ms=args.delay_ms,
            jitter_ms=args.jitter_ms,
            distribution="uniform",
        )
        stop.wait()
    log.info("relay stopped")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
