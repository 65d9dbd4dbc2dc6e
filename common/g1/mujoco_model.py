"""The G1's MuJoCo model, compiled from the URDF with the fixes the simulator needs.

What changes from the URDF (each found necessary in the feasibility study):

- the pelvis gets a free joint (``floating_base``): the URDF's is commented out;
- ``fusestatic="false" discardvisual="false"``: the hands, IMU and sensor links stay
  bodies (their sites and the wrists' F/T sensors need them) and the meshes stay visible;
- each foot's four 5 mm contact spheres become one box sole, ``FOOT_SIZE`` (0.17 × 0.06 m,
  1 cm thick) whose bottom is where the spheres' bottoms were (3.5 cm below the ankle roll
  axis); the soles are the only geoms that touch the floor (no self-collision);
- every joint gets armature (rotor inertia, ``ARMATURE``): stiff PD servos at a 2 ms step
  are unstable without it;
- every joint gets a position servo (``GAINS``), its force range the URDF effort limit. A
  feed-forward torque τ goes through the same servo as a shifted target q_d + τ / k_p, so
  the limit holds for the sum (:func:`common.g1.posture.servo_targets`).

Sensors (names without the robot prefix): ``<joint>_pos`` (encoders, rad), ``<joint>_torque``
(actuator torque, N·m), ``imu_quat`` / ``imu_gyro`` / ``imu_acc`` at the pelvis IMU (site
frame; rad/s, m/s² with gravity), and for ``left_ankle``, ``right_ankle``, ``left_wrist``,
``right_wrist`` a 6-axis F/T pair ``<place>_force`` (N) / ``<place>_torque`` (N·m): what the
child body (foot, hand) and its subtree receive from the parent, in the site frame (MuJoCo's
``force``/``torque`` sensors).

World frame: z up, the floor at z = 0. A scene of n robots prefixes every name of robot i
with ``g1_<i>/`` (:func:`prefix`). Compiled models are cached in memory and, as MJB files
keyed by the URDF, this module's ``BUILD`` and MuJoCo's version, under :func:`cache_dir`.
"""

from __future__ import annotations

import functools
import hashlib
import os
import tempfile
from pathlib import Path

import mujoco

from common.g1.source import PACKAGE_PREFIX, actuated_joints, mesh_dir, urdf_text

BUILD = "2"
"""Bump when the model built here changes (invalidates the MJB cache)."""

TIMESTEP = 0.002
"""Physics step, s."""

FOOT_SIZE = (0.17, 0.06, 0.01)
"""Sole box length, width, thickness, m (foot frame x forward)."""

FOOT_CENTRE = (0.035, 0.0, -0.03)
"""Sole box centre in the ankle roll link frame, m (bottom face at z = −0.035)."""

SOLE_DEPTH = 0.035
"""Sole bottom below the ankle roll link origin, m."""

FEET = {"left": "left_ankle_roll_link", "right": "right_ankle_roll_link"}
"""Foot body per side."""

FT_PLACES = {
    "left_ankle": "left_ankle_roll_link",
    "right_ankle": "right_ankle_roll_link",
    "left_wrist": "left_rubber_hand",
    "right_wrist": "right_rubber_hand",
}
"""Where the 6-axis F/T sensors sit: a site at the origin of each of these bodies."""

IMU_BODY = "imu_in_pelvis"
"""The pelvis IMU link."""

GAINS: dict[float, tuple[float, float, float]] = {
    139.0: (350.0, 10.0, 0.03),
    88.0: (300.0, 8.0, 0.02),
    35.0: (300.0, 6.0, 0.01),
    25.0: (60.0, 2.0, 0.008),
    5.0: (15.0, 0.5, 0.005),
}
"""Per URDF effort class (N·m): servo stiffness k_p (N·m/rad), damping k_d (N·m·s/rad) and
joint armature (kg·m²) of the waist and arm joints, and the base of the legs'."""

LEG_SCALE = (2.0, 3.0, 2.0)
"""Factors on :data:`GAINS` for the 12 leg joints (k_p, k_d, armature): the walking
controller's joint tracking needs the stiffer, better damped legs (with the base gains the
swing foot lands centimetres short and the walk falls within a few steps)."""


def servo_gains(joint: str, effort: float) -> tuple[float, float, float]:
    """k_p (N·m/rad), k_d (N·m·s/rad) and armature (kg·m²) of ``joint`` with URDF ``effort``."""
    kp, kd, armature = GAINS[effort]
    if "_hip_" in joint or "_knee_" in joint or "_ankle_" in joint:
        skp, skd, sarm = LEG_SCALE
        return kp * skp, kd * skd, armature * sarm
    return kp, kd, armature


FREE_JOINT = "floating_base"
"""The pelvis free joint."""


def prefix(robot: int) -> str:
    """Name prefix of robot ``robot``'s elements in a scene."""
    return f"g1_{robot}/"


def _urdf_for_mujoco() -> str:
    """The URDF with mesh paths MuJoCo resolves and the compiler options above."""
    text = urdf_text().replace(PACKAGE_PREFIX, "")
    options = (
        f'<mujoco><compiler meshdir="{mesh_dir()}" fusestatic="false" '
        'discardvisual="false" balanceinertia="true"/></mujoco>'
    )
    close = text.index(">", text.index("<robot")) + 1  # the end of the <robot ...> tag
    return text[:close] + options + text[close:]


