"""One ``tandem up`` in the background, as a person starts it, for the tests that drive it.

:class:`Launched` starts the launcher on a free port under a fresh key root, writes its log
to a file, and gives the test a bus session (:meth:`connect`), the latest message of any key
it asked to keep, the real ``zenoh`` CLI pointed at the deployment's router, and what the log
says (the MCAP path, a service's pid). With ``secrets`` (a folder from
:func:`common.security.certs.generate`) the deployment is secure (``--secrets``): the
test's session and the CLI are the operator, over mutual TLS with its password.
:func:`assert_transport_ok` is the paper's task judged from a run's report: goal reached, no
collision, ZMP in support, CoMs within the arms' range (:func:`assert_carried_safely` all but
the goal); :func:`read_messages` reads one key back.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import uuid
from pathlib import Path
from typing import TypeVar

from common import config as cfg
from common import messages as m
from common.bus import Bus, BusConfig
from common.keys import OPERATOR
from common.net import free_port, port_open
from common.pair import arm_reach
from common.security.layout import Secrets
from common.security.zenoh_config import write_cli_config
from services.recorder.analysis import RunReport
from services.recorder.reading import iter_run
from tests.conftest import ROOT, ZENOH_CLI, wait_for

M = TypeVar("M", bound=m.Message)


class Launched:
    """``python -m services.launcher.up --quiet ARGS`` with its own router port and key root.

    ``sigint_ignored`` starts it the way a shell script's background job (``tandem up &``)
    is started: with SIGINT ignored, which the launcher inherits.
    """

    def __init__(
        self,
        tmp: Path,
        args: list[str],
        prefix: str = "t",
        *,
        sigint_ignored: bool = False,
        endpoint: str | None = None,
        secrets: Secrets | None = None,
    ) -> None:
        self.secrets = secrets
        self.endpoint = endpoint or f"{'tls' if secrets else 'tcp'}/127.0.0.1:{free_port()}"
        self.cli_config = write_cli_config(secrets, self.endpoint) if secrets else None
        if secrets is not None:
            args = [*args, "--secrets", str(secrets.root)]
        self.root = f"{prefix}{uuid.uuid4().hex[:6]}"
        self.log_path = tmp / "up.log"
        self.out = tmp / "runs"
        shell = ["sh", "-c", 'trap "" INT; exec "$@"', "sh"] if sigint_ignored else []
        # A placement says where each host's router listens (tandem up refuses --endpoint
        # beside it): the operator's endpoint and CLI config are then in the launcher's log.
        where = [] if "--placement" in args else ["--endpoint", self.endpoint]
        self.proc = subprocess.Popen(
            [
                *shell,
                sys.executable,
                "-m",
                "services.launcher.up",
                *where,
                "--root",
                self.root,
                "--out",
                str(self.out),
                "--quiet",
                *args,
            ],
            cwd=ROOT,
            stdout=open(self.log_path, "wb"),  # noqa: SIM115 — the process owns it
            stderr=subprocess.STDOUT,
            env={**os.environ, "NO_COLOR": "1"},
        )
        self.bus: Bus | None = None
        self._latest: dict[str, m.Message] = {}
        self._lock = threading.Lock()

    # -- the bus -----------------------------------------------------------------------------

    def connect(self) -> Bus:
        """A session on the deployment's router, once the router listens."""
        port = int(self.endpoint.rsplit(":", 1)[1])
        wait_for(
            lambda: port_open(port) or self.proc.poll() is not None, timeout=30, what="the router"
        )
        self.bus = Bus(self.bus_config(), sender="test")
        return self.bus

    def bus_config(self, user: str = OPERATOR) -> BusConfig:
        """A session's config on this deployment; secure ones authenticate as ``user``."""
        secrets = self.secrets.root if self.secrets else None
        return BusConfig(connect=(self.endpoint,), root=self.root, secrets=secrets, user=user)

    def keep(self, key: str, kind: type[m.Message]) -> None:
        """Keep the latest message on ``key`` (read it with :meth:`latest`)."""
        assert self.bus is not None, "connect() first"

        def store(k: str, msg: m.Message) -> None:
            with self._lock:
                self._latest[k] = msg

        self.bus.subscribe(key, kind, store, lambda *a: None)

    def latest(self, key: str) -> m.Message | None:
        with self._lock:
            return self._latest.get(key)

    def key(self, rel: str) -> str:
        """A key under this deployment's root (``sim/truth`` → ``<root>/sim/truth``)."""
        return f"{self.root}/{rel}"

    def zenoh(self, *args: str, timeout: float = 30.0) -> subprocess.CompletedProcess:
        """The real ``zenoh`` CLI on the deployment's router; fails the test if it fails."""
        result = subprocess.run(
            [*self.cli(), *args],
            capture_output=True,
            text=True,
            timeout=timeout,
        )
        assert result.returncode == 0, result.stderr
        return result

    def cli(self) -> list[str]:
        """The ``zenoh`` command line as the README gives it (with the operator's config)."""
        config = ["--config", str(self.cli_config)] if self.cli_config else []
        return [ZENOH_CLI, *config, "--mode", "client", "--connect", self.endpoint]

    # -- the process -------------------------------------------------------------------------

    def wait(self, timeout: float) -> int:
        """The launcher's exit status; past ``timeout`` it gets Ctrl-C (SIGINT) first."""
        try:
            return self.proc.wait(timeout)
        finally:
            self.close()

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(120)
            except subprocess.TimeoutExpired:
                self.proc.kill()
        if self.bus is not None:
            self.bus.close()
            self.bus = None

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")

    def mcap(self) -> Path:
        found = re.search(r"MCAP: (\S+)", self.log())
        assert found, self.log()[-3000:]
        return Path(found.group(1))

    def pid_of(self, service: str) -> int:
        """The pid of ``service`` as last started (its start or its latest restart)."""
        found = re.findall(rf"{re.escape(service)} (?:is up|restarted) \(pid (\d+)", self.log())
        assert found, self.log()[-3000:]
        return int(found[-1])


def arm_range(scenario: cfg.Scenario) -> tuple[float, float]:
    """CoM distances the arms can take: L ± both robots' hand range (m)."""
    return arm_reach(scenario.model.L, scenario.arm.hand_range)


def assert_carried_safely(report: RunReport, scenario: cfg.Scenario) -> None:
    """No collision, the ZMP in support on ≥ 99 % of ticks, the CoMs within the arms' range."""
    assert report.collision_ticks == 0, report.lines()
    assert report.zmp_in_support_ratio >= 0.99, report.lines()
    lo, hi = arm_range(scenario)
    assert lo <= report.com_distance_range[0] and report.com_distance_range[1] <= hi, report.lines()


def assert_transport_ok(report: RunReport, scenario: cfg.Scenario) -> None:
    """The goal reached within the planner's tolerances, and carried safely there."""
    pc = scenario.planner
    assert report.reached(pc.goal_tolerance_xy, pc.goal_tolerance_yaw), report.lines()
    assert_carried_safely(report, scenario)


def read_messages(path: Path, key: str, kind: type[M]) -> list[M]:
    """Every message recorded on ``key`` in the MCAP at ``path``, decoded as ``kind``."""
    return [m.decode(r.payload, kind) for r in iter_run(path) if r.key == key]
