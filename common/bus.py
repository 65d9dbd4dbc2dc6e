"""The one way to reach the Zenoh bus: session, typed publish/subscribe, queries, liveliness.

Every process reaches the others only through the router endpoint it is given (docs/architecture.md,
"Placement"), read from the environment:

- ``TANDEM_ZENOH_CONNECT``: comma-separated endpoints, default ``tcp/127.0.0.1:7447``
- ``TANDEM_ZENOH_MODE``: ``client`` (default) or ``peer``
- ``TANDEM_ZENOH_CONFIG``: a zenoh JSON5 config file, applied before the two above
- ``TANDEM_ROOT``: key root, default ``tandem``
- ``TANDEM_SECRETS``: a folder made by ``tandem certs``: the session is secure (mutual TLS
  with ``TANDEM_HOST``'s certificate, default ``localhost``; the password of its user,
  ``TANDEM_ZENOH_USER``, default the session's sender: the service's name)

Without secrets an endpoint off the host is refused (``TANDEM_INSECURE=1`` allows it):
:func:`common.security.zenoh_config.check_plain`.

Payloads are JSON (:mod:`common.messages`); the encoding field is never relied on, since the
``zenoh`` CLI sends ``zenoh/bytes``. Every payload taken off the bus goes through
:func:`decode`: :func:`check_payload` bounds its size (:data:`MAX_PAYLOAD_BYTES`) and its
nesting (:data:`MAX_DEPTH`) before any parsing, then the message type's schema checks the rest.
"""

from __future__ import annotations

import contextlib
import os
import re
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Generic, TypeVar

import numpy as np
import zenoh

from common import messages as m
from common.keys import Keys, root_from_env
from common.security.layout import Secrets
from common.security.zenoh_config import check_plain, secure_client

DEFAULT_PORT = 7447
"""The router's port on 127.0.0.1 when nothing says otherwise."""
DEFAULT_ENDPOINT = f"tcp/127.0.0.1:{DEFAULT_PORT}"
CONGESTION = zenoh.CongestionControl.DROP
"""The congestion policy of the control loop's publishers: a full queue towards one receiver
drops for it."""
CONGESTION_LATCHED = zenoh.CongestionControl.BLOCK
"""The congestion policy of a rare message whose receivers keep it as their state (the
planner's plan): its loss would stall a run, and a wait on a slow receiver holds up no tick."""
M = TypeVar("M", bound=m.Message)

TX_QUEUE_BATCHES = 16
"""Batches (64 KiB each) a link's transmission queue holds per priority, zenoh's largest
(its default: 2): a queue that fills drops (:data:`CONGESTION`) after 1 ms, so it must hold
the bursts of a receiver that a loaded machine schedules late, such as the niced recorder
(128 KiB is 40 ms of a 2,400 msg/s stream), and only a stalled receiver loses messages."""


def tune_transmission(conf: zenoh.Config) -> None:
    """Every tandem session's and router's transmission queues (:data:`TX_QUEUE_BATCHES`)."""
    conf.insert_json5("transport/link/tx/queue/size/data", str(TX_QUEUE_BATCHES))


MAX_PAYLOAD_BYTES = 1_000_000
"""Largest payload taken off the bus, bytes (a 10,000-step footstep list fits)."""
MAX_DEPTH = 16
"""Deepest nesting of JSON arrays and objects taken off the bus (the deepest message, a
parameter reply's scenario, nests 5)."""

_STRING = re.compile(rb'"(?:[^"\\]++|\\.)*+"')
_MARKS = bytes(b for b in range(256) if b not in b'[]{}"\\')
"""Every byte but brackets, quotes and backslashes (deleted by ``bytes.translate``)."""
_SQUARE = bytes.maketrans(b"{}", b"[]")
_SHORT = 256
"""Brackets up to this many are peeled pass by pass; more are summed with NumPy."""
_STEP = np.zeros(256, np.int8)
_STEP[[ord("["), ord("{")]] = 1
_STEP[[ord("]"), ord("}")]] = -1


