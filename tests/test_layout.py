"""The house rules (docs/architecture.md, "Layout"), checked on the source tree.

- The top level the product fixes stays where it is.
- No module over 400 lines without a reason in its docstring ("Why one file of over 400
  lines: …").
- Each shared leaf is defined once: the NDArray aliases (``common/arrays.py``), angle
  wrapping and foot corners (``common/geometry.py``), the low-pass filter
  (``common/filters.py``), the footstep support rule (``common/footsteps.py``).
- Services never import each other; cores never import the bus.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("common", "services", "benchmarks", "reproduction")
SOURCES = sorted(p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py"))
SERVICES = ("central_mpc", "robot_agent", "simulator", "planner", "recorder", "launcher")


def _rel(path: Path) -> str:
    return str(path.relative_to(ROOT))


def test_the_top_level_layout_is_the_product_cards() -> None:
    for name in (
        "docker-compose.yml",
        "README.md",
        "common",
        "tests",
        "services/central_mpc",
        "services/robot_agent",
        "services/simulator",
        "services/planner",
    ):
        assert (ROOT / name).exists(), name


@pytest.mark.parametrize("path", SOURCES, ids=_rel)
def test_a_module_over_400_lines_says_why_in_its_docstring(path: Path) -> None:
    text = path.read_text()
    if text.count("\n") <= 400:
        return
    doc = ast.get_docstring(ast.parse(text)) or ""
    assert "Why one file of over 400 lines:" in doc, f"{_rel(path)}: {text.count(chr(10))} lines"


def _definitions(pattern: str) -> list[str]:
    rx = re.compile(pattern, re.MULTILINE)
    return [_rel(p) for p in SOURCES if rx.search(p.read_text())]


def test_numpy_array_aliases_are_defined_once() -> None:
    assert _definitions(r"^\w+\s*=\s*(npt\.)?NDArray\[") == ["common/arrays.py"]


def test_angle_wrapping_and_foot_corners_are_defined_once() -> None:
    assert _definitions(r"^def wrap_angle\(") == ["common/geometry.py"]
    assert _definitions(r"^def foot_corners\(") == ["common/geometry.py"]
    assert _definitions(r"%\s*\(2(\.0)?\s*\*\s*(math|np)\.pi\)\s*-\s*(math|np)\.pi") == [
        "common/geometry.py"
    ]


def test_the_support_interval_is_compared_in_one_module() -> None:
    # t_start <= t < t_end (or <= t_end): which footsteps are in support, common/footsteps.py
    assert _definitions(r"t_start\s*<=\s*[\w.\[\]]+\s*<=?\s*[\w.]*t_end") == ["common/footsteps.py"]


def test_the_low_pass_filter_is_written_once() -> None:
    # α = dt / (τ + dt), the discretisation of common/filters.py
    assert _definitions(r"dt\s*/\s*\([\w.]*time_constant[\w.]*\s*\+\s*[\w.]*dt\)") == [
        "common/filters.py"
    ]


def _imports(path: Path) -> set[str]:
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
    return out


@pytest.mark.parametrize("service", SERVICES)
def test_a_service_imports_no_other_service(service: str) -> None:
    allowed = {"launcher": ("recorder",)}.get(service, ())  # the launcher reads the run's MCAP
    for path in sorted((ROOT / "services" / service).rglob("*.py")):
        for module in _imports(path):
            parts = module.split(".")
            if parts[0] == "services" and len(parts) > 1:
                assert parts[1] in (service, *allowed), f"{_rel(path)} imports {module}"


def test_cores_do_not_touch_the_bus() -> None:
    bus = {"zenoh", "common.bus", "common.runtime"}
    wiring = {"service.py", "__main__.py"}
    for service in ("central_mpc", "robot_agent", "simulator", "planner"):
        for path in sorted((ROOT / "services" / service).glob("*.py")):
            if path.name in wiring:
                continue
            assert not (_imports(path) & bus), f"{_rel(path)} imports the bus"
