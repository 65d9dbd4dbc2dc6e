"""The placement file (:mod:`common.placement`): the paper's Fig. 2 as shipped, and a bad
file refused with the field at fault named."""

from __future__ import annotations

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
    ],
)
def test_a_bad_placement_is_refused_naming_the_field(change, names: str) -> None:
    raw = _fig2()
    change(raw)
    with pytest.raises(PlacementError, match=names.replace(".", r"\.")):
        placement_from_dict(raw, "bad.toml")


def test_an_unreadable_file_names_the_file(tmp_path: Path) -> None:
    bad = tmp_path / "p.toml"
    bad.write_text("hosts = [")
    with pytest.raises(PlacementError, match=r"p\.toml"):
        load_placement(bad)
    with pytest.raises(PlacementError, match=r"missing\.toml"):
        load_placement(tmp_path / "missing.toml")