def nesting_depth(data: bytes) -> int:
    """Deepest nesting of arrays and objects in the JSON text ``data`` (brackets inside
    strings do not count): C loops only (translate, split, replace or a cumulative sum), no
    recursion, whatever the input."""
    marks = data.translate(None, _MARKS)
    if b"\\" in marks:  # escaped quotes: find the strings properly
        marks = _STRING.sub(b"", data).translate(None, _MARKS)
    brackets = b"".join(marks.split(b'"')[::2]).translate(None, b'"\\')
    if len(brackets) > _SHORT:
        return int(np.cumsum(_STEP[np.frombuffer(brackets, np.uint8)], dtype=np.int64).max())
    square = brackets.translate(_SQUARE)
    depth = 0
    while square:  # peel the innermost pairs, one level a pass
        inner = square.replace(b"[]", b"")
        if len(inner) == len(square):  # unbalanced: every bracket left may nest
            return depth + len(inner)
        square, depth = inner, depth + 1
    return depth


def check_payload(data: bytes) -> None:
    """Refuse, before any parsing, a payload over :data:`MAX_PAYLOAD_BYTES` or nested deeper
    than :data:`MAX_DEPTH`: raises :class:`~common.messages.DecodeError` naming the limit."""
    if len(data) > MAX_PAYLOAD_BYTES:
        raise m.DecodeError(
            f"payload of {len(data)} bytes exceeds the limit of {MAX_PAYLOAD_BYTES} bytes"
        )
    if data.count(b"[") + data.count(b"{") <= MAX_DEPTH:
        return  # fewer openings than the limit: no need to trace the nesting
    depth = nesting_depth(data)
    if depth > MAX_DEPTH:
        raise m.DecodeError(f"payload nested {depth} deep exceeds the limit of {MAX_DEPTH}")


def decode(payload: bytes | bytearray | memoryview, kind: type[M]) -> M:
    """A payload off the bus → a validated message of ``kind``: :func:`check_payload`, then
    :func:`common.messages.decode`; raises :class:`~common.messages.DecodeError` with the
    reason. Every receiving path (subscribers, queryables, the recorder) decodes with it."""
    data = bytes(payload)
    check_payload(data)
    return m.decode(data, kind)


@dataclass(frozen=True)
class BusConfig:
    """Where and how to connect."""

    connect: tuple[str, ...] = (DEFAULT_ENDPOINT,)
    mode: str = "client"
    config_file: Path | None = None
    root: str = "tandem"
    secrets: Path | None = None
    """A folder made by ``tandem certs``: TLS and a password (:mod:`common.security`)."""
    host: str = "localhost"
    """Whose certificate this session presents (a host of the secrets folder)."""
    user: str | None = None
    """The bus user it authenticates as; None: the :class:`Bus`'s sender."""

    @classmethod
    def from_env(cls) -> BusConfig:
        connect = os.environ.get("TANDEM_ZENOH_CONNECT", DEFAULT_ENDPOINT)
        config_file = os.environ.get("TANDEM_ZENOH_CONFIG")
        secrets = os.environ.get("TANDEM_SECRETS")
        return cls(
            connect=tuple(e.strip() for e in connect.split(",") if e.strip()),
            mode=os.environ.get("TANDEM_ZENOH_MODE", "client"),
            config_file=Path(config_file) if config_file else None,
            root=root_from_env(),
            secrets=Path(secrets) if secrets else None,
            host=os.environ.get("TANDEM_HOST", "localhost"),
            user=os.environ.get("TANDEM_ZENOH_USER") or None,
        )

    def zenoh_config(self, user: str | None = None) -> zenoh.Config:
        """The session's config; ``user`` is the bus user when :attr:`user` is not set."""
        check_plain(self.connect, secure=self.secrets is not None)
        conf = zenoh.Config.from_file(str(self.config_file)) if self.config_file else zenoh.Config()
        conf.insert_json5("mode", f'"{self.mode}"')
        tune_transmission(conf)
        endpoints = ", ".join(f'"{e}"' for e in self.connect)
        conf.insert_json5("connect/endpoints", f"[{endpoints}]")
        if self.mode == "client":
            # A service must not come up talking to nobody: fail if the router is absent.
            conf.insert_json5("scouting/multicast/enabled", "false")
        if self.secrets is not None:
            name = self.user or user
            if name is None:
                raise ValueError("a secure session needs a user (BusConfig.user)")
            secure_client(conf, Secrets(self.secrets), self.host, name)
        return conf


