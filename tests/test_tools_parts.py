"""The pieces of the live tools that need no bus: key resolution, zenoh's error text, the
table layout, the parameter listing, a topic's rate, the CLI boundary's exit statuses."""

from __future__ import annotations

import pytest

from common.config import ConfigError
from common.tools import boundary, table
from common.tools.connect import BadArgument, Unreachable, parse_json, resolve, zenoh_reason
from common.tools.params import flatten
from common.tools.topics import Seen


def test_relative_keys_live_under_the_root() -> None:
    assert resolve("tandem", "robot/1/state") == "tandem/robot/1/state"
    assert resolve("tandem", "/cmd/goal") == "tandem/cmd/goal"
    assert resolve("tandem", "tandem/cmd/goal") == "tandem/cmd/goal"


def test_zenoh_errors_lose_their_rust_source_location() -> None:
    text = "Unable to connect to any of [x]!  at /root/.cargo/zenoh/src/orchestrator.rs:447."
    assert zenoh_reason(Exception(text)) == "Unable to connect to any of [x]!"


def test_a_table_pads_its_columns() -> None:
    assert table.render(["a", "bb"], [["xxx", 1]]).splitlines() == ["a    bb", "xxx  1"]


def test_parameters_are_listed_dotted() -> None:
    assert flatten({"name": "d", "mpc": {"Q_d": 1.0, "R": 2}}) == {
        "name": "d",
        "mpc.Q_d": 1.0,
        "mpc.R": 2,
    }


def test_a_rate_needs_two_samples() -> None:
    assert Seen(count=1, first=0.0, last=0.0).rate() is None
    assert Seen(count=61, first=0.0, last=1.0).rate() == 60.0


def test_json_arguments_are_checked() -> None:
    assert parse_json('{"x": 1}', "p") == {"x": 1}
    with pytest.raises(BadArgument, match="p is not JSON"):
        parse_json("{x", "p")


@pytest.mark.parametrize(
    ("exc", "status"),
    [
        (ConfigError("a.toml: bad"), 2),
        (BadArgument("bad"), 2),
        (FileNotFoundError(2, "No such file or directory", "a.toml"), 2),
        (Unreachable("no router at x"), 1),
        (KeyboardInterrupt(), 130),
    ],
)
def test_the_boundary_turns_a_mistake_into_an_exit_status(
    exc: BaseException, status: int, capsys: pytest.CaptureFixture[str]
) -> None:
    def main(_argv: list[str]) -> int:
        raise exc

    assert boundary.run("x", main, []) == status
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.splitlines()) <= 1


def test_the_boundary_keeps_a_bugs_traceback() -> None:
    def main(_argv: list[str]) -> int:
        raise ValueError("a bug")

    with pytest.raises(ValueError, match="a bug"):
        boundary.run("x", main, [])
