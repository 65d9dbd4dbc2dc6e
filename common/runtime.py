"""What every service shares: start-up, liveliness, status, parameters, errors, shutdown.

A service is a thin layer over its numerical core::

    with Service("central_mpc", scenario) as svc:
        svc.subscribe(svc.keys.state(1), RobotState, on_state)
        pub = svc.publisher(svc.keys.com_cmd(1), ComCmd)
        svc.start()
        while svc.running: ...

:meth:`Service.start` declares the liveliness token ``<root>/alive/<name>``, the
``<root>/<name>/status`` queryable (uptime, tick, counters, last error) and
``<root>/<name>/params`` (get: read all parameters; put a :class:`~common.messages.ParamSet`:
change one that :data:`common.config.RUNTIME_PARAMS` lists as writable). Every input a handler
refuses (:class:`~common.errors.Rejected`, a payload that does not decode included) is answered
on ``<root>/<name>/error`` with the key and the reason, and logged; any other exception from a
handler is an internal error: logged with its traceback and answered as ``internal error: …``,
so a bug is never presented as the sender's fault. Either way the service keeps running.
SIGINT/SIGTERM set :attr:`Service.stop_event` at once and bound the stop
(:mod:`common.stopping`); :meth:`close` (also on ``with`` exit) undeclares everything after
in-flight handlers have returned.

Every log line at ``info`` or above also goes out on ``<root>/<name>/log``
(:class:`~common.messages.LogLine`, stamped with the service's sim time), at most
:data:`LOG_RATE` lines a second (a burst of :data:`LOG_BURST`); lines over that are counted
(``log_dropped``), and stderr still has every one.

A service off the control loop (the recorder, the planner) is made with ``background=True``:
it lowers its own CPU priority (:data:`BACKGROUND_NICENESS`) before any of its threads exist,
so on a machine with few cores the simulator, the agents and the MPC run first and it catches
up in between (its inputs are buffered).
"""

from __future__ import annotations

import collections
import os
import threading
import time
import traceback
from collections.abc import Callable
from typing import Any, TypeVar

import zenoh

from common import config as cfg
from common import messages as m
from common.bus import Bus, BusConfig, TypedPublisher
from common.errors import Rejected
from common.logs import get_logger
from common.stopping import StopSignals

M = TypeVar("M", bound=m.Message)

BACKGROUND_NICENESS = 10
"""Niceness a background service adds to its own (Linux: every thread it creates later)."""
EXIT_NAME_IN_USE = 3
"""Exit status of a service that refused to start: its name's token is alive elsewhere."""
NAME_RELEASE_S = 3.0
"""Wall seconds a starting service waits for a token of its name to vanish (a killed
predecessor's, until the router notices) before it refuses to start."""


class NameInUse(SystemExit):
    """Another process holds this service's liveliness token: two of one name would mix
    their messages, so this one does not start (exit :data:`EXIT_NAME_IN_USE`)."""

    def __init__(self) -> None:
        super().__init__(EXIT_NAME_IN_USE)


LOG_RATE = 50.0
"""Log lines a second a service publishes on ``<root>/<name>/log``, on average."""
LOG_BURST = 200
"""Log lines a service may publish at once before :data:`LOG_RATE` applies."""


class LogChannel:
    """A logger's sink: each line at ``info`` or above on ``<root>/<name>/log``, bounded.

    Never blocks: a line that arrives while another is being published (another thread, a
    signal handler on this one) or beyond the rate is dropped and counted.
    """

    def __init__(self, svc: Service) -> None:
        self._svc = svc
        self._pub = svc.bus.publisher(svc.keys.log(svc.name), m.LogLine)
        self._lock = threading.Lock()
        self._tokens = float(LOG_BURST)
        self._last = time.monotonic()

    def __call__(self, level: str, line: str) -> None:
        if level == "debug":
            return
        if not self._lock.acquire(blocking=False):
            self._svc.counters["log_dropped"] += 1
            return
        try:
            now = time.monotonic()
            self._tokens = min(LOG_BURST, self._tokens + (now - self._last) * LOG_RATE)
            self._last = now
            if self._tokens < 1.0:
                self._svc.counters["log_dropped"] += 1
                return
            self._tokens -= 1.0
            header = self._pub.header(self._svc._clock_stamp, self._svc.tick)
            self._pub.put(m.LogLine(header=header, level=level, line=m.clip_text(line)))
        finally:
            self._lock.release()


