"""One G1 of the humanoid world: where its parts sit in the scene, the commands it keeps,
and how its sensors read (services.simulator.humanoid_world)."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from common.arrays import Array
from common.g1 import mujoco_model as g1m
from common.g1.posture import QposMap, joint_names, standing_angles
from common.g1.readings import G1Readings
from common.messages import ComCmd, Footstep

JOINTS = joint_names()
"""The 29 joints, URDF order (every per-joint array here)."""


def yaw_of(quat_wxyz: Array) -> float:
    """Heading about z of a w x y z rotation, rad."""
    w, x, y, z = quat_wxyz
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def tilt_of(quat_wxyz: Array) -> float:
    """Angle between the rotated z axis and the world's, rad."""
    x, y = quat_wxyz[1], quat_wxyz[2]
    zz = 1.0 - 2.0 * (x * x + y * y)
    return math.acos(max(-1.0, min(1.0, zz)))


class HumanoidRobot:
    """One G1's addresses in a scene, its persisting commands and its sensor read-out.

    Args:
        model: the compiled scene (common.g1.mujoco_model).
        robot: the robot id (its name prefix).
    """

    def __init__(self, model: mujoco.MjModel, robot: int) -> None:
        self.map = QposMap(model, g1m.prefix(robot))
        p = self.map.prefix
        self.pelvis = int(model.body(p + "pelvis").id)
        self.soles = {side: int(model.geom(f"{p}{side}_sole").id) for side in g1m.FEET}
        self.hands = [
            int(model.body(p + g1m.FT_PLACES[f"{s}_wrist"]).id) for s in ("left", "right")
        ]
        self.kp = model.actuator_gainprm[self.map.actuators, 0].copy()
        """Servo stiffness per joint, N·m/rad."""
        self.sensor = {
            name: (
                int(model.sensor_adr[model.sensor(p + name).id]),
                int(model.sensor_dim[model.sensor(p + name).id]),
            )
            for name in (
                "imu_quat",
                "imu_gyro",
                "imu_acc",
                *(f"{pl}_{w}" for pl in g1m.FT_PLACES for w in ("force", "torque")),
            )
        }
        self.torque_adr = np.array(
            [int(model.sensor_adr[model.sensor(f"{p}{n}_torque").id]) for n in JOINTS]
        )
        self.targets = standing_angles()
        self.torques = np.zeros(len(JOINTS))
        self.servos_on = True
        self.com_cmd: ComCmd | None = None
        self.footsteps: list[Footstep] = []
        self.steps_ended = False
        """Since ``end_steps`` and until new footsteps (reported in the sensors)."""
        self.push = np.zeros(3)
        self.push_ticks = 0
        self.dropout_ticks = 0
        self.prev_com_vel = np.zeros(3)
        """CoM velocity at the previous tick, m/s, world."""
        self.com_acc = np.zeros(3)
        """CoM acceleration over the last tick, m/s², world."""

    def read(self, data: mujoco.MjData, time: float, encoder_resolution: float) -> G1Readings:
        """Every sensor of this robot in ``data`` (after mj_forward) at sim time ``time`` (s),
        the encoders quantized to ``encoder_resolution`` (rad; 0: exact)."""
        q = data.qpos[self.map.joint_qpos]
        if encoder_resolution > 0.0:
            q = np.round(q / encoder_resolution) * encoder_resolution

        def sensor(name: str) -> Array:
            adr, dim = self.sensor[name]
            return data.sensordata[adr : adr + dim].copy()

        places = g1m.FT_PLACES
        return G1Readings(
            time=time,
            q=np.array(q),
            dq=data.qvel[self.map.joint_qvel].copy(),
            tau=data.sensordata[self.torque_adr].copy(),
            imu_quat=sensor("imu_quat"),
            imu_gyro=sensor("imu_gyro"),
            imu_acc=sensor("imu_acc"),
            ft_force={p: sensor(f"{p}_force") for p in places},
            ft_torque={p: sensor(f"{p}_torque") for p in places},
        )
