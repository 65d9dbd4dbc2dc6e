"""Every message type round-trips through JSON, validates strictly, and has a usable schema."""

from __future__ import annotations

import json

import jsonschema
import pytest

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
    with pytest.raises(m.DecodeError, match="exceeds"):
        m.decode(b" " * (m.MAX_PAYLOAD_BYTES + 1), m.Stop)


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
