"""The secrets a placement needs (:mod:`common.placement`): per host, the certificate its
services present (``<host>``) and its router's (``router.<host>``, answering to the host's
addresses: IP SANs); ``localhost`` for the operator's launcher and CLI; a password per
service, the launcher, the operator and each router (:func:`common.security.acl.router_user`).

``tandem certs DIR --placement FILE`` makes them for real hosts (each host's ``address``),
and beside them ``DIR/per-host/<host>``, what that host gets (:func:`split_by_host`);
``tandem up --placement`` makes them for its namespaces (their link addresses).
"""

from __future__ import annotations

import shutil
from collections.abc import Callable, Iterable
from pathlib import Path

from common.keys import LAUNCHER, OPERATOR, Keys, grants
from common.placement import Placement
from common.security.acl import router_user
from common.security.certs import LOCALHOST, generate, write_file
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


PER_HOST = "per-host"
"""The sub-folder of a placement's secrets that holds each host's share."""


def split_by_host(secrets: Secrets, placement: Placement) -> dict[str, Secrets]:
    """Per host, a secrets folder ``DIR/per-host/<host>`` with what its processes use and
    nothing else, so a host that is taken gives away its own credentials only:

    - the CA's certificate, never its key (no host issues certificates);
    - the certificates and keys of the host's services (``<host>``), its router
      (``router.<host>``) and its launcher (``localhost``, :data:`OPERATOR_HOST`);
    - the passwords of its services, its launcher and its router;
    - its router's password dictionary: the users that log in to it — its services, its
      launcher, the routers it links with (uplinks either way; those are also the only
      relays its access control trusts, :func:`common.router.relays`) and, on the operator's
      host, the operator;
    - on the operator's host, the operator's password (and the CLI config, written by
      ``tandem certs`` beside it).
    """
    full = secrets.logins()
    shares: dict[str, Secrets] = {}
    for name, host in placement.hosts.items():
        share = Secrets(secrets.root / PER_HOST / name)
        if share.root.exists():
            shutil.rmtree(share.root)
        share.root.mkdir(mode=0o700, parents=True)
        linked = {
            *host.uplinks,
            *(h for h, other in placement.hosts.items() if name in other.uplinks),
        }
        operator = [OPERATOR] if name == placement.operator else []
        own = [*host.services, LAUNCHER, *operator]
        _copy(secrets.ca, share.ca)
        for cert in (name, router_user(name), OPERATOR_HOST):
            _copy(secrets.host_cert(cert), share.host_cert(cert))
            _copy(secrets.host_key(cert), share.host_key(cert))
        for user in (*own, router_user(name)):
            _copy(secrets.password_file(user), share.password_file(user))
        logins = [*own, *(router_user(h) for h in sorted(linked))]
        text = "".join(f"{u}:{full[u]}\n" for u in logins)
        write_file(share.dictionary, text.encode(), secret=True)
        shares[name] = share
    return shares


def _copy(src: Path, dst: Path) -> None:
    """Copy with its mode (0600 for what is secret), into 0700 folders."""
    dst.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    shutil.copy2(src, dst)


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
    secrets: Secrets,
    placement: Placement,
    addresses: Callable[[str], list[str]],
    hosts: Iterable[str] | None = None,
) -> None:
    """ValueError naming the first router of ``hosts`` (default: every host) whose
    certificate misses one of its addresses."""
    for host in placement.hosts if hosts is None else hosts:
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
