"""Every message type round-trips through JSON, validates strictly, and has a usable schema."""

from __future__ import annotations

import json

import jsonschema
import pytest

from common import bus
from common import messages as m
from common.keys import Keys
from tests.samples import all_message_types, sample

TYPES = all_message_types()


def test_every_design_message_has_a_type() -> None:
    names = {t.__name__ for t in TYPES}
    for needed in (
        "Goal",
        "Stop",
        "Resume",
        "Clock",
        "Truth",
        "Sensors",
        "RobotState",
        "Footsteps",
        "ArmCmd",
        "ComCmd",
        "MpcPlan",
        "Path",
        "PlannerFootsteps",
        "Status",
        "Error",
        "Params",
    ):
        assert needed in names


@pytest.mark.parametrize("kind", TYPES, ids=lambda t: t.__name__)
def test_message_round_trips_through_json(kind: type[m.Message]) -> None:
    msg = sample(kind)
    assert m.decode(m.encode(msg), kind) == msg


@pytest.mark.parametrize("kind", TYPES, ids=lambda t: t.__name__)
def test_json_schema_validates_a_sample(kind: type[m.Message]) -> None:
    schema = m.json_schema(kind)
    jsonschema.Draft202012Validator.check_schema(schema)
    jsonschema.validate(json.loads(m.encode(sample(kind, seed=3))), schema)


@pytest.mark.parametrize("kind", TYPES, ids=lambda t: t.__name__)
def test_json_schema_rejects_an_unknown_field(kind: type[m.Message]) -> None:
    doc = json.loads(m.encode(sample(kind)))
    doc["not_a_field"] = 1
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(doc, m.json_schema(kind))


def test_goal_typed_by_a_person_decodes_without_header() -> None:
    goal = m.decode(b'{"x": 2.0, "y": 1.0, "yaw": 0.0}', m.Goal)
    assert (goal.x, goal.y, goal.yaw, goal.header) == (2.0, 1.0, 0.0, None)


@pytest.mark.parametrize(
    ("payload", "says"),
    [
        (b'{"x": NaN, "y": 1}', "malformed"),
        (b'{"x": 1e999, "y": 1}', "out of range"),
        (b'{"x": Infinity, "y": 1}', "malformed"),
        (b'{"x": 1, "y": -Infinity}', "malformed"),
        (b'{"x": "two", "y": 1}', "$.x"),
        (b'{"y": 1}', "missing required field `x`"),
        (b'{"x": 1, "y": 1, "speed": 3}', "unknown field `speed`"),
        (b"not json", "malformed JSON"),
        (b"[1, 2]", "Expected `object`"),
        (b"", "malformed"),
    ],
)
def test_bad_goal_is_rejected_with_the_reason(payload: bytes, says: str) -> None:
    with pytest.raises(m.DecodeError, match=None) as info:
        m.decode(payload, m.Goal)
    assert says in str(info.value)


def test_huge_string_is_rejected() -> None:
    with pytest.raises(m.DecodeError, match="length"):
        m.decode(json.dumps({"reason": "x" * 5000}).encode(), m.Stop)


def test_oversized_payload_is_rejected_before_parsing() -> None:
    with pytest.raises(m.DecodeError, match="bytes exceeds the limit"):
        bus.decode(b" " * (bus.MAX_PAYLOAD_BYTES + 1), m.Stop)


def test_non_finite_float_inside_a_list_is_rejected() -> None:
    state = sample(m.ComCmd)
    doc = json.loads(m.encode(state))
    doc["com"] = [0.0, float("inf")]
    with pytest.raises(m.DecodeError):
        m.decode(json.dumps(doc).encode(), m.ComCmd)


@pytest.mark.parametrize(
    ("key", "kind"),
    [
        ("tandem/cmd/goal", m.Goal),
        ("tandem/robot/2/state", m.RobotState),
        ("tandem/robot/1/com_cmd", m.ComCmd),
        ("tandem/sim/truth", m.Truth),
        ("tandem/robot_agent.1/error", m.Error),
        ("tandem/central_mpc/params", m.ParamSet),
        ("tandem/robot_agent.2/log", m.LogLine),
        ("tandem/cmd/replay", m.ReplayCmd),
        ("tandem/robot/3/state", None),
        ("other/cmd/goal", None),
    ],
)
def test_every_key_maps_to_its_message_type(key: str, kind: type | None) -> None:
    assert Keys().message_type(key) is kind


