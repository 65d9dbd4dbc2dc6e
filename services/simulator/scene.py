"""Build the MuJoCo scene of a scenario: floor, obstacles, two robots, the table and its payload.

The robot MJCF (common/assets/robot.xml) is attached twice with the prefixes ``r1_`` and
``r2_`` under a planar base (slide x, slide y, hinge yaw — world-frame axes, so the base qpos
is the torso's world x, y (m) and yaw (rad)). The planar DOFs are driven by force-limited
motors (the legs' net effect); the torso is never teleported except by a slip fault.

Hands hold the table through ``connect`` equality constraints between hand and table sites
(a point grip: the table load reaches the hands as a pure force, as in eq. 5).

Feet are mocap boxes (no collision) placed by the simulator on the footsteps being executed.

Collision filtering: robot and table geoms have contype 2 / conaffinity 0, obstacles
contype 0 / conaffinity 2, the floor neither: the only contacts are robot/table vs obstacle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from common import pair
from common.arrays import IntArray
from common.config import Box, Cylinder, Scenario
from common.robot_model import ARM_JOINTS, HAND_SITES, HANDS, NOMINAL_HAND, ROBOT_XML, servo_gains

ROBOTS = pair.ROBOTS
PAYLOAD_SIZE = 0.05
"""Half-size of the payload cube, m (its inertia scales with the mass)."""
TABLE_THICKNESS = 0.02
"""Table top thickness, m."""


def prefix(robot: int) -> str:
    """Name prefix of a robot's elements in the world model."""
    return f"r{robot}_"


@dataclass(frozen=True)
class RobotIndex:
    """Indices of one robot's elements in the compiled world model."""

    base_qpos: IntArray
    """qpos addresses of (x, y, yaw)."""
    base_dof: IntArray
    """dof addresses of (x, y, yaw)."""
    base_act: IntArray
    """Actuator ids of the planar motors (x, y, yaw)."""
    arm_qpos: dict[str, int]
    arm_dof: dict[str, int]
    arm_act: dict[str, int]
    torso: int
    """Torso body id."""
    hands: tuple[int, int]
    """Hand body ids (left, right)."""
    hand_sites: tuple[int, int]
    feet: tuple[int, int]
    """Mocap ids of the (left, right) feet."""
    bodies: IntArray
    """Every body of the robot (torso subtree)."""
    shoulder_force: tuple[int, int]
    """sensor adr of the (left, right) shoulder force sensors."""
    shoulder_torque: tuple[int, int]
    shoulder_sites: tuple[int, int]
    imu_acc: int
    imu_gyro: int
    geoms: IntArray


def base_addresses(ri: RobotIndex) -> tuple[int, int, int]:
    """The qpos address, dof address and actuator id of a robot's base x (y, yaw follow).

    build_model adds x, y, yaw on one body in order, and their motors in order: the three
    addresses of each kind are consecutive, so the hot path indexes them from the first.
    """
    q0, v0, a0 = int(ri.base_qpos[0]), int(ri.base_dof[0]), int(ri.base_act[0])
    assert list(ri.base_qpos) == [q0, q0 + 1, q0 + 2]
    assert list(ri.base_dof) == [v0, v0 + 1, v0 + 2]
    assert list(ri.base_act) == [a0, a0 + 1, a0 + 2]
    return q0, v0, a0


@dataclass(frozen=True)
class WorldIndex:
    robots: dict[int, RobotIndex]
    table: int
    """Table body id."""
    table_qpos: int
    """qpos address of the table's free joint."""
    payload: int
    """Payload body id."""
    obstacle_geoms: IntArray


def _add_obstacles(spec: mujoco.MjSpec, scenario: Scenario) -> None:
    for k, obs in enumerate(scenario.world.obstacles):
        body = spec.worldbody.add_body(name=f"obstacle{k}")
        if isinstance(obs, Box):
            body.pos = [obs.x, obs.y, 0.5 * obs.height]
            body.quat = [math.cos(0.5 * obs.yaw), 0.0, 0.0, math.sin(0.5 * obs.yaw)]
            geom = body.add_geom(
                name=f"obstacle{k}",
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[0.5 * obs.size_x, 0.5 * obs.size_y, 0.5 * obs.height],
            )
        elif isinstance(obs, Cylinder):
            body.pos = [obs.x, obs.y, 0.5 * obs.height]
            geom = body.add_geom(
                name=f"obstacle{k}",
                type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                size=[obs.radius, 0.5 * obs.height, 0.0],
            )
        else:  # pragma: no cover - the config types are closed
            raise ValueError(f"unknown obstacle {obs!r}")
        geom.contype = 0
        geom.conaffinity = 2
        geom.rgba = [0.6, 0.4, 0.3, 1.0]