class Service:
    """The runtime of one tandem process."""

    def __init__(
        self,
        name: str,
        scenario: cfg.Scenario,
        *,
        kind: str | None = None,
        bus_config: BusConfig | None = None,
        on_param: Callable[[str, object], None] | None = None,
        background: bool = False,
    ) -> None:
        if background:
            # Before the zenoh session: its threads inherit the niceness of this one.
            os.nice(BACKGROUND_NICENESS)
        self.name = name
        self.kind = kind or name.split(".")[0]
        self.scenario = scenario
        self.log = get_logger(name)
        self.bus = Bus(bus_config or BusConfig.from_env(), sender=name)
        self.keys = self.bus.keys
        self.counters: collections.Counter[str] = collections.Counter()
        self.tick = 0
        self.state = "starting"
        self.last_error = ""
        self.stop_event = threading.Event()
        self.started_at = time.monotonic()
        self.on_param = on_param
        """Called with (name, value) after a run-time parameter changed; raises
        :class:`~common.errors.Rejected` to refuse the value (the old scenario stays)."""
        self._lock = threading.RLock()
        self._clock_stamp = 0.0
        self._error_pub = self.bus.publisher(self.keys.error(name), m.Error)
        self.inputs: list[str] = []
        """The keys this service validates (:meth:`subscribe`, :meth:`queryable`), in the
        status: what a fuzzer sends to."""
        self._inflight = 0
        self._inflight_done = threading.Condition()
        self._signal_reason = ""
        """Why a signal stopped the service ("" if none did)."""
        self._signals = StopSignals(self.stop_event, self.log, self._on_signal)
        self.log.sink = LogChannel(self)

    # -- lifecycle ---------------------------------------------------------------------------

    def start(self) -> None:
        """Declare liveliness, status and params; install signal handlers (main thread only).

        Raises :class:`NameInUse` (after logging why) if ``<root>/alive/<name>`` is still
        declared by another process :data:`NAME_RELEASE_S` after the first look.
        """
        self._refuse_if_taken()
        # Handlers first: once the token is up, anyone may ask us to stop.
        if threading.current_thread() is threading.main_thread():
            self._signals.install()
        self.queryable(self.keys.status(self.name), self._on_status)
        self.queryable(self.keys.params(self.name), self._on_params_get)
        self.subscribe(self.keys.params(self.name), m.ParamSet, self._on_params_set)
        self.bus.declare_token(self.keys.alive(self.name))
        self.state = "running"
        self.log.info("service up", root=self.keys.root, connect=",".join(self.bus.config.connect))

    def _refuse_if_taken(self) -> None:
        key = self.keys.alive(self.name)
        deadline = time.monotonic() + NAME_RELEASE_S
        while self.bus.alive(key, timeout=2.0):
            if time.monotonic() >= deadline:
                self.log.error(
                    "refusing to start: a service of this name is alive on this router and key"
                    " root (another run?); stop it, or use another --port / TANDEM_ROOT",
                    token=key,
                    connect=",".join(self.bus.config.connect),
                )
                raise NameInUse()
            time.sleep(0.2)

    def reachable(self) -> bool:
        """Whether the session reaches a router or a peer now (a client: its router)."""
        info = self.bus.session.info
        return bool(list(info.routers_zid())) or bool(list(info.peers_zid()))

    @property
    def running(self) -> bool:
        return not self.stop_event.is_set()

    def _on_signal(self, signum: int) -> None:
        """SIGINT or SIGTERM (on the main thread; the stop event is already set): no lock, no
        I/O, since it interrupts the main thread wherever it is; :meth:`close` logs why."""
        if not self._signal_reason:
            self._signal_reason = f"signal {signum}"
            self.state = "stopping"

    def request_stop(self, reason: str) -> None:
        if not self.stop_event.is_set():
            self.log.info("stopping", reason=reason)
            self.state = "stopping"
            self.stop_event.set()

    def wait(self, timeout: float | None = None) -> bool:
        """Block until a stop is requested (or ``timeout`` s); True if stopping."""
        return self.stop_event.wait(timeout)

    def close(self) -> None:
        """Finish in-flight handlers, then undeclare everything and close the session."""
        if self._signal_reason:
            self.log.info("stopping", reason=self._signal_reason)
        self.stop_event.set()
        with self._inflight_done:
            self._inflight_done.wait_for(lambda: self._inflight == 0, timeout=5.0)
        self.state = "stopped"
        self.log.sink = None
        self.bus.close()
        if threading.current_thread() is threading.main_thread():
            self._signals.uninstall()
        self.log.info("service stopped", **{k: v for k, v in sorted(self.counters.items())})

    def __enter__(self) -> Service:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- publish / subscribe -----------------------------------------------------------------

    def publisher(self, key: str, kind: type[M], *, latched: bool = False) -> TypedPublisher[M]:
        """See :meth:`common.bus.Bus.publisher`."""
        return self.bus.publisher(key, kind, latched=latched)

    def subscribe(
        self, key: str, kind: type[M], handler: Callable[[str, M], None], *, direct: bool = True
    ) -> zenoh.Subscriber:
        """Subscribe with validation: a bad payload, a refusal or a handler failure →
        :meth:`reject` (a failure other than :class:`~common.errors.Rejected` as
        ``internal error: …``, with its traceback in the log).

        ``direct=False`` for a handler that may take long (see :meth:`Bus.subscribe`).
        """

        def on_message(key_str: str, msg: M) -> None:
            with self._inflight_done:
                self._inflight += 1
            try:
                self.counters[f"rx.{kind.__name__}"] += 1
                handler(key_str, msg)
            except Exception as exc:
                self._handler_failed(key_str, m.encode(msg), exc)
            finally:
                with self._inflight_done:
                    self._inflight -= 1
                    self._inflight_done.notify_all()

        def on_invalid(key_str: str, payload: bytes, exc: m.DecodeError) -> None:
            self.reject(key_str, payload, str(exc))

        self.inputs.append(key)
        return self.bus.subscribe(key, kind, on_message, on_invalid, direct=direct)

    def queryable(self, key: str, handler: Callable[[zenoh.Query], None]) -> zenoh.Queryable:
        """Declare a queryable whose failures are answered like a subscriber's.

        ``handler`` replies itself. If it raises, the query gets an error reply with the
        reason and the failure goes to :meth:`reject`: a :class:`~common.errors.Rejected`
        as is, anything else as ``internal error: …`` with its traceback in the log.
        """

        def on_query(query: zenoh.Query) -> None:
            try:
                handler(query)
            except Exception as exc:
                body = query.payload.to_bytes() if query.payload is not None else b""
                reason = self._handler_failed(
                    str(query.key_expr), body or str(query.selector).encode(), exc
                )
                try:
                    query.reply_err(reason.encode())
                except Exception as reply_exc:  # the querier may be gone; the log has it
                    self.log.error("could not reply", reason=repr(reply_exc))

        self.inputs.append(key)
        return self.bus.queryable(key, on_query)

    def _handler_failed(self, key: str, payload: bytes, exc: Exception) -> str:
        """Answer a handler's exception on ``…/error``; returns the reason given.

        Only :class:`~common.errors.Rejected` is the sender's fault; anything else is a bug
        here, so its traceback goes to the log.
        """
        if isinstance(exc, Rejected):
            reason = str(exc)
        else:
            self.log.error("handler failed", key=key, trace=traceback.format_exc())
            reason = f"internal error: {exc!r}"
        self.reject(key, payload, reason)
        return reason

    def reject(self, key: str, payload: bytes, reason: str) -> None:
        """Answer a rejected input on ``…/error`` and in the log; never raises."""
        excerpt = payload[:200].decode("utf-8", errors="replace")
        reason = reason[:2000]
        with self._lock:
            self.counters["errors"] += 1
            self.last_error = f"{key}: {reason}"
        self.log.warning("rejected input", key=key, reason=reason)
        try:
            msg = m.Error(
                header=self._error_pub.header(self._clock_stamp, self.tick),
                service=self.name,
                key=key[:512],
                reason=reason,
                payload_excerpt=excerpt[:256],
            )
            self._error_pub.put(msg)
        except Exception as exc:  # the session may be closing; the log has it
            self.log.error("could not publish error", reason=repr(exc))

    def set_time(self, stamp: float, tick: int) -> None:
        """The sim time and tick the service is at (for status and error headers)."""
        self._clock_stamp = stamp
        self.tick = tick

    # -- status and params -------------------------------------------------------------------

    def status(self) -> m.Status:
        with self._lock:
            return m.Status(
                service=self.name,
                uptime_s=time.monotonic() - self.started_at,
                tick=self.tick,
                counters=dict(self.counters),
                last_error=self.last_error[:2048],
                state=self.state,
                inputs=list(self.inputs),
            )

    def _on_status(self, query: zenoh.Query) -> None:
        query.reply(self.keys.status(self.name), m.encode(self.status()))

    def writable_params(self) -> tuple[str, ...]:
        return cfg.RUNTIME_PARAMS.get(self.kind, ())

    def params(self) -> m.Params:
        return m.Params(
            service=self.name,
            values=cfg.scenario_to_dict(self.scenario),
            writable=list(self.writable_params()),
        )

    def _on_params_get(self, query: zenoh.Query) -> None:
        query.reply(self.keys.params(self.name), m.encode(self.params()))

    def _on_params_set(self, key: str, msg: m.ParamSet) -> None:
        if msg.name not in self.writable_params():
            raise Rejected(
                f"parameter {msg.name!r} is not writable at run time; writable: "
                f"{', '.join(self.writable_params()) or 'none'}"
            )
        scenario = cfg.set_param(self.scenario, msg.name, msg.value)  # ConfigError: Rejected
        value: Any = cfg.get_param(scenario, msg.name)
        previous, self.scenario = self.scenario, scenario
        if self.on_param is not None:
            try:
                self.on_param(msg.name, value)  # reads self.scenario, the new one
            except Exception:
                self.scenario = previous
                raise
        self.log.info("parameter changed", name=msg.name, value=value)
