"""A certificate authority, a certificate per host and a password per bus user, written where
the services and the router find them (:class:`Secrets`; ``tandem certs DIR``).

    DIR/ca.pem  DIR/ca.key                 the CA (its key only to issue more later)
    DIR/hosts/<host>.pem  <host>.key       a host's certificate (server and client), its key
    DIR/users/<user>.password              a bus user's password (one per service, ...)
    DIR/router/passwords                   the router's user:password dictionary

Keys are ECDSA P-256, made with ``cryptography``; the folder is 0700 and every secret 0600.
Nothing here is ever committed: ``tandem up --secure`` makes a fresh set per run in a
temporary folder, a multi-host deployment makes one with this command and copies each host
its part.
"""

from __future__ import annotations

import datetime as dt
import ipaddress
import os
import secrets
from collections.abc import Iterable
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from common.keys import Keys, grants
from common.security.layout import Secrets

LOCALHOST = ("localhost", "127.0.0.1", "::1")
"""The names the single-host certificate answers to."""
CA_DAYS = 3650
HOST_DAYS = 825


def _name(common_name: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, common_name)])


def _san(names: Iterable[str]) -> x509.SubjectAlternativeName:
    entries: list[x509.GeneralName] = []
    for name in names:
        try:
            entries.append(x509.IPAddress(ipaddress.ip_address(name)))
        except ValueError:
            entries.append(x509.DNSName(name))
    return x509.SubjectAlternativeName(entries)


def make_ca(common_name: str = "tandem CA") -> tuple[ec.EllipticCurvePrivateKey, x509.Certificate]:
    """A self-signed CA that may sign host certificates only (path length 0)."""
    key = ec.generate_private_key(ec.SECP256R1())
    now = dt.datetime.now(dt.UTC)
    cert = (
        x509.CertificateBuilder()
        .subject_name(_name(common_name))
        .issuer_name(_name(common_name))
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - dt.timedelta(minutes=5))
        .not_valid_after(now + dt.timedelta(days=CA_DAYS))
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(
            x509.KeyUsage(
                digital_signature=True,
                content_commitment=False,
                key_encipherment=False,
                data_encipherment=False,
                key_agreement=False,
                key_cert_sign=True,
                crl_sign=True,
                encipher_only=False,
                decipher_only=False,
            ),
            critical=True,
        )
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), False)
        .sign(key, hashes.SHA256())
    )
    return key, cert


def issue_host(
    ca_key: ec.EllipticCurvePrivateKey, ca: x509.Certificate, host: str, names: Iterable[str]
) -> tuple[ec.EllipticCurvePrivateKey, x509.Certificate]:
    """A certificate for ``host`` (its common name, which the router's access control may
    match) valid for TLS server and client, answering to ``names`` (DNS names or IPs)."""
    key = ec.generate_private_key(ec.SECP256R1())
    now = dt.datetime.now(dt.UTC)
    cert = (
        x509.CertificateBuilder()
        .subject_name(_name(host))
        .issuer_name(ca.subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - dt.timedelta(minutes=5))
        .not_valid_after(now + dt.timedelta(days=HOST_DAYS))
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(_san(names), critical=False)
        .add_extension(
            x509.ExtendedKeyUsage(
                [ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]
            ),
            critical=False,
        )
        .add_extension(
            x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), False
        )
        .sign(ca_key, hashes.SHA256())
    )
    return key, cert


def write_file(path: Path, data: bytes, *, secret: bool) -> None:
    """Write ``path`` (0600 if ``secret``, else 0644) in 0700 folders."""
    path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600 if secret else 0o644)
    with os.fdopen(fd, "wb") as f:
        f.write(data)


def _pem_key(key: ec.EllipticCurvePrivateKey) -> bytes:
    return key.private_bytes(
        serialization.Encoding.PEM,
        serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption(),
    )


def _pem_cert(cert: x509.Certificate) -> bytes:
    return cert.public_bytes(serialization.Encoding.PEM)


def generate(
    folder: Path,
    hosts: dict[str, tuple[str, ...]] | None = None,
    users: Iterable[str] | None = None,
) -> Secrets:
    """A fresh CA, a certificate per host (name → the names it answers to; default
    ``localhost``) and a password per user (default: every user of :func:`common.keys.grants`)
    in ``folder``, which must not hold a CA yet."""
    out = Secrets(Path(folder).resolve())
    if out.ca.exists():
        raise FileExistsError(f"{out.ca} exists: refusing to replace a CA (use a new folder)")
    out.root.mkdir(mode=0o700, parents=True, exist_ok=True)
    os.chmod(out.root, 0o700)
    ca_key, ca = make_ca()
    write_file(out.ca, _pem_cert(ca), secret=False)
    write_file(out.ca_key, _pem_key(ca_key), secret=True)
    for host, names in (hosts or {"localhost": LOCALHOST}).items():
        key, cert = issue_host(ca_key, ca, host, names or (host,))
        write_file(out.host_cert(host), _pem_cert(cert), secret=False)
        write_file(out.host_key(host), _pem_key(key), secret=True)
    lines = []
    for user in users if users is not None else grants(Keys()):
        password = secrets.token_urlsafe(24)
        write_file(out.password_file(user), (password + "\n").encode(), secret=True)
        lines.append(f"{user}:{password}\n")
    write_file(out.dictionary, "".join(lines).encode(), secret=True)
    return out
