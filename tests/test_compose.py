"""docker-compose.yml is the placement ``placements/compose.toml``, and that placement is the
paper's Fig. 2 with each router's container name as its host's address: read from the files,
without Docker (``tests/test_docker.py`` runs the deployment and checks the networks)."""

from __future__ import annotations

from pathlib import Path

import pytest

from common.placement import COMPOSE, FIG2, Placement, load_placement
from tests.conftest import ROOT


def router_service(host: str) -> str:
    """The compose service (and DNS name) of ``host``'s router."""
    return f"router-{host}"


def compose_service(service: str) -> str:
    """The compose service of a bus service (``robot_agent.1`` → ``robot_agent_1``)."""
    return service.replace(".", "_")


def expected_networks(placement: Placement) -> dict[str, set[str]]:
    """Compose service → its networks: a service on its host's only; a router on its host's
    and on each of its uplinks' (the only containers on more than one)."""
    networks = {
        router_service(name): {name, *host.uplinks} for name, host in placement.hosts.items()
    }
    for name, host in placement.hosts.items():
        networks |= {compose_service(s): {name} for s in host.services}
    return networks


def _compose_file() -> dict:
    yaml = pytest.importorskip("yaml")
    return yaml.safe_load((ROOT / "docker-compose.yml").read_text())


def test_the_compose_placement_is_fig2_with_each_routers_container_as_its_address() -> None:
    compose, fig2 = load_placement(COMPOSE), load_placement(FIG2)
    assert {h: host.address for h, host in compose.hosts.items()} == {
        h: router_service(h) for h in fig2.hosts
    }
    for name, host in compose.hosts.items():
        assert (host.services, host.uplinks) == (
            fig2.hosts[name].services,
            fig2.hosts[name].uplinks,
        )
    assert (compose.port, compose.operator, compose.link) == (fig2.port, fig2.operator, fig2.link)


def test_docker_compose_puts_each_container_on_the_placements_networks() -> None:
    placement, services = load_placement(COMPOSE), _compose_file()["services"]
    assert set(_compose_file()["networks"]) == set(placement.hosts)
    assert {s: set(spec["networks"]) for s, spec in services.items()} == expected_networks(
        placement
    )


def test_each_container_mounts_its_hosts_share_of_the_secrets_only() -> None:
    """``secrets/per-host/<host>`` (``tandem certs --placement``): no container holds the
    CA's key or another host's credentials."""
    placement, services = load_placement(COMPOSE), _compose_file()["services"]
    host_of = {router_service(h): h for h in placement.hosts}
    host_of |= {compose_service(s): h for h, host in placement.hosts.items() for s in host.services}
    for name, spec in services.items():
        mounts = [v for v in spec["volumes"] if v.endswith(":/run/tandem-secrets:ro")]
        want = f"${{TANDEM_SECRETS_DIR:-./secrets}}/per-host/{host_of[name]}:/run/tandem-secrets:ro"
        assert mounts == [want], (name, mounts)


def test_each_service_connects_to_its_own_hosts_router_with_its_hosts_certificate() -> None:
    placement, services = load_placement(COMPOSE), _compose_file()["services"]
    for name, host in placement.hosts.items():
        for service in host.services:
            env = services[compose_service(service)]["environment"]
            assert env["TANDEM_HOST"] == name, service
            assert env["TANDEM_ZENOH_CONNECT"] == f"tls/{host.address}:{placement.port}", service


def test_each_router_links_to_its_uplinks_routers_as_router_host() -> None:
    placement, services = load_placement(COMPOSE), _compose_file()["services"]
    for name, host in placement.hosts.items():
        spec = services[router_service(name)]
        argv = spec["command"]
        connect = [argv[i + 1] for i, a in enumerate(argv) if a == "--connect"]
        ups = [placement.hosts[up].address for up in host.uplinks]
        assert connect == [f"tls/{a}:{placement.port}" for a in ups], name
        assert spec["environment"]["TANDEM_HOST"] == f"router.{name}"
    central = services[router_service(placement.operator)]
    assert central["ports"] == [f"127.0.0.1:{placement.port}:{placement.port}"]
    published = [s for s, spec in services.items() if "7447" in str(spec.get("ports", ""))]
    assert published == [router_service(placement.operator)]


def test_certs_for_compose_answer_to_the_routers_containers_and_the_operators_loopback(
    tmp_path: Path,
) -> None:
    """``tandem certs DIR --placement placements/compose.toml --endpoint tls/127.0.0.1:7447``
    (docs/docker.md): each router's certificate answers to its container name, the central
    one to 127.0.0.1 too (where the host's CLI reaches it), and the CLI config dials that."""
    from common.security.command import main
    from common.security.layout import Secrets
    from common.security.placed import unanswered

    argv = [str(tmp_path / "s"), "--placement", str(COMPOSE), "--endpoint", "tls/127.0.0.1:7447"]
    assert main(argv) == 0
    secrets = Secrets(tmp_path / "s")
    for name in ("central", "robot1", "robot2", "world"):
        assert unanswered(secrets, f"router.{name}", [router_service(name)]) == []
        assert secrets.host_cert(name).exists() and secrets.password(f"router.{name}")
    assert unanswered(secrets, "router.central", ["127.0.0.1"]) == []
    assert "tls/127.0.0.1:7447" in (secrets.root / "operator.json5").read_text()
