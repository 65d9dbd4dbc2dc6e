"""Where each process runs (the paper's Fig. 2): a placement file (TOML) names the hosts,
the services on each, and which hosts' routers each host's router connects to.

    port = 7447                       # every router's port on its host
    operator = "central"              # the host whose router the launcher and the CLI use

    [hosts.central]
    services = ["central_mpc", "planner", "recorder"]

    [hosts.robot1]
    services = ["robot_agent.1"]
    uplinks = ["central"]             # its router connects to central's router
    address = "192.168.1.11"          # optional: its address on real hosts

    [[link]]                          # optional: a link's conditions (namespaces only)
    between = ["robot2", "central"]
    rate_kbit = 2000                  # kbit/s each way (tc tbf)
    loss = 0.01                       # fraction of packets dropped each way (iptables)
    delay_ms = 5.0                    # one-way delay, ms (a relay: services.launcher.link_relay)
    jitter_ms = 3.0                   # ± ms around it, uniform (0 <= jitter_ms <= delay_ms)

Every host runs a router; the host's services connect to their own router on the host
(``tls/127.0.0.1:<port>``), and a router reaches the router of each of its ``uplinks``. Each
uplink is one link between two hosts (in ``tandem up --placement``, a veth pair between two
network namespaces). :func:`load_placement` checks the file and names the field at fault.

A ``[[link]]`` shapes one link in ``tandem up --placement`` (:mod:`services.launcher.netns`):
a rate limit (a token bucket, ``tc tbf``) and random loss (``iptables -m statistic``), and a
delay with jitter by a userspace TCP relay between the two routers
(:mod:`services.launcher.link_relay`): this kernel has no ``netem``.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import msgspec

from common.keys import SERVICES

PLACEMENTS = Path(__file__).resolve().parent.parent / "placements"
FIG2 = PLACEMENTS / "fig2.toml"
"""The paper's Fig. 2: central PC, two robots, and the world (the simulator)."""
COMPOSE = PLACEMENTS / "compose.toml"
"""Fig. 2 as docker-compose.yml runs it: each host's address its router's container name."""


MAX_DELAY_MS = 10_000.0
"""Longest one-way delay a link may have, ms."""


class PlacementError(ValueError):
    """A placement file that cannot be read or is not a valid placement."""


class Host(msgspec.Struct, forbid_unknown_fields=True, kw_only=True, frozen=True):
    """One machine: its services and the hosts whose routers its router connects to."""

    services: tuple[str, ...] = ()
    uplinks: tuple[str, ...] = ()
    address: str | None = None
    """Its address on real hosts (what the other hosts' routers connect to), or None."""


class Link(msgspec.Struct, forbid_unknown_fields=True, kw_only=True, frozen=True):
    """The conditions of the link between two hosts, each way."""

    between: tuple[str, str]
    rate_kbit: float | None = None
    """Rate limit, kbit/s (None: the veth's own)."""
    loss: float = 0.0
    """Fraction of packets dropped, 0 ≤ loss < 1."""
    delay_ms: float = 0.0
    """One-way delay, ms, 0 ≤ delay_ms ≤ :data:`MAX_DELAY_MS` (0: no relay on the link)."""
    jitter_ms: float = 0.0
    """Half-width of the uniform spread around the delay, ms, 0 ≤ jitter_ms ≤ delay_ms."""


class Placement(msgspec.Struct, forbid_unknown_fields=True, kw_only=True, frozen=True):
    """Hosts by name, every router's port, the operator's host, and links' conditions."""

    hosts: dict[str, Host]
    port: int = 7447
    operator: str = "central"
    link: tuple[Link, ...] = ()

    def conditions(self, a: str, b: str) -> Link | None:
        """The conditions of the link between hosts a and b (either order), if any."""
        return next((c for c in self.link if set(c.between) == {a, b}), None)

    def host_of(self, service: str) -> str:
        """The host ``service`` runs on."""
        return next(name for name, host in self.hosts.items() if service in host.services)

    def links(self) -> list[tuple[str, str]]:
        """Each link (host, uplink host), in file order."""
        return [(name, up) for name, host in self.hosts.items() for up in host.uplinks]


