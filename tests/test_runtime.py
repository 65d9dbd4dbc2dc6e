"""The service runtime of a real running service: errors, status, params, liveliness."""

from __future__ import annotations

import json
import threading
import time

import msgspec.inspect as mi
import numpy as np
import pytest
import zenoh

from common import config as cfg
from common import messages as m
from common.bus import BusConfig
from common.config import load_scenario
from common.errors import Rejected
from common.runtime import Service
from tests.conftest import BusEnv, Proc, wait_for
from tests.malformed import malformed_payloads


def start_recorder(bus_env: BusEnv, tmp_path) -> Proc:
    proc = bus_env.spawn("recorder-rt", "-m", "services.recorder", "--out", str(tmp_path))
    with bus_env.bus() as bus:
        wait_for(lambda: bus.alive(bus.keys.alive("recorder")), timeout=20, what="recorder up")
    return proc


def test_thousand_malformed_payloads_each_get_an_error_and_the_service_keeps_serving(
    bus_env: BusEnv, tmp_path
) -> None:
    proc = start_recorder(bus_env, tmp_path)
    errors: list[m.Error] = []
    lock = threading.Lock()

    def on_error(_key: str, err: m.Error) -> None:
        with lock:
            errors.append(err)

    valid = {"name": "mpc.Q_d", "value": 0.001}
    payloads = malformed_payloads(1000, valid)
    with bus_env.bus() as bus:
        target = bus.keys.params("recorder")
        bus.subscribe(bus.keys.error("recorder"), m.Error, on_error, lambda *a: None)
        time.sleep(0.3)
        for payload in payloads:
            bus.session.put(target, payload, congestion_control=zenoh.CongestionControl.BLOCK)
        wait_for(lambda: _errors(bus) >= 1000, timeout=60, what="1000 errors")
        time.sleep(0.5)  # the last replies on their way
        status = _status(bus)
        assert status is not None, "no status reply from the recorder"
    # Every payload is answered (the service's count); a listener on a loaded machine may miss
    # replies (the error key drops towards a congested receiver, docs/architecture.md), but
    # those it gets are in order, each naming the key and why.
    assert status.state == "running"
    assert status.counters["errors"] == 1000
    seqs = [e.header.seq for e in errors]
    assert seqs and seqs == sorted(set(seqs)) and seqs[-1] <= 999
    assert all(e.key == target and e.reason for e in errors)
    if len(errors) == 1000:
        reasons = " ".join(e.reason for e in errors)
        for says in ("malformed JSON", "missing required field", "Expected", "unknown field"):
            assert says in reasons
    assert proc.alive()
    assert proc.stop() == 0


def _status(bus) -> m.Status | None:
    """The recorder's status; None if the get found no answer in time (an error reply: a
    service busy refusing a flood, on a loaded machine)."""
    answers = [payload for _key, payload, ok in bus.get(bus.keys.status("recorder")) if ok]
    return m.decode(answers[0], m.Status) if answers else None


def _errors(bus) -> int:
    """The recorder's error count, −1 while its status does not answer."""
    status = _status(bus)
    return -1 if status is None else status.counters["errors"]


def test_params_read_and_a_non_writable_parameter_is_refused(bus_env: BusEnv, tmp_path) -> None:
    proc = start_recorder(bus_env, tmp_path)
    errors: list[m.Error] = []
    with bus_env.bus() as bus:
        bus.subscribe(bus.keys.error("recorder"), m.Error, lambda _k, e: errors.append(e), print)
        replies = bus.get(bus.keys.params("recorder"))
        params = m.decode(replies[0][1], m.Params)
        assert params.values["model"]["M"] == 5.1
        assert params.writable == []
        time.sleep(0.2)
        bus.session.put(bus.keys.params("recorder"), json.dumps(valid_set()).encode())
        wait_for(lambda: errors, timeout=10, what="the refusal")
    assert "not writable" in errors[0].reason
    assert proc.stop() == 0


def valid_set() -> dict:
    return {"name": "mpc.Q_d", "value": 0.001}


def test_sigterm_stops_the_service_cleanly_and_drops_its_token(bus_env: BusEnv, tmp_path) -> None:
    proc = start_recorder(bus_env, tmp_path)
    changes: list[tuple[str, bool]] = []
    with bus_env.bus() as bus:
        bus.watch_liveliness(bus.keys.alive("recorder"), lambda k, a: changes.append((k, a)))
        wait_for(lambda: changes, timeout=10, what="the token")
        proc.popen.terminate()
        assert proc.popen.wait(20) == 0
        wait_for(lambda: changes[-1][1] is False, timeout=10, what="token gone")
    assert "service stopped" in proc.log()


