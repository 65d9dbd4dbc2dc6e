"""A placement's hosts on this one machine: one network namespace per host, a veth pair
per link, addresses from 10.77.N.0/24 (``tandem up --placement``; root only).

Names carry the launcher's pid, ``tdm<pid>-<host>``, so parallel runs never collide and a
crashed run's namespaces are known as such: :func:`clean_stale` deletes every ``tdm<pid>-*``
whose pid is gone. The launcher itself (the operator's machine) stays in the root namespace,
linked to the operator host by one more veth, ``tdm<pid>o``. Link i (0 is the operator's) is
the /30 10.77.N.(4i) with .4i+1 on its first end and .4i+2 on its second; N is chosen free
among the root namespace's addresses, under a lock for parallel runs.

A link's conditions (:class:`common.placement.Link`) shape both ends' egress: a token
bucket (``tc tbf``) for the rate, an ``iptables -m statistic`` drop for the loss.
:meth:`Network.cut` takes a link down (both ends), :meth:`Network.mend` brings it back.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import re
import shutil
import subprocess
from collections.abc import Callable
from dataclasses import dataclass, field

from common.placement import Link, Placement

PREFIX = "tdm"
OPERATOR = "operator"
"""The root namespace's end of the operator's link."""
LOCK = "/run/tandem-netns.lock"
_NAME = re.compile(rf"^{PREFIX}(\d+)-[a-z0-9]+$")


class NetnsUnavailable(RuntimeError):
    """``ip netns`` cannot be used here (not root, no ``ip``)."""


def _ip(*args: str) -> str:
    done = subprocess.run(["ip", *args], capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"ip {' '.join(args)}: {done.stderr.strip()}")
    return done.stdout


def usable() -> str | None:
    """None if namespaces can be made here, else why not."""
    if shutil.which("ip") is None:
        return "no `ip` command (iproute2)"
    if os.geteuid() != 0:
        return "network namespaces need root (ip netns add)"
    return None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def namespaces() -> list[str]:
    """Every network namespace name on this machine."""
    return [line.split()[0] for line in _ip("netns", "list").splitlines() if line.strip()]


def clean_stale(say: Callable[[str], None]) -> list[str]:
    """Delete the namespaces (and operator veths) of runs whose launcher is gone."""
    gone = []
    for name in namespaces():
        found = _NAME.match(name)
        if found and not _alive(int(found.group(1))):
            with contextlib.suppress(RuntimeError):
                _ip("netns", "del", name)
            gone.append(name)
    for line in _ip("-o", "link", "show").splitlines():
        found = re.match(rf"^\d+: ({PREFIX}(\d+)o)[@:]", line)
        if found and not _alive(int(found.group(2))):
            with contextlib.suppress(RuntimeError):
                _ip("link", "del", found.group(1))
    if gone:
        say(f"removed {len(gone)} network namespaces of a crashed run: {', '.join(gone)}")
    return gone


def _free_block() -> int:
    """A third octet N with no 10.77.N.x address in the root namespace."""
    used = set(re.findall(r"inet 10\.77\.(\d+)\.", _ip("-o", "-4", "addr", "show")))
    start = os.getpid() % 250
    for n in range(250):
        block = (start + n) % 250 + 1
        if str(block) not in used:
            return block
    raise RuntimeError("no free 10.77.N.0/24 left in the root namespace")


@dataclass
class Network:
    """The namespaces of one run and each link's addresses."""

    pid: int
    block: int
    hosts: tuple[str, ...]
    addresses: dict[tuple[str, str], tuple[str, str]] = field(default_factory=dict)
    """Per link (a, b): a's address on it, b's address on it."""

    def ns(self, host: str) -> str:
        return f"{PREFIX}{self.pid}-{host}"

    @property
    def operator_veth(self) -> str:
        return f"{PREFIX}{self.pid}o"

    def exec(self, host: str) -> list[str]:
        """The command prefix that runs a process on ``host``."""
        return ["ip", "netns", "exec", self.ns(host)]

    def address(self, host: str, peer: str) -> str:
        """``host``'s address on its link to ``peer``."""
        if (host, peer) in self.addresses:
            return self.addresses[(host, peer)][0]
        return self.addresses[(peer, host)][1]

    def own(self, host: str) -> list[str]:
        """Every address ``host`` has (one per link)."""
        return [
            a if h == host else b for (h, p), (a, b) in self.addresses.items() if host in (h, p)
        ]

    def ends(self, a: str, b: str) -> list[tuple[str, str]]:
        """The link's two ends inside namespaces: (namespace, interface)."""
        return [(self.ns(h), f"to-{p}") for h, p in ((a, b), (b, a)) if h != OPERATOR]

    def cut(self, a: str, b: str) -> None:
        """The link between hosts a and b down, both ends (a cable pulled)."""
        for ns, dev in self.ends(a, b):
            _ip("-n", ns, "link", "set", dev, "down")

    def mend(self, a: str, b: str) -> None:
        """The link between hosts a and b up again, with its address."""
        for ns, dev in self.ends(a, b):
            _ip("-n", ns, "link", "set", dev, "up")

    def delete(self) -> None:
        """Delete every namespace of the run (their veths go with them)."""
        for host in self.hosts:
            with contextlib.suppress(RuntimeError):
                _ip("netns", "del", self.ns(host))
        with contextlib.suppress(RuntimeError):
            _ip("link", "del", self.operator_veth)