def check(placement: Placement, source: str = "<placement>") -> Placement:
    """``placement`` if every service runs on exactly one host, every uplink names another
    host, host names are short lowercase words, and all hosts are connected; else
    :class:`PlacementError` naming the field."""
    seen: dict[str, str] = {}
    for name, host in placement.hosts.items():
        if not name.isascii() or not name.isalnum() or not name.islower() or len(name) > 8:
            raise PlacementError(
                f"{source}: hosts.{name}: a host name is 1-8 lowercase letters or digits"
            )
        for service in host.services:
            if service not in SERVICES:
                raise PlacementError(
                    f"{source}: hosts.{name}.services: unknown service {service!r}"
                    f" (one of {', '.join(SERVICES)})"
                )
            if service in seen:
                raise PlacementError(
                    f"{source}: hosts.{name}.services: {service} is on hosts.{seen[service]} too"
                )
            seen[service] = name
        for up in host.uplinks:
            if up not in placement.hosts or up == name:
                raise PlacementError(f"{source}: hosts.{name}.uplinks: no other host {up!r}")
    missing = [s for s in SERVICES if s not in seen]
    if missing:
        raise PlacementError(f"{source}: hosts: no host runs {', '.join(missing)}")
    if placement.operator not in placement.hosts:
        raise PlacementError(f"{source}: operator: no host {placement.operator!r}")
    if not 1 <= placement.port <= 65535:
        raise PlacementError(f"{source}: port: {placement.port} is not a TCP port")
    _check_connected(placement, source)
    pairs = [set(pair) for pair in placement.links()]
    for i, cond in enumerate(placement.link):
        if set(cond.between) not in pairs:
            raise PlacementError(
                f"{source}: link[{i}].between: {' and '.join(cond.between)} share no link"
            )
        if cond.rate_kbit is not None and cond.rate_kbit <= 0:
            raise PlacementError(f"{source}: link[{i}].rate_kbit: must be > 0 kbit/s")
        if not 0.0 <= cond.loss < 1.0:
            raise PlacementError(f"{source}: link[{i}].loss: a fraction, 0 <= loss < 1")
        if not 0.0 <= cond.delay_ms <= MAX_DELAY_MS:
            raise PlacementError(
                f"{source}: link[{i}].delay_ms: 0 <= delay_ms <= {MAX_DELAY_MS:g} ms"
            )
        if not 0.0 <= cond.jitter_ms <= cond.delay_ms:
            raise PlacementError(
                f"{source}: link[{i}].jitter_ms: 0 <= jitter_ms <= delay_ms ({cond.delay_ms:g} ms)"
            )
    return placement


def _check_connected(placement: Placement, source: str) -> None:
    reached = {placement.operator}
    links = placement.links()
    grown = True
    while grown:
        grown = False
        for a, b in links:
            if (a in reached) != (b in reached):
                reached |= {a, b}
                grown = True
    apart = sorted(set(placement.hosts) - reached)
    if apart:
        raise PlacementError(f"{source}: hosts.{apart[0]}.uplinks: no link reaches the operator")


def placement_from_dict(raw: dict, source: str = "<dict>") -> Placement:
    """Validate a plain mapping as a placement (each host on its own, so that an error names
    the host: msgspec's paths leave out a mapping's keys)."""
    hosts = raw.get("hosts") if isinstance(raw, dict) else None
    if isinstance(hosts, dict):
        for name, host in hosts.items():
            try:
                msgspec.convert(host, Host, strict=True)
            except msgspec.ValidationError as exc:
                where = str(exc).replace("$.", f"hosts.{name}.").replace("- at `$`", "")
                raise PlacementError(f"{source}: hosts.{name}: {where}") from exc
    try:
        placement = msgspec.convert(raw, Placement, strict=True)
    except msgspec.ValidationError as exc:
        raise PlacementError(f"{source}: {exc}") from exc
    return check(placement, source)


def load_placement(path: str | Path = FIG2) -> Placement:
    """Read and check a placement file (TOML)."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise PlacementError(f"{path}: {exc}") from exc
    return placement_from_dict(raw, str(path))
