"""The zenoh settings of a secure router and of a secure client, and the rule that a link
off the host is never plain.

A secure router listens on ``tls/`` endpoints only, with its host's certificate, asks every
client for a certificate from the same CA (mutual TLS), a user name and password from its
dictionary, and applies the access control generated from :func:`common.keys.grants`. A
secure client presents its host's certificate and its user's password.
"""

from __future__ import annotations

import ipaddress
import json
import os
from pathlib import Path
from typing import Any

import zenoh

from common.keys import OPERATOR, Keys
from common.security.acl import access_control
from common.security.layout import Secrets

INSECURE_ENV = "TANDEM_INSECURE"
"""Set to 1 to allow plain links off the host (a trusted, isolated network only)."""


class InsecureLink(RuntimeError):
    """A plain (unauthenticated, unencrypted) link off the host was asked for."""


def endpoint_host(endpoint: str) -> str:
    """``tcp/10.0.0.2:7447`` → ``10.0.0.2``; ``tls/[::1]:7447`` → ``::1``."""
    address = endpoint.split("/", 1)[-1].split("#", 1)[0].split("?", 1)[0]
    host = address.rsplit(":", 1)[0]
    return host.strip("[]")


def is_loopback(endpoint: str) -> bool:
    host = endpoint_host(endpoint)
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def check_plain(endpoints: tuple[str, ...] | list[str], secure: bool) -> None:
    """Refuse a plain link off the host: without security, every endpoint must be loopback
    (unless :data:`INSECURE_ENV` is 1); with it, every endpoint must be ``tls/``."""
    for e in endpoints:
        if secure and not e.startswith("tls/"):
            raise InsecureLink(f"{e}: a secure deployment links over tls/ endpoints only")
        if not secure and not is_loopback(e) and os.environ.get(INSECURE_ENV) != "1":
            raise InsecureLink(
                f"{e} is off this host: give TANDEM_SECRETS (a folder made by `tandem certs`) "
                f"or, on an isolated trusted network only, {INSECURE_ENV}=1"
            )


def _insert(conf: zenoh.Config, settings: dict[str, Any]) -> zenoh.Config:
    for path, value in settings.items():
        conf.insert_json5(path, json.dumps(value))
    return conf


def client_settings(secrets: Secrets, host: str, user: str) -> dict[str, Any]:
    """Mutual TLS with the host's certificate, and the user's password."""
    return {
        "transport/link/tls": {
            "root_ca_certificate": str(secrets.ca),
            "connect_certificate": str(secrets.host_cert(host)),
            "connect_private_key": str(secrets.host_key(host)),
            "enable_mtls": True,
        },
        "transport/auth/usrpwd": {"user": user, "password": secrets.password(user)},
    }


def router_settings(
    secrets: Secrets, host: str, keys: Keys, relays: tuple[str, ...] = (), user: str | None = None
) -> dict[str, Any]:
    """TLS listening with the host's certificate, client certificates required, the password
    dictionary, and the access control for ``keys``' root; ``relays``: the users of the other
    routers it links with (:func:`common.security.acl.relay_rule`). With ``user`` it also
    connects to other routers, with the host's certificate and that user's password."""
    tls = {
        "root_ca_certificate": str(secrets.ca),
        "listen_certificate": str(secrets.host_cert(host)),
        "listen_private_key": str(secrets.host_key(host)),
        "enable_mtls": True,
    }
    auth: dict[str, Any] = {"dictionary_file": str(secrets.dictionary)}
    if user is not None:
        tls |= {
            "connect_certificate": str(secrets.host_cert(host)),
            "connect_private_key": str(secrets.host_key(host)),
        }
        auth |= {"user": user, "password": secrets.password(user)}
    return {
        "transport/link/tls": tls,
        "transport/auth/usrpwd": auth,
        "access_control": access_control(keys, relays=relays),
    }


def secure_client(conf: zenoh.Config, secrets: Secrets, host: str, user: str) -> zenoh.Config:
    return _insert(conf, client_settings(secrets, host, user))


def secure_router(
    conf: zenoh.Config,
    secrets: Secrets,
    host: str,
    keys: Keys,
    relays: tuple[str, ...] = (),
    user: str | None = None,
) -> zenoh.Config:
    return _insert(conf, router_settings(secrets, host, keys, relays, user))


def write_cli_config(
    secrets: Secrets, endpoint: str, host: str = "localhost", user: str = OPERATOR
) -> Path:
    """A zenoh config file for the zenoh CLI as ``user`` (0600, it holds the password):
    ``zenoh --config FILE put -k …``."""
    settings = {"mode": "client", "connect": {"endpoints": [endpoint]}}
    tls, auth = client_settings(secrets, host, user).values()
    settings["transport"] = {"link": {"tls": tls}, "auth": {"usrpwd": auth}}
    settings["scouting"] = {"multicast": {"enabled": False}}
    path = secrets.root / f"{user}.json5"
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as f:
        json.dump(settings, f, indent=2)
    return path
