"""The placement file (:mod:`common.placement`): the paper's Fig. 2 as shipped, and a bad
file refused with the field at fault named."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from common.keys import SERVICES
from common.placement import FIG2, PlacementError, load_placement, placement_from_dict


def _fig2() -> dict:
    return {
        "hosts": {
            "central": {"services": ["central_mpc", "planner", "recorder"]},
            "robot1": {"services": ["robot_agent.1"], "uplinks": ["central"]},
            "robot2": {"services": ["robot_agent.2"], "uplinks": ["central"]},
            "world": {"services": ["simulator"], "uplinks": ["robot1", "robot2"]},
        }
    }


def test_fig2_puts_the_central_modules_on_the_pc_and_each_agent_on_its_robot() -> None:
    p = load_placement(FIG2)
    assert {s: p.host_of(s) for s in SERVICES} == {
        "planner": "central",
        "central_mpc": "central",
        "recorder": "central",
        "robot_agent.1": "robot1",
        "robot_agent.2": "robot2",
        "simulator": "world",
    }
    assert p.links() == [
        ("robot1", "central"),
        ("robot2", "central"),
        ("world", "robot1"),
        ("world", "robot2"),
    ]
    assert p.operator == "central" and p.port == 7447


def test_a_dict_like_fig2_is_the_shipped_file() -> None:
    assert placement_from_dict(_fig2()) == load_placement(FIG2)


@pytest.mark.parametrize(
    ("change", "names"),
    [
        (lambda d: d["hosts"]["central"].update(services=["central_mpc", "planer"]), "planer"),
        (lambda d: d["hosts"]["world"].update(services=[]), "simulator"),
        (lambda d: d["hosts"]["robot1"].update(services=["robot_agent.1", "planner"]), "planner"),
        (lambda d: d["hosts"]["world"].update(uplinks=["moon"]), "hosts.world.uplinks"),
        (
            lambda d: (d["hosts"]["robot2"].pop("uplinks"), d["hosts"]["world"].pop("uplinks")),
            "hosts.robot2.uplinks: no link reaches the operator",
        ),
        (lambda d: d["hosts"]["robot2"].update(uplink=["central"]), "uplink"),
        (lambda d: d["hosts"]["robot2"].update(uplinks="central"), "hosts.robot2.uplinks"),
        (lambda d: d.update(port="7447"), "port"),
        (lambda d: d.update(port=0), "port"),
        (lambda d: d.update(operator="laptop"), "operator"),
        (lambda d: d["hosts"].update(Robot_3={"services": []}), "hosts.Robot_3"),
        (lambda d: d.update(link=[{"between": ["robot1", "robot2"]}]), "link[0].between"),
        (lambda d: d.update(link=[{"between": ["world", "robot1"], "loss": 1.0}]), "link[0].loss"),
        (
            lambda d: d.update(link=[{"between": ["central", "robot1"], "rate_kbit": 0}]),
            "link[0].rate_kbit",
        ),
        (
            lambda d: d.update(link=[{"between": ["central", "robot1"], "delay_ms": -1.0}]),
            "link[0].delay_ms",
        ),
        (
            lambda d: d.update(link=[{"between": ["central", "robot1"], "delay_ms": 1e6}]),
            "link[0].delay_ms",
        ),
        (
            lambda d: d.update(
                link=[{"between": ["central", "robot1"], "delay_ms": 2.0, "jitter_ms": 3.0}]
            ),
            "link[0].jitter_ms",
        ),
        (
            lambda d: d.update(link=[{"between": ["central", "robot1"], "delay_ms": "5"}]),
            "link[0].delay_ms",
        ),
    ],
)
def test_a_bad_placement_is_refused_naming_the_field(change, names: str) -> None:
    raw = _fig2()
    change(raw)
    with pytest.raises(PlacementError, match=re.escape(names)):
        placement_from_dict(raw, "bad.toml")


def test_an_unreadable_file_names_the_file(tmp_path: Path) -> None:
    bad = tmp_path / "p.toml"
    bad.write_text("hosts = [")
    with pytest.raises(PlacementError, match=r"p\.toml"):
        load_placement(bad)
    with pytest.raises(PlacementError, match=r"missing\.toml"):
        load_placement(tmp_path / "missing.toml")


def _real_hosts(tmp_path: Path) -> Path:
    """Fig. 2 with an address per host, as on real machines."""
    text = FIG2.read_text()
    for i, host in enumerate(("central", "robot1", "robot2", "world"), start=10):
        text = text.replace(f"[hosts.{host}]\n", f'[hosts.{host}]\naddress = "192.0.2.{i}"\n')
    path = tmp_path / "real.toml"
    path.write_text(text)
    return path


def test_certs_for_real_hosts_answer_to_each_routers_address(tmp_path: Path) -> None:
    """``tandem certs DIR --placement FILE``: each router's certificate names its host's
    address (an IP SAN), each router has a password, the operator's CLI reaches central."""
    from cryptography import x509

    from common.security.command import main
    from common.security.layout import Secrets

    assert main([str(tmp_path / "s"), "--placement", str(_real_hosts(tmp_path))]) == 0
    secrets = Secrets(tmp_path / "s")
    cert = x509.load_pem_x509_certificate(secrets.host_cert("router.robot1").read_bytes())
    san = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert "192.0.2.11" in {str(ip) for ip in san.get_values_for_type(x509.IPAddress)}
    for host in ("central", "robot1", "robot2", "world"):
        assert secrets.password(f"router.{host}")
        assert secrets.host_cert(host).exists()
    assert "tls/192.0.2.10:7447" in (secrets.root / "operator.json5").read_text()