def _veth(net: Network, index: int, a: str, b: str) -> None:
    """Link ``index`` between hosts a and b (``OPERATOR``: the root namespace)."""
    ends = []
    for here, there in ((a, b), (b, a)):
        inside = here != OPERATOR
        name = f"to-{there}" if inside else net.operator_veth
        ends.append((here, name, ["netns", net.ns(here)] if inside else []))
    (ha, na, where_a), (hb, nb, where_b) = ends
    _ip("link", "add", "name", na, *where_a, "type", "veth", "peer", "name", nb, *where_b)
    base = 4 * index
    addr = (f"10.77.{net.block}.{base + 1}", f"10.77.{net.block}.{base + 2}")
    net.addresses[(a, b)] = addr
    for host, name, address in ((ha, na, addr[0]), (hb, nb, addr[1])):
        where = ["-n", net.ns(host)] if host != OPERATOR else []
        _ip(*where, "addr", "add", f"{address}/30", "dev", name)
        _ip(*where, "link", "set", name, "up")


def _run(*argv: str) -> None:
    done = subprocess.run(argv, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)}: {done.stderr.strip()}")


def shape(net: Network, a: str, b: str, cond: Link) -> None:
    """The conditions on both ends' egress of the link between a and b."""
    for ns, dev in net.ends(a, b):
        if cond.rate_kbit is not None:
            rate = f"{cond.rate_kbit:g}kbit"
            _run("tc", "-n", ns, "qdisc", "add", "dev", dev, "root", "tbf", "rate", rate,
                 "burst", "32kbit", "latency", "400ms")  # fmt: skip
        if cond.loss > 0.0:
            _run("ip", "netns", "exec", ns, "iptables", "-A", "OUTPUT", "-o", dev, "-m",
                 "statistic", "--mode", "random", "--probability", f"{cond.loss:g}", "-j",
                 "DROP")  # fmt: skip


def create(placement: Placement, pid: int | None = None) -> Network:
    """The run's namespaces, links and addresses; on any failure what was made is deleted."""
    why = usable()
    if why:
        raise NetnsUnavailable(why)
    net = Network(pid or os.getpid(), 0, tuple(placement.hosts))
    try:
        with open(LOCK, "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            net.block = _free_block()
            for host in placement.hosts:
                _ip("netns", "add", net.ns(host))
                _ip("-n", net.ns(host), "link", "set", "lo", "up")
            _veth(net, 0, OPERATOR, placement.operator)
        for index, (a, b) in enumerate(placement.links(), start=1):
            _veth(net, index, a, b)
            cond = placement.conditions(a, b)
            if cond is not None:
                shape(net, a, b, cond)
    except BaseException:
        net.delete()
        raise
    return net
