"""The secrets a placement needs (:mod:`common.placement`): per host, the certificate its
services present (``<host>``) and its router's (``router.<host>``, answering to the host's
addresses: IP SANs); ``localhost`` for the operator's launcher and CLI; a password per
service, the launcher, the operator and each router (:func:`common.security.acl.router_user`).

``tandem certs DIR --placement FILE`` makes them for real hosts (each host's ``address``);
``tandem up --placement`` for its namespaces (their link addresses).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from common.keys import Keys, grants
from common.placement import Placement
from common.security.acl import router_user
from common.security.certs import LOCALHOST, generate
from common.security.layout import Secrets

OPERATOR_HOST = "localhost"
"""The certificate the operator's launcher session and CLI present."""


def certificate_names(
    placement: Placement, addresses: Callable[[str], list[str]], operator: list[str]
) -> dict[str, tuple[str, ...]]:
    """Certificate name → the names and IPs it answers to; ``addresses(host)``: where the
    other hosts reach ``host``'s router; ``operator``: the operator machine's addresses."""
    names = {host: LOCALHOST for host in placement.hosts}
    names |= {router_user(h): (*addresses(h), *LOCALHOST) for h in placement.hosts}
    names[OPERATOR_HOST] = (*operator, *LOCALHOST)
    return names


def users(placement: Placement) -> list[str]:
    """Every bus user of the placement: each of :func:`common.keys.grants`, and the routers."""
    return [*grants(Keys()), *(router_user(h) for h in placement.hosts)]


def generate_for(
    folder: Path,
    placement: Placement,
    addresses: Callable[[str], list[str]],
    operator: list[str] | None = None,
) -> Secrets:
    """A fresh secrets folder for ``placement`` (:func:`common.security.certs.generate`)."""
    names = certificate_names(placement, addresses, operator or [])
    return generate(folder, names, users(placement))


def unanswered(secrets: Secrets, name: str, addresses: list[str]) -> list[str]:
    """The ``addresses`` the certificate ``name`` of ``secrets`` does not answer to (all of
    them if it has no such certificate)."""
    from cryptography import x509

    try:
        cert = x509.load_pem_x509_certificate(secrets.host_cert(name).read_bytes())
    except FileNotFoundError:
        return list(addresses)
    san = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    names = {str(ip) for ip in san.get_values_for_type(x509.IPAddress)}
    names |= set(san.get_values_for_type(x509.DNSName))
    return [a for a in addresses if a not in names]


def check_secrets(
    secrets: Secrets, placement: Placement, addresses: Callable[[str], list[str]]
) -> None:
    """ValueError naming the first router whose certificate misses one of its addresses."""
    for host in placement.hosts:
        missing = unanswered(secrets, router_user(host), addresses(host))
        if missing:
            raise ValueError(
                f"{secrets.root}: {router_user(host)}'s certificate does not answer to"
                f" {', '.join(missing)}"
            )


def real_addresses(placement: Placement, source: str = "placement") -> Callable[[str], list[str]]:
    """Each host's ``address`` from the file; ValueError naming a host without one."""
    missing = [h for h, host in placement.hosts.items() if not host.address]
    if missing:
        raise ValueError(f"{source}: hosts.{missing[0]}.address: real hosts need an address")
    return lambda host: [str(placement.hosts[host].address)]