def test_malformed_payloads_on_every_key_the_planner_listens_to_are_each_answered(
    bus_env: BusEnv,
) -> None:
    """The planner subscribes to cmd/goal, sim/clock, both robots' state and its params."""
    proc = bus_env.spawn("planner-rt", "-m", "services.planner")
    errors: list[m.Error] = []
    lock = threading.Lock()

    def on_error(_key: str, err: m.Error) -> None:
        with lock:
            errors.append(err)

    with bus_env.bus() as bus:
        wait_for(lambda: bus.alive(bus.keys.alive("planner")), timeout=60, what="planner up")
        targets = {
            bus.keys.goal: {"x": 2.0, "y": 1.0},  # required fields only: any cut breaks it
            bus.keys.clock: {
                "header": {"stamp": 0.0, "tick": 0, "sender": "s", "seq": 0},
                "mode": "lockstep",
            },
            bus.keys.state(1): {"robot": 1, "com": [0.0, 0.0, 0.0], "walking": True},
            bus.keys.params("planner"): {"name": "planner.safety_margin", "value": 0.05},
        }
        bus.subscribe(bus.keys.error("planner"), m.Error, on_error, lambda *a: None)
        time.sleep(0.3)
        sent: dict[str, int] = {}
        for key, valid in targets.items():
            for payload in malformed_payloads(250, valid, seed=len(sent)):
                bus.session.put(key, payload, congestion_control=zenoh.CongestionControl.BLOCK)
            sent[key] = 250
        wait_for(
            lambda: len(errors) >= 1000, timeout=60, what=f"1000 error replies (got {len(errors)})"
        )
        status = m.decode(bus.get(bus.keys.status("planner"))[0][1], m.Status)
    per_key = {key: sum(1 for e in errors if e.key == key) for key in targets}
    assert per_key == sent
    assert status.state == "running" and status.counters["errors"] == 1000
    assert proc.alive()
    assert proc.stop() == 0


def _numpy_bug(*_args: object) -> None:
    """A shape bug in a core: NumPy raises a plain ValueError."""
    np.zeros(2) @ np.zeros(3)


def _refusal(*_args: object) -> None:
    raise Rejected("goal out of reach")


def test_a_plain_value_error_is_an_internal_error_and_a_rejected_is_a_refusal(
    bus_env: BusEnv, capfd
) -> None:
    """A handler's ValueError (a NumPy bug) is not the sender's fault; only Rejected is."""
    config = BusConfig(connect=(bus_env.endpoint,), root=bus_env.root)
    errors: list[m.Error] = []
    with Service("probe", load_scenario(), bus_config=config) as svc:
        root = svc.keys.root
        svc.subscribe(f"{root}/probe/bug", m.Goal, _numpy_bug)
        svc.subscribe(f"{root}/probe/refuse", m.Goal, _refusal)
        svc.queryable(f"{root}/probe/query_bug", _numpy_bug)
        svc.queryable(f"{root}/probe/query_refuse", _refusal)
        with bus_env.bus() as bus:
            bus.subscribe(bus.keys.error("probe"), m.Error, lambda _k, e: errors.append(e), print)
            time.sleep(0.3)
            goal = m.encode(m.Goal(x=2.0, y=1.0))
            bus.session.put(f"{root}/probe/bug", goal)
            wait_for(lambda: len(errors) == 1, timeout=10, what="the bug's error")
            bus.session.put(f"{root}/probe/refuse", goal)
            wait_for(lambda: len(errors) == 2, timeout=10, what="the refusal")
            ((_, bug_reply, bug_ok),) = bus.get(f"{root}/probe/query_bug")
            ((_, refuse_reply, refuse_ok),) = bus.get(f"{root}/probe/query_refuse")
            wait_for(lambda: len(errors) == 4, timeout=10, what="the queries' errors")
        assert svc.status().counters["errors"] == 4
    bug, refusal, query_bug, query_refusal = errors
    assert bug.key.endswith("/probe/bug")
    assert bug.reason.startswith("internal error: ValueError(")
    assert refusal.key.endswith("/probe/refuse")
    assert refusal.reason == "goal out of reach"
    assert not bug_ok and bug_reply.decode().startswith("internal error: ValueError(")
    assert query_bug.reason == bug_reply.decode()
    assert not refuse_ok and refuse_reply == b"goal out of reach"
    assert query_refusal.reason == "goal out of reach"
    log = capfd.readouterr().err
    assert log.count("handler failed") == 2  # the bugs' tracebacks are logged ...
    assert "Traceback" in log and "matmul" in log
    assert log.count("rejected input") == 4  # ... and every failure is answered


def _field_type(dotted: str) -> mi.Type:
    section, _, name = dotted.partition(".")
    info = mi.type_info(type(getattr(cfg.Scenario(), section)))
    assert isinstance(info, mi.StructType)
    return next(f.type for f in info.fields if f.name == name)


@pytest.mark.parametrize(
    "dotted", sorted({p for params in cfg.RUNTIME_PARAMS.values() for p in params})
)
def test_every_numeric_runtime_parameter_has_a_range_that_holds_every_scenario(
    dotted: str,
) -> None:
    t = _field_type(dotted)
    if isinstance(t, mi.BoolType):
        return
    inner = t.type if isinstance(t, mi.Metadata) else t
    assert isinstance(inner, mi.FloatType | mi.IntType), inner
    lo = inner.ge if inner.ge is not None else inner.gt
    hi = inner.le if inner.le is not None else inner.lt
    assert lo is not None and hi is not None, f"{dotted}: [{lo}, {hi}]"
    for path in sorted(cfg.SCENARIO_DIR.glob("*.toml")):
        value = cfg.get_param(cfg.load_scenario(path), dotted)
        assert lo <= value <= hi, (path.name, dotted, value)


@pytest.mark.parametrize(
    ("dotted", "value"),
    [
        ("mpc.Q_d", 1e308),
        ("mpc.Q_e", float("nan")),
        ("mpc.R", float("inf")),
        ("mpc.R", 0.0),
        ("arm.Kp1", -1e308),
        ("arm.K_ff", float("-inf")),
        ("fsm.hysteresis", 1.0),
        ("planner.safety_margin", -0.1),
        ("sim.lockstep_timeout_s", 0.0),
    ],
)
def test_a_runtime_parameter_outside_its_range_is_refused_naming_it(
    dotted: str, value: float
) -> None:
    with pytest.raises(cfg.ConfigError, match=rf"set {dotted}: Expected `float`"):
        cfg.set_param(load_scenario(), dotted, value)