def test_keys_follow_the_configured_root() -> None:
    keys = Keys("lab7")
    assert keys.state(1) == "lab7/robot/1/state"
    assert keys.alive("planner") == "lab7/alive/planner"
    assert keys.message_type("lab7/mpc/plan") is m.MpcPlan


# -- input limits (docs/architecture.md, "Input limits") ------------------------------------


def test_a_payload_nested_1000_deep_is_refused_before_decoding_naming_the_depth_limit() -> None:
    deep = b'{"name": "mpc.Q_d", "value": ' + b"[" * 1000 + b"]" * 1000 + b"}"
    says = f"nested 1001 deep exceeds the limit of {bus.MAX_DEPTH}"
    with pytest.raises(m.DecodeError, match=says):
        bus.decode(deep, m.ParamSet)


def test_brackets_inside_strings_do_not_count_as_nesting() -> None:
    text = '[{"\\"' + "[" * 200 + '"'
    stop = bus.decode(json.dumps({"reason": text[:256]}).encode(), m.Stop)
    assert stop.reason == text[:256]
    assert bus.nesting_depth(b'{"a": [[1], {"b": "]]]]"}]}') == 3


def test_a_5_mb_payload_is_refused_naming_the_size_limit() -> None:
    huge = json.dumps({"reason": "x" * 5_000_000}).encode()
    with pytest.raises(m.DecodeError, match=f"exceeds the limit of {bus.MAX_PAYLOAD_BYTES} bytes"):
        bus.decode(huge, m.Stop)


@pytest.mark.parametrize("value", [True, 3, 0.5, "name"])
def test_a_param_set_value_is_a_flag_a_number_or_a_name(value: object) -> None:
    payload = json.dumps({"name": "mpc.Q_d", "value": value}).encode()
    assert bus.decode(payload, m.ParamSet).value == value


@pytest.mark.parametrize("value", [[1.0], {"a": 1}, None, "x" * 65])
def test_a_param_set_value_of_another_shape_is_refused_by_the_schema(value: object) -> None:
    with pytest.raises(m.DecodeError, match=r"\$\.value"):
        bus.decode(json.dumps({"name": "mpc.Q_d", "value": value}).encode(), m.ParamSet)


def test_a_number_beyond_1e9_is_refused_in_any_field() -> None:
    doc = json.loads(m.encode(sample(m.ComCmd)))
    doc["com"] = [0.0, 1e308]
    with pytest.raises(m.DecodeError, match=r"<= 1000000000.0 - at `\$.com\[1\]`"):
        m.decode(json.dumps(doc).encode(), m.ComCmd)


def test_a_tick_of_10_to_the_15_is_refused_in_a_header() -> None:
    doc = json.loads(m.encode(sample(m.ComCmd)))
    doc["header"]["tick"] = 10**15
    with pytest.raises(m.DecodeError, match=r"\$.header.tick"):
        m.decode(json.dumps(doc).encode(), m.ComCmd)


@pytest.mark.parametrize("kind", [m.Goal, m.PlanRequest])
def test_a_goal_yaw_beyond_100_rad_is_refused(kind: type[m.Message]) -> None:
    with pytest.raises(m.DecodeError, match=r"\$.yaw"):
        m.decode(json.dumps({"x": 1.0, "y": 1.0, "yaw": 1e308}).encode(), kind)


def test_a_stop_reason_longer_than_a_reason_is_refused() -> None:
    with pytest.raises(m.DecodeError, match="length"):
        m.decode(json.dumps({"reason": "x" * 2048}).encode(), m.Stop)


def test_clip_text_keeps_a_text_within_the_limit() -> None:
    assert m.clip_text("short") == "short"
    clipped = m.clip_text("y" * 5000)
    assert len(clipped) == m.TEXT_MAX and clipped.endswith("…")