def _add_robot(spec: mujoco.MjSpec, scenario: Scenario, robot: int) -> None:
    p = prefix(robot)
    sim = scenario.sim
    base = spec.worldbody.add_body(name=f"{p}base")
    # World-frame planar joints: qpos = torso x, y, yaw (the hinge turns about the translated
    # body origin because MuJoCo composes the joints of one body in order).
    base.add_joint(name=f"{p}x", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0])
    base.add_joint(name=f"{p}y", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 1, 0])
    base.add_joint(name=f"{p}yaw", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1])
    child = mujoco.MjSpec.from_file(str(ROBOT_XML))
    frame = base.add_frame()
    frame.attach_body(child.body("torso"), p, "")
    for axis, limit in (("x", sim.com_force_limit), ("y", sim.com_force_limit)):
        spec.add_actuator(
            name=f"{p}motor_{axis}",
            target=f"{p}{axis}",
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
            ctrllimited=True,
            ctrlrange=[-limit, limit],
        )
    spec.add_actuator(
        name=f"{p}motor_yaw",
        target=f"{p}yaw",
        trntype=mujoco.mjtTrn.mjTRN_JOINT,
        ctrllimited=True,
        ctrlrange=[-sim.com_torque_limit, sim.com_torque_limit],
    )
    gains = servo_gains(scenario.arm)
    for joint in ARM_JOINTS:
        # attach_body copied robot.xml's actuators and sensors (prefixed): set the gains.
        g = gains[joint]
        spec.actuator(f"{p}{joint}").set_to_position(kp=g.kp, kv=g.kd)
    g = scenario.gait
    for side in ("left", "right"):
        foot = spec.worldbody.add_body(name=f"{p}foot_{side}", mocap=True)
        geom = foot.add_geom(
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.5 * g.foot_length, 0.5 * g.foot_width, 0.005],
            pos=[0, 0, 0.005],
            rgba=[0.3, 0.3, 0.8, 1.0] if robot == 1 else [0.8, 0.3, 0.3, 1.0],
        )
        geom.contype = 0
        geom.conaffinity = 0


def _add_table(spec: mujoco.MjSpec, scenario: Scenario) -> None:
    table_cfg = scenario.world.table
    L = scenario.model.L
    center = (scenario.world.start.x, scenario.world.start.y, scenario.world.start.yaw)
    table = spec.worldbody.add_body(name="table")
    table.pos = [center[0], center[1], table_cfg.height]
    table.quat = [math.cos(0.5 * center[2]), 0.0, 0.0, math.sin(0.5 * center[2])]
    table.add_freejoint(name="table")
    top = table.add_geom(
        name="table_top",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.5 * table_cfg.length, 0.5 * table_cfg.width, 0.5 * TABLE_THICKNESS],
        pos=[0, 0, -0.5 * TABLE_THICKNESS],
        mass=table_cfg.mass,
        rgba=[0.8, 0.7, 0.5, 1.0],
    )
    top.contype = 2
    top.conaffinity = 0
    payload = table.add_body(name="payload", pos=[0, 0, PAYLOAD_SIZE])
    payload.explicitinertial = True
    payload.mass = 1.0  # replaced at run time (set_payload_mass)
    payload.inertia = [1e-3, 1e-3, 1e-3]
    pg = payload.add_geom(
        type=mujoco.mjtGeom.mjGEOM_BOX, size=[PAYLOAD_SIZE] * 3, rgba=[0.2, 0.6, 0.2, 0.8]
    )
    pg.contype = 0
    pg.conaffinity = 0
    pg.mass = 0.0
    # Grip sites on the table where the hands are at the start (hand offset x_href from the
    # torso, robot-object-robot layout of common.pair).
    for robot in ROBOTS:
        rx, ry, ryaw = pair.robot_pose(center, L, robot)
        c, s = math.cos(ryaw), math.sin(ryaw)
        for hand, hand_site in zip(HANDS, HAND_SITES, strict=True):
            hx, hy, _hz = NOMINAL_HAND[hand]
            wx, wy = rx + c * hx - s * hy, ry + s * hx + c * hy
            # in the table frame
            dx, dy = wx - center[0], wy - center[1]
            ct, st = math.cos(center[2]), math.sin(center[2])
            table.add_site(
                name=f"table_{prefix(robot)}{hand}",
                pos=[ct * dx + st * dy, -st * dx + ct * dy, 0.0],
            )
            spec.add_equality(
                name=f"{prefix(robot)}{hand}_grip",
                type=mujoco.mjtEq.mjEQ_CONNECT,
                objtype=mujoco.mjtObj.mjOBJ_SITE,
                name1=f"{prefix(robot)}{hand_site}",
                name2=f"table_{prefix(robot)}{hand}",
            )