def test_each_real_host_gets_its_own_share_of_the_secrets_and_not_the_cas_key(
    tmp_path: Path,
) -> None:
    """``DIR/per-host/<host>``: robot 1's share holds the CA's certificate but not its key,
    its own certificates, keys and passwords only, and a router dictionary of the users that
    log in to its router (its agent, its launcher, the routers it links with: central's
    and the world's); only the operator's host holds the operator's password and CLI."""
    from common.security.command import main
    from common.security.layout import Secrets
    from common.security.placed import PER_HOST

    assert main([str(tmp_path / "s"), "--placement", str(_real_hosts(tmp_path))]) == 0
    full = Secrets(tmp_path / "s")
    share = Secrets(full.root / PER_HOST / "robot1")
    assert share.ca.read_bytes() == full.ca.read_bytes() and not share.ca_key.exists()
    certs = sorted(p.name for p in (share.root / "hosts").iterdir())
    assert certs == sorted(f"{n}.{e}" for n in ("localhost", "robot1", "router.robot1")
                           for e in ("key", "pem"))  # fmt: skip
    users = sorted(p.name for p in (share.root / "users").iterdir())
    assert users == ["launcher.password", "robot_agent.1.password", "router.robot1.password"]
    logins = share.logins()
    assert sorted(logins) == ["launcher", "robot_agent.1", "router.central", "router.world"]
    assert all(logins[u] == full.logins()[u] for u in logins)
    assert not (share.root / "operator.json5").exists()
    central = Secrets(full.root / PER_HOST / "central")
    assert central.password("operator") == full.password("operator")
    cli = (central.root / "operator.json5").read_text()
    assert str(central.root) in cli and "tls/192.0.2.10:7447" in cli
    assert all((p.stat().st_mode & 0o077) == 0 for p in share.root.rglob("*.key"))


def test_certs_for_real_hosts_want_every_hosts_address(tmp_path: Path) -> None:
    from common.security.command import main

    with pytest.raises(SystemExit, match=r"hosts\.central\.address"):
        main([str(tmp_path / "s"), "--placement", str(FIG2)])


def test_up_on_one_real_host_runs_its_router_and_its_services_only(tmp_path: Path) -> None:
    """``tandem up --placement FILE --on robot1 --secrets DIR``: robot 1's router, on its
    address and 127.0.0.1, linked to central's; its agent on that router; no namespace,
    and no goal (the operator's host sends it)."""
    from common.security.command import main as certs
    from services.launcher.up import Deployment, build_parser

    real = _real_hosts(tmp_path)
    certs([str(tmp_path / "s"), "--placement", str(real)])
    argv = ["--placement", str(real), "--on", "robot1", "--secrets", str(tmp_path / "s")]
    args = build_parser().parse_args([*argv, "--out", str(tmp_path / "runs")])
    d = Deployment(args, args.scenario)
    assert [c.name for c in d.children] == ["router.robot1", "robot_agent.1"]
    router, agent = d.children
    assert router.argv[1:3] == ["-m", "common.router"]
    assert " --listen tls/192.0.2.11:7447 --listen tls/127.0.0.1:7447" in " ".join(router.argv)
    assert "--connect tls/192.0.2.10:7447" in " ".join(router.argv)
    assert agent.env == {"TANDEM_HOST": "robot1", "TANDEM_ZENOH_CONNECT": "tls/127.0.0.1:7447"}
    assert d.endpoint == "tls/127.0.0.1:7447" and d.goal is None


def test_up_on_a_real_host_refuses_secrets_made_for_other_addresses(tmp_path: Path) -> None:
    """A folder whose router certificate misses this host's address is refused at once,
    naming the router and the address, not later in a TLS handshake."""
    from common.security.certs import generate
    from services.launcher.up import Deployment, build_parser

    generate(tmp_path / "s")  # localhost only: no router certificates
    real = _real_hosts(tmp_path)
    argv = ["--placement", str(real), "--on", "robot1", "--secrets", str(tmp_path / "s")]
    args = build_parser().parse_args([*argv, "--out", str(tmp_path / "runs")])
    with pytest.raises(SystemExit, match=r"router\.robot1's certificate .* 192\.0\.2\.11"):
        Deployment(args, args.scenario)


def test_a_links_delay_and_jitter_load_from_the_file(tmp_path: Path) -> None:
    """``[[link]] delay_ms, jitter_ms``: typed floats on the link's conditions."""
    text = FIG2.read_text() + '\n[[link]]\nbetween = ["robot2", "central"]\ndelay_ms = 5\n'
    (tmp_path / "p.toml").write_text(text + "jitter_ms = 3.0\n")
    cond = load_placement(tmp_path / "p.toml").conditions("central", "robot2")
    assert cond is not None and (cond.delay_ms, cond.jitter_ms) == (5.0, 3.0)


@pytest.mark.parametrize(
    ("argv", "refused"),
    [
        (["--placement", str(FIG2), "--port", "7500"], "--port"),
        (["--placement", str(FIG2), "--endpoint", "tcp/127.0.0.1:7500"], "--endpoint"),
        (["--on", "robot1"], "--on"),
    ],
)
def test_up_refuses_an_option_the_placement_would_ignore(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], refused: str
) -> None:
    """The placement says where each host listens: ``--port`` or ``--endpoint`` beside it,
    or ``--on`` without one, is refused before anything starts, naming the option."""
    from services.launcher.up import main

    assert main([*argv, "--out", str(tmp_path / "runs")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"tandem up: {refused}:"), err
    assert not (tmp_path / "runs").exists()
