"""Where the G1 description lives and what its URDF says about each actuated joint.

The URDF and its STL meshes come from the installed ``example-robot-data`` wheel (under its
``cmeel.prefix/share``); nothing is vendored. Lengths in m, angles in rad, efforts in N·m.
"""

from __future__ import annotations

import functools
import importlib.metadata
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from common.errors import Rejected

DISTRIBUTION = "example-robot-data"
"""The package that ships the G1 description (optional extra ``g1``)."""

URDF_FILE = "urdf/g1_29dof_rev_1_0.urdf"
"""The 29-dof G1 without dexterous hands, relative to the description directory."""

PACKAGE_PREFIX = "package://example-robot-data/robots/g1_description/meshes/"
"""How the URDF names its meshes (a ROS package path)."""


class G1Unavailable(Rejected):
    """The G1 description is not installed (install the ``g1`` extra)."""


@dataclass(frozen=True)
class JointSpec:
    """One actuated (revolute) joint of the URDF."""

    name: str
    lower: float
    """Lower position limit, rad."""
    upper: float
    """Upper position limit, rad."""
    effort: float
    """Torque limit, N·m (the actuator's force range)."""


@functools.cache
def description_dir() -> Path:
    """The installed ``g1_description`` directory (urdf/, meshes/).

    Raises:
        G1Unavailable: ``example-robot-data`` is not installed.
    """
    try:
        dist = importlib.metadata.distribution(DISTRIBUTION)
    except importlib.metadata.PackageNotFoundError as exc:
        raise G1Unavailable(f"{DISTRIBUTION} is not installed (pip install tandem[g1])") from exc
    path = Path(
        str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots/g1_description"))
    )
    if not (path / URDF_FILE).is_file():
        raise G1Unavailable(f"{path / URDF_FILE} is missing from {DISTRIBUTION}")
    return path


def urdf_path() -> Path:
    """The G1 URDF file."""
    return description_dir() / URDF_FILE


def mesh_dir() -> Path:
    """The directory of the G1's STL meshes."""
    return description_dir() / "meshes"


@functools.cache
def urdf_text() -> str:
    """The URDF as shipped."""
    return urdf_path().read_text()


@functools.cache
def actuated_joints() -> tuple[JointSpec, ...]:
    """The revolute joints in URDF order (29: legs, waist, arms)."""
    root = ET.fromstring(urdf_text())
    joints = []
    for joint in root.iter("joint"):
        if joint.get("type") != "revolute":
            continue
        limit = joint.find("limit")
        assert limit is not None, joint.get("name")
        joints.append(
            JointSpec(
                name=str(joint.get("name")),
                lower=float(limit.get("lower", "0")),
                upper=float(limit.get("upper", "0")),
                effort=float(limit.get("effort", "0")),
            )
        )
    return tuple(joints)
