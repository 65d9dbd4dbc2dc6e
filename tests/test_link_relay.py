"""The link relay (:mod:`services.launcher.link_relay`): real sockets on 127.0.0.1, bytes
through unchanged and in order, each chunk held for the link's delay ± jitter."""

from __future__ import annotations

import os
import random
import socket
import statistics
import threading
import time
from collections.abc import Iterator

import pytest

from benchmarks.bench_link import echo_server
from services.launcher.link_relay import Delay, Relay


@pytest.fixture
def echo() -> Iterator[tuple[str, int]]:
    """A TCP echo server on 127.0.0.1 (one connection at a time, until EOF)."""
    server = echo_server()
    yield server.getsockname()[:2]
    server.close()


def test_the_relay_delivers_every_byte_in_order_and_unchanged(echo: tuple[str, int]) -> None:
    """2 MB of random bytes, sent in uneven pieces through a 2 ± 2 ms relay to an echo
    server, come back as sent; EOF reaches the far end and comes back."""
    payload = os.urandom(2_000_000)
    with Relay(("127.0.0.1", 0), echo, Delay(0.002, 0.002), seed=7) as relay:
        client = socket.create_connection(relay.address)
        received = bytearray()

        def read() -> None:
            while data := client.recv(65536):
                received.extend(data)

        reader = threading.Thread(target=read)
        reader.start()
        at = 0
        for size in (1, 7, 1500, 65536, 3, 200_000):
            while at < len(payload):
                client.sendall(payload[at : at + size])
                at += size
                if size < 100_000:
                    break
        client.sendall(payload[at:])
        client.shutdown(socket.SHUT_WR)
        reader.join(10.0)
        client.close()
    assert not reader.is_alive()
    assert bytes(received) == payload


def test_a_delay_draws_uniform_holds_of_the_configured_mean_and_spread() -> None:
    """5 ± 3 ms: 20,000 seeded draws lie in [2, 8] ms, with mean 5 ms and the interquartile
    range of a uniform on it (3 ms)."""
    rng = random.Random(1)
    ms = [Delay(0.005, 0.003).sample(rng) * 1000 for _ in range(20_000)]
    q1, _, q3 = statistics.quantiles(ms, n=4)
    assert min(ms) >= 2.0 and max(ms) <= 8.0
    assert statistics.fmean(ms) == pytest.approx(5.0, abs=0.05)
    assert q3 - q1 == pytest.approx(3.0, abs=0.1)


def test_every_leg_through_the_relay_is_held_at_least_its_shortest_delay() -> None:
    """200 round trips through a 5 ± 3 ms relay, each leg timed on one clock: no leg arrives
    before 2 ms (the relay never delivers early), and the median leg is within the draw's
    range (a busy CPU only adds to a leg, so its figures are the benchmark's:
    ``tandem bench link``)."""
    server = socket.create_server(("127.0.0.1", 0))
    with Relay(("127.0.0.1", 0), server.getsockname()[:2], Delay(0.005, 0.003), seed=1) as relay:
        client = socket.create_connection(relay.address)
        client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        far, _ = server.accept()
        far.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        legs = []
        for i in range(200):
            message = i.to_bytes(4, "big")
            sent = time.monotonic()
            client.sendall(message)
            assert far.recv(4) == message
            arrived = time.monotonic()
            far.sendall(message)
            assert client.recv(4) == message
            legs += [arrived - sent, time.monotonic() - arrived]
        client.close()
        far.close()
    server.close()
    ms = [leg * 1000 for leg in legs]
    assert min(ms) > 2.0, min(ms)
    assert 2.0 < statistics.median(ms) < 8.0, statistics.median(ms)


def test_a_chunk_never_overtakes_the_one_before_it(echo: tuple[str, int]) -> None:
    """With jitter as wide as the delay, numbered messages sent 0.2 ms apart (each held
    0-10 ms) come back in the order sent."""
    with Relay(("127.0.0.1", 0), echo, Delay(0.005, 0.005), seed=3) as relay:
        client = socket.create_connection(relay.address)
        client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        for i in range(100):
            client.sendall(i.to_bytes(2, "big"))
            time.sleep(0.0002)
        client.shutdown(socket.SHUT_WR)
        got = bytearray()
        client.settimeout(10.0)
        while data := client.recv(65536):
            got.extend(data)
        client.close()
    assert [int.from_bytes(got[i : i + 2], "big") for i in range(0, len(got), 2)] == list(
        range(100)
    )


def test_a_delay_with_more_jitter_than_delay_is_refused() -> None:
    with pytest.raises(ValueError, match="jitter"):
        Delay(0.002, 0.003)