def _direct(handler: Callable[[zenoh.Sample], None]) -> zenoh.handlers.Callback:
    return zenoh.handlers.Callback(handler, indirect=False)


class TypedPublisher(Generic[M]):
    """Publishes one message type on one key, numbering its headers.

    Each message goes out with zenoh source info: this publisher's entity id (its session's
    zid and its own eid) and the header's ``seq``, so a receiver counts gaps per publishing
    session without decoding the payload (:mod:`services.recorder.loss`).
    """

    def __init__(self, publisher: zenoh.Publisher, sender: str) -> None:
        self._publisher = publisher
        self._sender = sender
        self._seq = 0
        self._lock = threading.Lock()

    def header(self, stamp: float, tick: int) -> m.Header:
        """Next header of this publisher (the sequence number lets receivers count losses)."""
        with self._lock:
            seq = self._seq
            self._seq += 1
        return m.Header(stamp=stamp, tick=tick, sender=self._sender, seq=seq)

    def put(self, msg: M) -> None:
        header = getattr(msg, "header", None)
        if isinstance(header, m.Header):
            info = zenoh.SourceInfo(self._publisher.id, header.seq)
            self._publisher.put(m.encode(msg), source_info=info)
        else:
            self._publisher.put(m.encode(msg))

    def close(self) -> None:
        self._publisher.undeclare()


class Latest(Generic[M]):
    """See :meth:`Bus.latest`: ``get()`` is the newest valid message so far, or None."""

    def __init__(self, subscriber: zenoh.Subscriber, kind: type[M]) -> None:
        self._subscriber = subscriber
        self._kind = kind
        self._last: M | None = None

    def get(self) -> M | None:
        sample = self._subscriber.try_recv()
        if sample is not None:
            with contextlib.suppress(m.DecodeError):  # keep the last valid one
                self._last = decode(sample.payload.to_bytes(), self._kind)
        return self._last


