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


def router_child(placement: Placement, network: Addressing, host: str) -> Child:
    """``host``'s router: listening on each of its addresses and 127.0.0.1, linked to its
    uplinks' routers."""
    port = placement.port
    listen = [f"tls/{a}:{port}" for a in (*network.own(host), "127.0.0.1")]
    connect = [f"tls/{network.address(up, host)}:{port}" for up in placement.hosts[host].uplinks]
    argv = [sys.executable, "-m", "common.router", "--host", router_user(host)]
    argv += [a for e in listen for a in ("--listen", e)]
    argv += [a for e in connect for a in ("--connect", e)]
    return Child(router_user(host), [*network.exec(host), *argv])


def place(services: list[Child], placement: Placement, network: netns.Network) -> list[Child]:
    """Every host's router, then ``services`` moved onto their hosts (in their order)."""
    routers = [router_child(placement, network, host) for host in placement.hosts]
    for child in services:
        host = placement.host_of(child.name)
        child.argv = [*network.exec(host), *child.argv]
        child.env = {
            "TANDEM_HOST": host,
            "TANDEM_ZENOH_CONNECT": f"tls/127.0.0.1:{placement.port}",
        }
    return [*routers, *services]
