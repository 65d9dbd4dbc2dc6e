"""The robot's shape for the Rerun scene, read from its MJCF (common/assets/robot.xml).

:func:`robot_geoms` loads the model with MuJoCo, puts the arms at the nominal carrying
posture (:data:`common.robot_model.NOMINAL_Q`) and returns each geom's type, size and pose in
the torso frame (``robot_{i}/base_link`` of :mod:`services.recorder.frames`: at the CoM,
x forward, y left, z up, m). Plain data out: the scene logs it once, statically, and moves
the whole robot per tick with one transform.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Literal

import mujoco
import numpy as np

from common.robot_model import NOMINAL_Q, ROBOT_XML, TORSO

GeomKind = Literal["box", "sphere", "capsule", "cylinder", "ellipsoid"]
_KINDS: dict[int, GeomKind] = {
    int(mujoco.mjtGeom.mjGEOM_BOX): "box",
    int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere",
    int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsule",
    int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder",
    int(mujoco.mjtGeom.mjGEOM_ELLIPSOID): "ellipsoid",
}


@dataclass(frozen=True)
class Geom:
    """One geom of the robot, posed in the torso frame at the nominal arm posture."""

    name: str
    """The MJCF geom's name without its ``_geom`` suffix (``torso``, ``l_forearm``)."""
    kind: GeomKind
    size: tuple[float, float, float]
    """MuJoCo's ``size``: half extents (box), radius (sphere), radius and half length
    (capsule, cylinder), semi-axes (ellipsoid), m."""
    pos: tuple[float, float, float]
    """The geom's centre in the torso frame, m."""
    quat: tuple[float, float, float, float]
    """The geom's orientation in the torso frame, (x, y, z, w)."""


@cache
def robot_geoms(path: Path = ROBOT_XML) -> tuple[Geom, ...]:
    """Every drawable geom of the MJCF at ``path`` (planes, meshes, heightfields left out)."""
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    for joint, q in NOMINAL_Q.items():
        data.qpos[model.jnt_qposadr[model.joint(joint).id]] = q
    mujoco.mj_kinematics(model, data)
    torso = model.body(TORSO).id
    origin, frame = data.xpos[torso], data.xmat[torso].reshape(3, 3)
    out = []
    for g in range(model.ngeom):
        kind = _KINDS.get(int(model.geom_type[g]))
        if kind is None:
            continue
        rotation = frame.T @ data.geom_xmat[g].reshape(3, 3)
        wxyz = np.zeros(4)
        mujoco.mju_mat2Quat(wxyz, rotation.ravel())
        name = model.geom(g).name.removesuffix("_geom") or f"geom{g}"
        out.append(
            Geom(
                name=name,
                kind=kind,
                size=tuple(float(v) for v in model.geom_size[g]),  # type: ignore[arg-type]
                pos=tuple(float(v) for v in frame.T @ (data.geom_xpos[g] - origin)),  # type: ignore[arg-type]
                quat=(float(wxyz[1]), float(wxyz[2]), float(wxyz[3]), float(wxyz[0])),
            )
        )
    return tuple(out)