@dataclass
class Bus:
    """A Zenoh session with tandem's typed helpers. Use as a context manager."""

    config: BusConfig = field(default_factory=BusConfig.from_env)
    sender: str = "tandem"
    session: zenoh.Session = field(init=False)
    keys: Keys = field(init=False)
    _declared: list = field(init=False, default_factory=list)

    def __post_init__(self) -> None:
        self.session = zenoh.open(self.config.zenoh_config(self.sender))
        self.keys = Keys(self.config.root)

    # -- publish -----------------------------------------------------------------------------

    def publisher(self, key: str, kind: type[M], *, latched: bool = False) -> TypedPublisher[M]:
        """A numbering publisher on ``key`` that drops rather than blocks under congestion.

        Delivery is reliable (TCP, no drop on a healthy link); only a receiver whose queue is
        full (a stalled or slow recorder) misses messages, and it sees the gaps. A publisher
        never waits for the slowest receiver: docs/architecture.md, "The bus layer". A
        ``latched`` publisher (:data:`CONGESTION_LATCHED`) blocks instead: a large, rare
        message the receivers keep, such as a plan, is fragmented, and a fragment dropped on
        a busy machine loses all of it.
        """
        del kind  # the type documents intent; encoding is by the message itself
        policy = CONGESTION_LATCHED if latched else CONGESTION
        pub = self.session.declare_publisher(key, congestion_control=policy)
        typed: TypedPublisher[M] = TypedPublisher(pub, self.sender)
        self._declared.append(pub)
        return typed

    def put(self, key: str, msg: m.Message) -> None:
        """One-off publication (commands, errors)."""
        self.session.put(key, m.encode(msg))

    # -- subscribe ---------------------------------------------------------------------------

    def subscribe(
        self,
        key: str,
        kind: type[M],
        on_message: Callable[[str, M], None],
        on_invalid: Callable[[str, bytes, m.DecodeError], None],
        *,
        direct: bool = True,
    ) -> zenoh.Subscriber:
        """Decode every sample on ``key`` as ``kind``; bad payloads go to ``on_invalid``.

        ``direct``: run the handler on zenoh's receiving thread (no hand-off to a Python
        thread per subscriber: lower latency). Handlers must then be quick; pass
        ``direct=False`` for one that may take long (it gets its own thread and queue).
        """

        def handler(sample: zenoh.Sample) -> None:
            payload = sample.payload.to_bytes()
            key_str = str(sample.key_expr)
            try:
                msg = decode(payload, kind)
            except m.DecodeError as exc:
                on_invalid(key_str, payload, exc)
                return
            on_message(key_str, msg)

        sub = self.session.declare_subscriber(key, _direct(handler) if direct else handler)
        self._declared.append(sub)
        return sub

    def subscribe_raw(
        self, key: str, on_sample: Callable[[zenoh.Sample], None], *, direct: bool = True
    ) -> zenoh.Subscriber:
        sub = self.session.declare_subscriber(key, _direct(on_sample) if direct else on_sample)
        self._declared.append(sub)
        return sub

    def fifo(self, key: str, capacity: int) -> zenoh.Subscriber:
        """Every sample on ``key``, queued by zenoh for a reader thread (``try_recv``/``recv``).

        No Python runs on zenoh's receiving thread; a full queue holds up this session's
        receiving thread, and the router then drops what it cannot queue for this session
        (publishers never block on it): the reader counts those from the sequence numbers.
        """
        sub = self.session.declare_subscriber(key, zenoh.handlers.FifoChannel(capacity))
        self._declared.append(sub)
        return sub

    def latest(self, key: str, kind: type[M]) -> Latest[M]:
        """The most recent message on ``key``, kept by zenoh (no Python code per message).

        For readers that only want the current value now and then (progress displays, a
        planner's start pose): a ring buffer of one in zenoh's own threads.
        """
        sub = self.session.declare_subscriber(key, zenoh.handlers.RingChannel(1))
        self._declared.append(sub)
        return Latest(sub, kind)

    # -- queries -----------------------------------------------------------------------------

    def queryable(self, key: str, on_query: Callable[[zenoh.Query], None]) -> zenoh.Queryable:
        q = self.session.declare_queryable(key, on_query, complete=True)
        self._declared.append(q)
        return q

    def get(
        self, selector: str, payload: bytes | None = None, timeout: float = 2.0
    ) -> list[tuple[str, bytes, bool]]:
        """All replies as (key, payload, ok) — ok is False for an error reply."""
        replies = self.session.get(selector, payload=payload, timeout=timeout)
        out: list[tuple[str, bytes, bool]] = []
        for reply in replies:
            if reply.ok is not None:
                out.append((str(reply.ok.key_expr), reply.ok.payload.to_bytes(), True))
            else:
                out.append(("", reply.err.payload.to_bytes(), False))
        return out

    # -- liveliness --------------------------------------------------------------------------

    def declare_token(self, key: str) -> zenoh.LivelinessToken:
        token = self.session.liveliness().declare_token(key)
        self._declared.append(token)
        return token

    def watch_liveliness(
        self, key_expr: str, on_change: Callable[[str, bool], None]
    ) -> zenoh.Subscriber:
        """Call ``on_change(key, alive)`` for every token appearing or vanishing (with history)."""

        def handler(sample: zenoh.Sample) -> None:
            on_change(str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT)

        sub = self.session.liveliness().declare_subscriber(key_expr, handler, history=True)
        self._declared.append(sub)
        return sub

    def alive(self, key_expr: str, timeout: float = 2.0) -> list[str]:
        """Keys of the liveliness tokens alive now."""
        replies = self.session.liveliness().get(key_expr, timeout=timeout)
        return [str(r.ok.key_expr) for r in replies if r.ok is not None]

    # -- lifetime ----------------------------------------------------------------------------

    def close(self) -> None:
        for entity in reversed(self._declared):
            with contextlib.suppress(zenoh.ZError):  # already gone with its session
                entity.undeclare()
        self._declared.clear()
        self.session.close()

    def __enter__(self) -> Bus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