def build_spec(scenario: Scenario) -> mujoco.MjSpec:
    """The world of ``scenario`` as an (uncompiled) MjSpec."""
    spec = mujoco.MjSpec()
    spec.modelname = f"tandem_{scenario.name}"
    spec.option.timestep = scenario.sim.physics_dt
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.gravity = [0.0, 0.0, -scenario.model.g]
    spec.compiler.autolimits = True
    spec.worldbody.add_light(pos=[1.5, 1.5, 3.0], dir=[0, 0, -1])
    floor = spec.worldbody.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[scenario.world.size_x, scenario.world.size_y, 0.1],
        pos=[0.5 * scenario.world.size_x, 0.5 * scenario.world.size_y, 0.0],
        rgba=[0.9, 0.9, 0.9, 1.0],
    )
    floor.contype = 0
    floor.conaffinity = 0
    _add_obstacles(spec, scenario)
    for robot in ROBOTS:
        _add_robot(spec, scenario, robot)
    _add_table(spec, scenario)
    return spec


def _index(model: mujoco.MjModel) -> WorldIndex:
    robots = {}
    for robot in ROBOTS:
        p = prefix(robot)
        base_j = [model.joint(f"{p}{a}") for a in ("x", "y", "yaw")]
        torso = model.body(f"{p}torso").id
        bodies = np.array(
            [b for b in range(model.nbody) if _is_descendant(model, b, torso)], dtype=int
        )
        geoms = np.array([g for g in range(model.ngeom) if model.geom_bodyid[g] in bodies])
        robots[robot] = RobotIndex(
            base_qpos=np.array([j.qposadr[0] for j in base_j]),
            base_dof=np.array([j.dofadr[0] for j in base_j]),
            base_act=np.array([model.actuator(f"{p}motor_{a}").id for a in ("x", "y", "yaw")]),
            arm_qpos={j: int(model.joint(f"{p}{j}").qposadr[0]) for j in ARM_JOINTS},
            arm_dof={j: int(model.joint(f"{p}{j}").dofadr[0]) for j in ARM_JOINTS},
            arm_act={j: model.actuator(f"{p}{j}").id for j in ARM_JOINTS},
            torso=torso,
            hands=(model.body(f"{p}l_hand").id, model.body(f"{p}r_hand").id),
            hand_sites=(model.site(f"{p}l_hand_site").id, model.site(f"{p}r_hand_site").id),
            feet=(
                int(model.body_mocapid[model.body(f"{p}foot_left").id]),
                int(model.body_mocapid[model.body(f"{p}foot_right").id]),
            ),
            bodies=bodies,
            shoulder_force=tuple(
                int(model.sensor_adr[model.sensor(f"{p}{s}_shoulder_force").id]) for s in "lr"
            ),
            shoulder_torque=tuple(
                int(model.sensor_adr[model.sensor(f"{p}{s}_shoulder_torque").id]) for s in "lr"
            ),
            shoulder_sites=(
                model.site(f"{p}l_shoulder_ft").id,
                model.site(f"{p}r_shoulder_ft").id,
            ),
            imu_acc=int(model.sensor_adr[model.sensor(f"{p}imu_acc").id]),
            imu_gyro=int(model.sensor_adr[model.sensor(f"{p}imu_gyro").id]),
            geoms=geoms,
        )
    table = model.body("table").id
    obstacle_geoms = np.array(
        [g for g in range(model.ngeom) if model.geom_conaffinity[g] == 2], dtype=int
    )
    return WorldIndex(
        robots=robots,
        table=table,
        table_qpos=int(model.joint("table").qposadr[0]),
        payload=model.body("payload").id,
        obstacle_geoms=obstacle_geoms,
    )


def _is_descendant(model: mujoco.MjModel, body: int, ancestor: int) -> bool:
    while body > 0:
        if body == ancestor:
            return True
        body = int(model.body_parentid[body])
    return False


def build_model(scenario: Scenario) -> tuple[mujoco.MjModel, WorldIndex]:
    """Compile the world of ``scenario``; also return the indices the simulator needs."""
    model = build_spec(scenario).compile()
    return model, _index(model)


def set_payload_mass(model: mujoco.MjModel, index: WorldIndex, mass: float) -> None:
    """Put ``mass`` (kg) on the table: the payload cube's mass and inertia, and the compiled
    subtree masses of its ancestors (MuJoCo's subtree CoM uses them), in place."""
    m = model
    b = index.payload
    delta = mass - float(m.body_mass[b])
    m.body_mass[b] = mass
    m.body_inertia[b] = (2.0 / 3.0) * mass * PAYLOAD_SIZE**2
    body = b
    while True:
        m.body_subtreemass[body] += delta
        if body == 0:
            break
        body = int(m.body_parentid[body])
