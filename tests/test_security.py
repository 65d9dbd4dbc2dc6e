"""Security on a real secure deployment (``tandem up --secrets``: mutual TLS, a password per
service, the access control generated from ``common/keys.py``), on 127.0.0.1.

An outsider without credentials cannot connect; the operator (the zenoh CLI) gets the
documented commands and read access, and nothing else: each forged command is refused and
the router logs it; an agent's credentials cannot publish the MPC's keys. The forged
``com_cmd`` is the one of issue #18 (sender ``central_mpc``, tick 10^12).
"""

from __future__ import annotations

import json
import re
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh

from common import config as cfg
from common import messages as m
from common.bus import Bus, BusConfig
from common.keys import OPERATOR, Keys, grants
from common.security.acl import access_control
from common.security.certs import generate
from common.security.layout import Secrets
from services.recorder.analysis import analyse
from tests.conftest import ZENOH_CLI, wait_for
from tests.deployment import Launched, assert_transport_ok, read_messages
from tests.test_behaviour_fixtures import assert_recorded_truth_matches_the_fixture

SERVICES = ("recorder", "planner", "central_mpc", "robot_agent.1", "robot_agent.2", "simulator")


class Secure(Launched):
    """``tandem up --no-goal --secrets DIR``, and an observer that records every sample."""

    def __init__(self, tmp: Path) -> None:
        super().__init__(tmp, ["--no-goal"], prefix="sec", secrets=generate(tmp / "secrets"))
        self.seen: list[tuple[str, bytes]] = []
        self._seen_lock = threading.Lock()

    def wait_up(self) -> None:
        bus = self.connect()
        self.keep(bus.keys.truth, m.Truth)
        self.keep(bus.keys.planner_path, m.Path)

        def record(sample: zenoh.Sample) -> None:
            with self._seen_lock:
                self.seen.append((str(sample.key_expr), sample.payload.to_bytes()))

        bus.subscribe_raw(bus.keys.everything, record)

        def all_up() -> bool:
            if self.proc.poll() is not None:
                raise AssertionError(self.log())
            alive = bus.alive(f"{self.root}/alive/**", timeout=0.5)
            return all(any(a.endswith(f"/{s}") for a in alive) for s in SERVICES)

        wait_for(all_up, timeout=90, interval=0.5, what="all services alive")
        wait_for(lambda: self.latest(self.key("sim/truth")) is not None, timeout=30, what="ticks")

    def arrived(self, key: str, marker: bytes) -> bool:
        with self._seen_lock:
            return any(k == key and marker in p for k, p in self.seen)

    def refusals(self, key: str, user: str = "") -> list[str]:
        """The router's refusal lines naming ``key`` (and ``user``, if given)."""
        return [
            line
            for line in self.log().splitlines()
            if line.startswith("[router")
            and "msg=refused" in line
            and f"key={key} " in line
            and f"user={user}" in line
        ]


@pytest.fixture(scope="module")
def secure(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Secure]:
    d = Secure(tmp_path_factory.mktemp("secure"))
    try:
        d.wait_up()
        yield d
    finally:
        d.close()


def forged_com_cmd(tick: int = 10**12) -> bytes:
    header = m.Header(stamp=0.0, tick=tick, sender="central_mpc", seq=0)
    msg = m.ComCmd(
        header=header, robot=1, com=[0.05, 0.0], com_vel=[0.0, 0.0], com_acc=[0.0, 0.0], yaw=0.0
    )
    return m.encode(msg)


def _open(config: zenoh.Config) -> zenoh.Session:
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("mode", '"client"')
    return zenoh.open(config)