def robot_spec() -> mujoco.MjSpec:
    """A fresh spec of one G1 (no floor), with the fixes and sensors of the module docstring."""
    spec = mujoco.MjSpec.from_string(_urdf_for_mujoco())
    spec.body("pelvis").add_freejoint(name=FREE_JOINT)
    for geom in spec.geoms:
        geom.contype = 0
        geom.conaffinity = 0
    for side, body_name in FEET.items():
        body = spec.body(body_name)
        for geom in list(body.geoms):
            if geom.type == mujoco.mjtGeom.mjGEOM_SPHERE:
                spec.delete(geom)
        body.add_geom(
            name=f"{side}_sole",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.5 * s for s in FOOT_SIZE],
            pos=list(FOOT_CENTRE),
            contype=2,
            conaffinity=1,
            condim=3,
            friction=[1.0, 0.005, 0.0001],
            rgba=[0.2, 0.2, 0.2, 0.3],
            group=3,
        )
    for joint in actuated_joints():
        kp, kd, armature = servo_gains(joint.name, joint.effort)
        spec.joint(joint.name).armature = armature
        act = spec.add_actuator(
            name=joint.name,
            target=joint.name,
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
        )
        act.set_to_position(kp=kp, kv=kd)
        act.ctrllimited = 0
        act.forcelimited = 1
        act.forcerange = [-joint.effort, joint.effort]
        spec.add_sensor(
            name=f"{joint.name}_pos",
            type=mujoco.mjtSensor.mjSENS_JOINTPOS,
            objtype=mujoco.mjtObj.mjOBJ_JOINT,
            objname=joint.name,
        )
    for joint in actuated_joints():
        spec.add_sensor(
            name=f"{joint.name}_torque",
            type=mujoco.mjtSensor.mjSENS_ACTUATORFRC,
            objtype=mujoco.mjtObj.mjOBJ_ACTUATOR,
            objname=joint.name,
        )
    spec.body(IMU_BODY).add_site(name="imu")
    for kind, name in (
        (mujoco.mjtSensor.mjSENS_FRAMEQUAT, "imu_quat"),
        (mujoco.mjtSensor.mjSENS_GYRO, "imu_gyro"),
        (mujoco.mjtSensor.mjSENS_ACCELEROMETER, "imu_acc"),
    ):
        spec.add_sensor(name=name, type=kind, objtype=mujoco.mjtObj.mjOBJ_SITE, objname="imu")
    for place, body_name in FT_PLACES.items():
        spec.body(body_name).add_site(name=place)
        for kind, what in (
            (mujoco.mjtSensor.mjSENS_FORCE, "force"),
            (mujoco.mjtSensor.mjSENS_TORQUE, "torque"),
        ):
            spec.add_sensor(
                name=f"{place}_{what}", type=kind, objtype=mujoco.mjtObj.mjOBJ_SITE, objname=place
            )
    return spec


def scene_spec(n_robots: int) -> mujoco.MjSpec:
    """A floor, a light and ``n_robots`` G1s (robot i's names prefixed by :func:`prefix`)."""
    scene = mujoco.MjSpec()
    scene.modelname = f"g1_scene_{n_robots}"
    scene.option.timestep = TIMESTEP
    scene.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    scene.worldbody.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[0.0, 0.0, 0.05],
        contype=1,
        conaffinity=2,
        rgba=[0.8, 0.8, 0.8, 1.0],
    )
    scene.worldbody.add_light(pos=[0.0, 0.0, 4.0], dir=[0.0, 0.0, -1.0])
    for robot in range(1, n_robots + 1):
        frame = scene.worldbody.add_frame()
        scene.attach(robot_spec(), prefix=prefix(robot), frame=frame)
    return scene


def cache_dir() -> Path:
    """Where compiled models are kept: ``$TANDEM_CACHE_DIR``, else ``$XDG_CACHE_HOME/tandem``,
    else ``~/.cache/tandem``."""
    if env := os.environ.get("TANDEM_CACHE_DIR"):
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "tandem"


def _cache_key(n_robots: int) -> str:
    digest = hashlib.sha256()
    for part in (urdf_text(), BUILD, mujoco.__version__, str(n_robots), Path(__file__).read_text()):
        digest.update(part.encode())
    return digest.hexdigest()[:16]


@functools.cache
def mujoco_model(n_robots: int = 1) -> mujoco.MjModel:
    """The compiled scene of ``n_robots`` G1s (read-only: copy it before changing it).

    Compiling loads 35 STL meshes (about 1 s); the MJB cache makes later processes load it in
    milliseconds.
    """
    path = cache_dir() / "g1" / f"scene{n_robots}-{_cache_key(n_robots)}.mjb"
    if path.is_file():
        try:
            return mujoco.MjModel.from_binary_path(str(path))
        except Exception:
            pass  # a truncated or foreign file: rebuild it
    model = scene_spec(n_robots).compile()
    path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile(dir=path.parent, suffix=".tmp", delete=False) as tmp:
        tmp_name = tmp.name
    mujoco.mj_saveModel(model, tmp_name, None)
    os.replace(tmp_name, path)  # atomic: a concurrent reader sees a whole file or none
    return model
