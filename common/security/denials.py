"""The router's log of what it refused: a connection without valid credentials, and every
act its access control denied, one logfmt warning each (``msg=refused``).

zenoh writes these decisions to its own log (tracing, on stdout) only: at ``trace`` for the
access control, next to a line for every message allowed, and at ``debug`` for the
handshake. :func:`capture` points zenoh's log at a pipe and a thread that keeps the
refusals and drops the rest. Evaluations made to cache a key's permissions (a block of one
line per kind of message after ``caching permissions for``) are not attempts and are
skipped; an attempt on a cached key is logged from its cached result. A repeated refusal
(same user, act and key) is logged at most once a second, with the count it stands for.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import re
import threading
import time

import zenoh

from common.logs import Logger

DIRECTIVES = (
    "warn,"
    "zenoh::net::routing::interceptor::access_control=trace,"
    "zenoh_transport::unicast::establishment::accept=debug,"
    "zenoh_link_tls::unicast=debug"
)
"""The zenoh log the router reads (``RUST_LOG`` syntax)."""
CACHE_BLOCK = 9
"""Lines of permission evaluations after a ``caching permissions for`` line (one per kind of
message: zenoh's ``compute_keyexpr_cache``)."""
REPEAT_S = 1.0
BATCH_S = 0.02
"""Pause between two reads of zenoh's log: its lines wait in the pipe meanwhile."""
PIPE_BYTES = 1 << 20
"""The pipe's size asked for (Linux's default maximum): a batch of lines at any rate."""
F_SETPIPE_SZ = 1031
MARKERS = (b"unauthorized", b"caching permissions", b"WARN", b"UsrPwd", b"Accepted TLS")
"""What a batch holds if any of its lines matters to :meth:`DenialLog.line`."""

_ANSI = re.compile(r"\x1b\[[0-9;]*m")
_THREAD = re.compile(r"ThreadId\((\d+)\)")
_SUBJECT_USER = re.compile(r"Username\(([^)]*)\)")
_DENIED = re.compile(
    r"(?:Using cached result: )?(?P<zid>[0-9a-f]+)(?: on (?P<subject>\S+))? is unauthorized to "
    r"(?P<act>.+?) \(ingress\) on (?P<key>\S+)"
)
_ACCEPTED = re.compile(r"Accepted TLS connection on \S+ (?P<peer>\S+)\. Common Name: (?P<cn>\S*)\.")
_AUTH = re.compile(r"UsrPwd extension - Recv (?P<step>\w+)\. (?P<why>[^.]+)\.")
PROBE = "handshake eof"
"""A connection closed before its first TLS byte: a port probe (the launcher's wait for the
router, compose's health check), not an attempt to get in."""
_TLS_FAILED = re.compile(r" WARN .*zenoh_link_tls::unicast: (?P<why>[^.]+)")
"""A handshake the TLS listener refused (no client certificate, not TLS at all, ...)."""


def _thread(text: str) -> str:
    found = _THREAD.search(text)
    return found.group(1) if found else ""


class DenialLog:
    """Turns zenoh log lines into refusal warnings on ``log`` (see the module's docstring)."""

    def __init__(self, log: Logger) -> None:
        self.log = log
        self.refused = 0
        self._block: dict[str, int] = {}
        self._users: dict[str, str] = {}
        self._peer: dict[str, str] = {}
        self._last: dict[tuple[str, str, str], tuple[float, int]] = {}

    def line(self, raw: str) -> None:
        """One line of zenoh's log."""
        if "is authorized" in raw:  # the common case, first
            if self._block:
                self._in_block(_thread(raw))
            return
        text = _ANSI.sub("", raw).rstrip("\n")
        thread = _thread(text)
        if "caching permissions for" in text:
            self._block[thread] = CACHE_BLOCK
            return
        if self._in_block(thread):
            self._remember_user(text)
            return
        if (denied := _DENIED.search(text)) is not None:
            self._remember_user(text)
            zid = denied["zid"]
            self._refuse(self._users.get(zid, "?"), zid, denied["act"], denied["key"])
        elif (accepted := _ACCEPTED.search(text)) is not None:
            self._peer[thread] = f"{accepted['peer']} cn={accepted['cn'] or '-'}"
        elif (auth := _AUTH.search(text)) is not None:
            self.refused += 1
            self.log.warning(
                "refused",
                act="connect",
                reason=f"credentials: {auth['why']}",
                peer=self._peer.pop(thread, "?"),
            )
        elif (tls := _TLS_FAILED.search(text)) is not None and PROBE not in tls["why"]:
            self.refused += 1
            self.log.warning("refused", act="connect", reason=f"tls: {tls['why']}")

    def open_block(self) -> bool:
        """Whether a cache block is still being counted (its lines must all be read)."""
        return bool(self._block)

    def _in_block(self, thread: str) -> bool:
        """Whether this line of ``thread`` is one of a cache block's evaluations (counted)."""
        left = self._block.get(thread, 0)
        if left <= 0:
            return False
        if left == 1:
            del self._block[thread]
        else:
            self._block[thread] = left - 1
        return True

    def _remember_user(self, text: str) -> None:
        found = _DENIED.search(text) or re.search(
            r"(?P<zid>[0-9a-f]{16,}) on (?P<subject>\S+)", text
        )
        if found is not None and found["subject"]:
            user = _SUBJECT_USER.search(found["subject"])
            if user is not None:
                self._users[found["zid"]] = user.group(1)

    def _refuse(self, user: str, zid: str, act: str, key: str) -> None:
        self.refused += 1
        now = time.monotonic()
        last, count = self._last.get((zid, act, key), (-REPEAT_S, 0))
        if now - last < REPEAT_S:
            self._last[(zid, act, key)] = (last, count + 1)
            return
        self._last[(zid, act, key)] = (now, 0)
        extra = {"repeats": count} if count else {}
        self.log.warning("refused", act=act.lower(), key=key, user=user, zid=zid, **extra)


def capture(log: Logger) -> DenialLog:
    """Route zenoh's log (stdout) through a :class:`DenialLog` on a daemon thread. Call once,
    before the router's session opens; the process's stdout is zenoh's from then on.

    The thread reads in batches (:data:`BATCH_S` apart, from a pipe of :data:`PIPE_BYTES`),
    so the allowed messages' lines cost one wake-up a batch instead of one each, and skips a
    batch without a refusal's marker unread line by line."""
    denials = DenialLog(log)
    read_fd, write_fd = os.pipe()
    with contextlib.suppress(OSError):  # a smaller pipe works too: the batches are shorter
        fcntl.fcntl(write_fd, F_SETPIPE_SZ, PIPE_BYTES)
    os.dup2(write_fd, 1)
    os.close(write_fd)
    os.environ["RUST_LOG"] = DIRECTIVES
    zenoh.try_init_log_from_env()

    def pump() -> None:
        rest = b""
        while chunk := os.read(read_fd, PIPE_BYTES):
            lines = (rest + chunk).split(b"\n")
            rest = lines.pop()
            if denials.open_block() or any(mark in chunk for mark in MARKERS):
                for raw in lines:
                    denials.line(raw.decode(errors="replace"))
            time.sleep(BATCH_S)

    threading.Thread(target=pump, name="zenoh-log", daemon=True).start()
    return denials