def test_an_outsider_without_credentials_cannot_connect(secure: Secure) -> None:
    port = secure.endpoint.rsplit(":", 1)[1]
    secrets = secure.secrets
    assert secrets is not None
    attempts: dict[str, dict[str, object]] = {
        "plain tcp": {"connect/endpoints": [f"tcp/127.0.0.1:{port}"]},
        "tls, no client certificate": {
            "connect/endpoints": [secure.endpoint],
            "transport/link/tls/root_ca_certificate": str(secrets.ca),
        },
        "mutual tls, no password": {
            "connect/endpoints": [secure.endpoint],
            "transport/link/tls": {
                "root_ca_certificate": str(secrets.ca),
                "connect_certificate": str(secrets.host_cert("localhost")),
                "connect_private_key": str(secrets.host_key("localhost")),
                "enable_mtls": True,
            },
        },
    }
    attempts["mutual tls, wrong password"] = {
        **attempts["mutual tls, no password"],
        "transport/auth/usrpwd": {"user": "central_mpc", "password": "guess"},
    }
    for what, settings in attempts.items():
        config = zenoh.Config()
        for path, value in settings.items():
            config.insert_json5(path, json.dumps(value))
        with pytest.raises(zenoh.ZError):
            _open(config).close()
            pytest.fail(f"{what}: connected")
    # The plain CLI, as issue #18's outsider used it, fails too.
    result = subprocess.run(
        [ZENOH_CLI, "--mode", "client", "--connect", f"tcp/127.0.0.1:{port}", "put", "-k",
         secure.key("robot/1/com_cmd"), "-v", forged_com_cmd().decode()],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert result.returncode != 0
    assert not secure.arrived(secure.key("robot/1/com_cmd"), b"1000000000000")
    wait_for(
        lambda: len(re.findall(r"msg=refused act=connect", secure.log())) >= len(attempts),
        timeout=10,
        what="the router's log of the refused connections",
    )
    log = secure.log()
    for reason in ("tls: peer sent no certificates", "credentials: Invalid password"):
        assert f'reason="{reason}"' in log, reason


FORBIDDEN_FOR_THE_OPERATOR = (
    "robot/1/com_cmd",
    "robot/2/arm_cmd",
    "sim/truth",
    "sim/clock",
    "robot/1/state",
    "robot/2/footsteps",
    "mpc/plan",
    "planner/footsteps",
    "simulator/error",
    "recorder/params",
)


def test_the_operator_cannot_put_robot_commands_sim_or_service_keys(secure: Secure) -> None:
    marker = "1000000000000"
    for rel in FORBIDDEN_FOR_THE_OPERATOR:
        payload = forged_com_cmd().decode() if rel.endswith("com_cmd") else f'{{"t": {marker}}}'
        secure.zenoh("put", "-k", secure.key(rel), "-v", payload)
    for rel in FORBIDDEN_FOR_THE_OPERATOR:
        wait_for(
            lambda rel=rel: secure.refusals(secure.key(rel)), timeout=10, what=f"{rel} refused"
        )
        line = secure.refusals(secure.key(rel))[0]
        assert "user=operator" in line and "act=put" in line, line
    time.sleep(0.5)
    for rel in FORBIDDEN_FOR_THE_OPERATOR:
        assert not secure.arrived(secure.key(rel), marker.encode()), rel


def test_the_operators_documented_commands_and_reads_work(secure: Secure) -> None:
    out = secure.zenoh("get", "-s", secure.key("simulator/status"), "--decoder", "json")
    assert json.loads(out.stdout.strip().splitlines()[-1])["service"] == "simulator"
    secure.zenoh(
        "put", "-k", secure.key("central_mpc/params"), "-v", '{"name": "mpc.Q_d", "value": 0.002}'
    )

    def q_d() -> float:
        out = secure.zenoh("get", "-s", secure.key("central_mpc/params"), "--decoder", "json")
        return json.loads(out.stdout.strip().splitlines()[-1])["values"]["mpc"]["Q_d"]

    wait_for(lambda: q_d() == 0.002, timeout=15, interval=0.5, what="Q_d = 0.002")
    secure.zenoh("put", "-k", secure.key("cmd/sim/payload"), "-v", '{"mass": 0.7}')

    def payload() -> float:
        truth = secure.latest(secure.key("sim/truth"))
        return truth.payload if isinstance(truth, m.Truth) else -1.0

    wait_for(lambda: abs(payload() - 0.7) < 1e-9, timeout=30, what="payload 0.7 kg")
    secure.zenoh("put", "-k", secure.key("cmd/goal"), "-v", '{"x": 1.3, "y": 0.7, "yaw": 0.0}')
    wait_for(lambda: secure.latest(secure.key("planner/path")) is not None, 30, what="a path")
    secure.zenoh("put", "-k", secure.key("cmd/stop"), "-v", '{"reason": "test"}')
    secure.zenoh("put", "-k", secure.key("cmd/resume"), "-v", "{}")
    alive = secure.zenoh("liveliness", "get", "-k", secure.key("alive/**")).stdout
    assert all(f"alive/{s}" in alive for s in SERVICES), alive
    for rel in ("central_mpc/params", "cmd/sim/payload", "cmd/goal", "cmd/stop", "cmd/resume"):
        assert not secure.refusals(secure.key(rel)), rel


def test_an_agents_credentials_cannot_publish_the_mpcs_keys(secure: Secure) -> None:
    keys = Keys(secure.root)
    with Bus(secure.bus_config(user="robot_agent.1"), sender="robot_agent.1") as bus:
        bus.session.put(keys.com_cmd(1), forged_com_cmd())
        pub = bus.session.declare_publisher(keys.com_cmd(2))
        pub.put(forged_com_cmd())
        bus.session.put(keys.mpc_plan, b'{"t": 1000000000000}')
        for key in (keys.com_cmd(1), keys.com_cmd(2), keys.mpc_plan):
            wait_for(
                lambda key=key: secure.refusals(key, "robot_agent.1"), 10, what=f"{key} refused"
            )
    time.sleep(0.5)
    for key in (keys.com_cmd(1), keys.com_cmd(2), keys.mpc_plan):
        assert not secure.arrived(key, b"1000000000000"), key


def test_without_secrets_a_link_off_the_host_is_refused() -> None:
    from common.security.zenoh_config import InsecureLink

    with pytest.raises(InsecureLink):
        BusConfig(connect=("tcp/10.1.2.3:7447",)).zenoh_config("operator")
    with pytest.raises(InsecureLink):
        BusConfig(connect=("tcp/127.0.0.1:7447",), secrets=Path("/nonexistent")).zenoh_config()


def test_secrets_are_private(tmp_path: Path) -> None:
    secrets = generate(tmp_path / "s")
    assert Secrets(secrets.root).password("central_mpc")
    for path in (secrets.ca_key, secrets.host_key("localhost"), secrets.dictionary):
        assert path.stat().st_mode & 0o077 == 0, path
    assert secrets.root.stat().st_mode & 0o077 == 0


@pytest.mark.slow
@pytest.mark.timeout(1200)
def test_the_default_scenario_under_security_reaches_its_goal_with_the_same_truth(
    tmp_path: Path,
) -> None:
    """``tandem up --secure``-like (TLS + passwords + access control on loopback): the goal is
    reached, nothing is refused, and lockstep makes every tick's truth the plain run's (the
    fixture, which the deployment without security matches too: tests/test_end_to_end.py)."""
    run = Launched(
        tmp_path, ["--exit-on-goal", "--timeout", "900"], secrets=generate(tmp_path / "secrets")
    )
    status = run.wait(960)
    assert status == 0, run.log()[-4000:]
    assert_transport_ok(analyse(run.mcap()), cfg.load_scenario())
    assert "secure: mutual TLS, passwords, access control" in run.log()
    assert "msg=refused" not in run.log(), run.log()[-4000:]
    assert_recorded_truth_matches_the_fixture(
        read_messages(run.mcap(), run.key("sim/truth"), m.Truth)
    )


def test_the_docs_ownership_table_is_the_grants() -> None:
    """docs/architecture.md, "Security": each user's row lists exactly the keys it puts."""
    text = (Path(__file__).resolve().parent.parent / "docs" / "architecture.md").read_text()
    section = text.split("## Security", 1)[1].split("\n## ", 1)[0]
    rows = dict(re.findall(r"^\| `([a-z_.0-9]+)` \| (.+) \|$", section, re.M))
    for user, grant in grants(Keys("R")).items():
        assert user in rows, user
        assert set(re.findall(r"`([^`]+)`", rows[user])) == {k[2:] for k in grant.puts}, user


def test_the_access_control_denies_by_default_and_allows_each_put_to_its_owner() -> None:
    keys = Keys("R")
    acl = access_control(keys)
    assert acl["enabled"] and acl["default_permission"] == "deny"
    for user, grant in grants(keys).items():
        allowed = {
            k
            for r in acl["rules"]
            if r["id"].startswith(f"{user}:") and "put" in r["messages"] and "ingress" in r["flows"]
            for k in r["key_exprs"]
        }
        assert allowed == set(grant.puts), user
    owners = {
        key: [u for u, g in grants(keys).items() if key in g.puts and u != OPERATOR]
        for key in (keys.com_cmd(1), keys.arm_cmd(2), keys.clock, keys.mpc_plan)
    }
    assert owners == {
        keys.com_cmd(1): ["central_mpc"],
        keys.arm_cmd(2): ["robot_agent.2"],
        keys.clock: ["simulator"],
        keys.mpc_plan: ["central_mpc"],
    }


def test_the_refusal_log_skips_cache_evaluations_and_logs_attempts() -> None:
    """:class:`common.security.denials.DenialLog` on zenoh's own line formats."""
    import io

    from common.logs import Logger
    from common.security.denials import CACHE_BLOCK, DenialLog

    out = io.StringIO()
    log = DenialLog(Logger("router", stream=out))
    head = "2026-12-17T05:57:33Z TRACE rx-1 ThreadId(09) zenoh::net::routing::interceptor::acl: "
    who = "b074 on Interface(lo)+CertCommonName(localhost)+Username(operator)+Transport(Tls)+b074"
    log.line(head + "ACL (ingress): caching permissions for `R/robot/1/com_cmd` ...")
    for i in range(CACHE_BLOCK):
        verdict = "is unauthorized" if i % 2 else "is authorized"
        log.line(f"{head}{who} {verdict} to Put (ingress) on R/robot/1/com_cmd")
    assert log.refused == 0  # evaluations, not attempts
    log.line(
        f"{head}Using cached result: b074 is unauthorized to Put (ingress) on R/robot/1/com_cmd"
    )
    log.line(f"{head}{who} is unauthorized to Put (ingress) on R/sim/truth")
    log.line(f"{head}{who} is authorized to Put (ingress) on R/cmd/goal")
    assert log.refused == 2
    text = out.getvalue()
    assert "act=put key=R/robot/1/com_cmd user=operator" in text
    assert "act=put key=R/sim/truth user=operator" in text
    assert "cmd/goal" not in text


def test_tandem_up_secure_makes_fresh_secrets_and_passes_them_to_every_service(
    tmp_path: Path,
) -> None:
    from common.security import local
    from services.launcher.up import Deployment, build_parser

    args = build_parser().parse_args(["--secure", "--out", str(tmp_path)])
    deployment = Deployment(args, args.scenario)
    try:
        secrets = deployment.secrets
        assert secrets is not None and secrets.root.stat().st_mode & 0o077 == 0
        assert deployment.endpoint.startswith("tls/127.0.0.1:")
        assert deployment.env["TANDEM_SECRETS"] == str(secrets.root)
        for user in grants(Keys()):
            assert secrets.password(user)
    finally:
        local.discard(deployment.secrets)  # type: ignore[arg-type]
    plain = Deployment(build_parser().parse_args(["--out", str(tmp_path)]), args.scenario)
    assert plain.secrets is None and "TANDEM_SECRETS" not in plain.env
    assert plain.endpoint.startswith("tcp/127.0.0.1:")
