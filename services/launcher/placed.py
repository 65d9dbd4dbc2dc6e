"""``tandem up --placement FILE``: the run's processes on the hosts of a placement
(:mod:`common.placement`), each host a network namespace of this machine
(:mod:`services.launcher.netns`).

Each host gets a router, listening on its addresses (one per link) and on its own
127.0.0.1, linked to its uplinks' routers; the host's services run inside its namespace
(``ip netns exec``) and connect to that router on 127.0.0.1, presenting the host's
certificate (``TANDEM_HOST``). Security is always on: without ``--secrets`` a fresh CA
issues each host's router a certificate for its addresses (IP SANs) and a password
(``router.<host>``: :func:`common.security.acl.router_user`), and each host the
certificate its services present. The launcher stays in the root namespace, the
operator's machine, linked to the operator host's router.

A link with a delay (``[[link]] delay_ms``, namespaces only) gets a relay
(:mod:`services.launcher.link_relay`) in the upstream host's namespace, on the upstream's
address of that link at :func:`relay_port`: the downstream router connects to the relay,
the relay to the upstream router (the upstream's certificate still names the address the
downstream dials, so TLS checks it as before).
"""

from __future__ import annotations

import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

from common.placement import Placement
from common.security.acl import router_user
from common.security.layout import Secrets
from common.security.placed import generate_for
from services.launcher import netns
from services.launcher.children import Child


class Addressing(Protocol):
    """Where a placement's hosts are: namespaces here (:class:`netns.Network`) or real
    machines (:class:`RealHosts`)."""

    def exec(self, host: str) -> list[str]:
        """The command prefix that runs a process on ``host`` (from the launcher's)."""
        ...

    def own(self, host: str) -> list[str]:
        """Every address of ``host``'s router."""
        ...

    def address(self, host: str, peer: str) -> str:
        """The address ``peer`` reaches ``host``'s router at."""
        ...


@dataclass(frozen=True)
class RealHosts:
    """The hosts of a placement as real machines: each at its ``address``, and the launcher
    on the host it runs (``tandem up --placement FILE --on HOST``)."""

    placement: Placement

    def exec(self, host: str) -> list[str]:
        return []

    def own(self, host: str) -> list[str]:
        address = self.placement.hosts[host].address
        if not address:
            raise ValueError(f"hosts.{host}.address: real hosts need an address")
        return [address]

    def address(self, host: str, peer: str) -> str:
        return self.own(host)[0]


def on_host(children: list[Child], host: str) -> list[Child]:
    """The processes of ``host`` only: its router and its services."""
    return [c for c in children if c.name == router_user(host) or c.env.get("TANDEM_HOST") == host]


def open_network(placement: Placement, say: Callable[[str], None]) -> netns.Network:
    """Stale namespaces of crashed runs removed, then this run's made."""
    why = netns.usable()
    if why:
        raise netns.NetnsUnavailable(f"--placement: {why}")
    netns.clean_stale(say)
    return netns.create(placement)


def fresh_secrets(placement: Placement, network: netns.Network) -> Secrets:
    """The placement's secrets (:mod:`common.security.placed`) for the namespaces'
    addresses, in a new temporary folder."""
    folder = Path(tempfile.mkdtemp(prefix="tandem-secrets-"))
    operator = [network.address(netns.OPERATOR, placement.operator)]
    return generate_for(folder, placement, network.own, operator)


def operator_endpoint(placement: Placement, network: Addressing) -> str:
    """The operator host's router as the root namespace reaches it."""
    address = network.address(placement.operator, netns.OPERATOR)
    return f"tls/{address}:{placement.port}"


def relay_port(port: int) -> int:
    """The port of a delayed link's relay, beside the routers' ``port``."""
    return port + 1 if port < 65535 else port - 1


def relay_name(host: str, up: str) -> str:
    """The relay's process name on the link from ``host`` to its uplink ``up``."""
    return f"relay.{host}-{up}"


def _delayed(placement: Placement, network: Addressing, host: str, up: str) -> bool:
    cond = placement.conditions(host, up)
    return isinstance(network, netns.Network) and cond is not None and cond.delay_ms > 0.0


def relay_children(placement: Placement, network: netns.Network) -> list[Child]:
    """One relay per delayed link, in the upstream host's namespace (seeded by link index)."""
    relays = []
    for index, (host, up) in enumerate(placement.links()):
        cond = placement.conditions(host, up)
        if cond is None or cond.delay_ms <= 0.0:
            continue
        address = network.address(up, host)
        argv = [sys.executable, "-m", "services.launcher.link_relay"]
        argv += ["--listen", f"{address}:{relay_port(placement.port)}"]
        argv += ["--upstream", f"{address}:{placement.port}"]
        argv += ["--delay-ms", f"{cond.delay_ms:g}", "--jitter-ms", f"{cond.jitter_ms:g}"]
        argv += ["--seed", str(index)]
        relays.append(Child(relay_name(host, up), [*network.exec(up), *argv]))
    return relays


def router_child(placement: Placement, network: Addressing, host: str) -> Child:
    """``host``'s router: listening on each of its addresses and 127.0.0.1, linked to its
    uplinks' routers (through the link's relay if the link has a delay)."""
    port = placement.port
    listen = [f"tls/{a}:{port}" for a in (*network.own(host), "127.0.0.1")]
    connect = [
        f"tls/{network.address(up, host)}:"
        f"{relay_port(port) if _delayed(placement, network, host, up) else port}"
        for up in placement.hosts[host].uplinks
    ]
    argv = [sys.executable, "-m", "common.router", "--host", router_user(host)]
    argv += [a for e in listen for a in ("--listen", e)]
    argv += [a for e in connect for a in ("--connect", e)]
    return Child(router_user(host), [*network.exec(host), *argv])


def place(services: list[Child], placement: Placement, network: netns.Network) -> list[Child]:
    """Every delayed link's relay, every host's router, then ``services`` moved onto their
    hosts (in their order)."""
    routers = relay_children(placement, network) if isinstance(network, netns.Network) else []
    routers += [router_child(placement, network, host) for host in placement.hosts]
    for child in services:
        host = placement.host_of(child.name)
        child.argv = [*network.exec(host), *child.argv]
        child.env = {
            "TANDEM_HOST": host,
            "TANDEM_ZENOH_CONNECT": f"tls/127.0.0.1:{placement.port}",
        }
    return [*routers, *services]
