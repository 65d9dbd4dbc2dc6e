"""The run as ROS 2 standard messages (CDR, ``ros2msg`` schemas), written with rosbags.

The messages are built and encoded by :class:`~services.recorder.ros2_types.Ros2Types`
(rosbags, no ROS install); a schema is the type's concatenated ``.msg`` definitions, so
``ros2 bag play``, Foxglove and Rerun's ROS 2 decoders read these channels. Names are legal
ROS 2 names (:mod:`services.recorder.ros2_names`); frames are :mod:`services.recorder.frames`;
stamps are run time (:mod:`services.recorder.timeline`).

Topics (``<t>`` is the key's ROS 2 name, e.g. ``/tandem/robot_1/sensors``):

- ``sim/clock`` → ``/clock`` (``rosgraph_msgs/msg/Clock``);
- ``sim/truth`` → ``/tf`` (``tf2_msgs/msg/TFMessage``: map → odom → base_link, map → table),
  ``<t>/markers`` (``visualization_msgs/msg/MarkerArray``: torsos, feet, ZMPs, table), and
  per robot ``<t>/robot_{i}/pose`` (``geometry_msgs/msg/PoseStamped``, true torso in
  ``map``), ``<t>/robot_{i}/zmp`` (``geometry_msgs/msg/PointStamped``, measured ZMP) and
  ``<t>/robot_{i}/support`` (``geometry_msgs/msg/PolygonStamped``);
- ``robot/{i}/sensors`` → ``<t>/imu`` (``sensor_msgs/msg/Imu``, ``robot_{i}/base_link``,
  no orientation), ``<t>/joint_states`` (``sensor_msgs/msg/JointState``, rad) and
  ``<t>/odometry`` (``geometry_msgs/msg/PoseStamped`` in ``robot_{i}/odom``);
- ``robot/{i}/state`` → ``<t>/pose`` (``geometry_msgs/msg/PoseStamped``, the estimate in
  ``robot_{i}/odom``);
- ``<service>/log`` → ``/rosout`` (``rcl_interfaces/msg/Log``);
- at the start of each file ``/<root>/map`` (``visualization_msgs/msg/MarkerArray``: the
  floor and the obstacles).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np

from common import config as cfg
from common import messages as m
from common.keys import Keys
from services.recorder import frames
from services.recorder.extra import Derived
from services.recorder.foxglove import FOOT_SIZE, TABLE_SIZE
from services.recorder.rerun_mapping import COLORS, TORSO_HALF
from services.recorder.ros2_names import topic as ros_topic
from services.recorder.ros2_types import Ros2Types

_LOG_LEVELS = {"debug": 10, "info": 20, "warning": 30, "error": 40}
"""rcl_interfaces/msg/Log levels."""
_CUBE, _SPHERE, _CYLINDER = 1, 2, 3
"""visualization_msgs/msg/Marker types."""
MARKERS_EVERY_NS = 100_000_000
"""The truth's MarkerArray at most this often, ns of run time (10 Hz): its CDR encoding is
the costliest of all (rosbags' pure-Python serializer); poses, ZMPs and TF go every tick."""


class Ros2Channels:
    """:class:`~services.recorder.extra.ExtraChannels` in ROS 2 standard types (CDR)."""

    name = "ros2"
    schema_encoding = "ros2msg"
    message_encoding = "cdr"
    kinds = frozenset({m.Clock, m.Truth, m.Sensors, m.RobotState, m.LogLine})

    def __init__(self, keys: Keys, scenario: cfg.Scenario | None = None) -> None:
        self.keys = keys
        self.scenario = scenario
        self.types = Ros2Types()
        self._schemas: dict[str, bytes] = {}
        self._estimates: dict[int, m.RobotState] = {}
        self._map_due = True
        self._markers_at: int | None = None
        """Run time of the last truth MarkerArray, ns."""

    def schema(self, name: str) -> bytes:
        data = self._schemas.get(name)
        if data is None:
            data = self._schemas[name] = self.types.schema(name)
        return data

    def on_file(self) -> None:
        self._map_due = True

    def _out(self, topic: str, typename: str, msg: Any) -> Derived:
        return Derived(topic, typename, self.types.encode(msg, typename))

    def derive(self, key: str, msg: m.Message, log_time_ns: int) -> Iterable[Derived]:
        out: list[Derived] = []
        stamp = self._time(log_time_ns)
        if self._map_due and self.scenario is not None:
            self._map_due = False
            out.append(self._map(stamp))
        base = ros_topic(key)
        if isinstance(msg, m.Clock):
            clock = self.types.make("rosgraph_msgs/msg/Clock", clock=stamp)
            out.append(self._out("/clock", "rosgraph_msgs/msg/Clock", clock))
        elif isinstance(msg, m.Truth):
            out += self._truth(base, msg, stamp, log_time_ns)
        elif isinstance(msg, m.Sensors):
            out += self._sensors(base, msg, stamp)
        elif isinstance(msg, m.RobotState):
            self._estimates[msg.robot] = msg
            x, y, yaw = msg.com
            pose = self._pose_stamped(stamp, frames.odom(msg.robot), x, y, 0.0, yaw)
            out.append(self._out(f"{base}/pose", "geometry_msgs/msg/PoseStamped", pose))
        elif isinstance(msg, m.LogLine):
            log = self.types.make(
                "rcl_interfaces/msg/Log",
                stamp=stamp,
                level=_LOG_LEVELS[msg.level],
                name=ros_topic(msg.header.sender)[1:],
                msg=msg.line,
            )
            out.append(self._out("/rosout", "rcl_interfaces/msg/Log", log))
        return out

    # -- building blocks ---------------------------------------------------------------------

    def _time(self, t_ns: int) -> Any:
        return self.types.make(
            "builtin_interfaces/msg/Time", sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000
        )

    def _header(self, stamp: Any, frame_id: str) -> Any:
        return self.types.make("std_msgs/msg/Header", stamp=stamp, frame_id=frame_id)

    def _vector(self, x: float, y: float, z: float, kind: str = "Vector3") -> Any:
        return self.types.make(f"geometry_msgs/msg/{kind}", x=x, y=y, z=z)

    def _quaternion(self, yaw: float) -> Any:
        return self.types.make(
            "geometry_msgs/msg/Quaternion", x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)
        )

    def _pose(self, x: float, y: float, z: float, yaw: float) -> Any:
        return self.types.make(
            "geometry_msgs/msg/Pose",
            position=self._vector(x, y, z, "Point"),
            orientation=self._quaternion(yaw),
        )

    def _pose_stamped(
        self, stamp: Any, frame: str, x: float, y: float, z: float, yaw: float
    ) -> Any:
        return self.types.make(
            "geometry_msgs/msg/PoseStamped",
            header=self._header(stamp, frame),
            pose=self._pose(x, y, z, yaw),
        )

    def _marker(self, stamp: Any, frame: str, ns: str, ident: int, kind: int, **fields: Any) -> Any:
        return self.types.make(
            "visualization_msgs/msg/Marker",
            header=self._header(stamp, frame),
            ns=ns,
            id=ident,
            type=kind,
            **fields,
        )

    def _color(self, rgb: tuple[int, ...], alpha: float = 1.0) -> Any:
        return self.types.make(
            "std_msgs/msg/ColorRGBA", r=rgb[0] / 255, g=rgb[1] / 255, b=rgb[2] / 255, a=alpha
        )

    def _box(
        self, stamp: Any, frame: str, ns: str, ident: int, pose: tuple, size: tuple, rgb: tuple
    ) -> Any:
        return self._marker(
            stamp,
            frame,
            ns,
            ident,
            _CUBE,
            pose=self._pose(*pose),
            scale=self._vector(*size),
            color=self._color(rgb),
        )

    # -- per message -------------------------------------------------------------------------

    def _truth(self, base: str, msg: m.Truth, stamp: Any, t_ns: int) -> list[Derived]:
        tfs = []
        for t in frames.transforms(msg, self._estimates):
            qx, qy, qz, qw = t.quaternion()
            tfs.append(
                self.types.make(
                    "geometry_msgs/msg/TransformStamped",
                    header=self._header(stamp, t.parent),
                    child_frame_id=t.child,
                    transform=self.types.make(
                        "geometry_msgs/msg/Transform",
                        translation=self._vector(t.x, t.y, t.z),
                        rotation=self.types.make(
                            "geometry_msgs/msg/Quaternion", x=qx, y=qy, z=qz, w=qw
                        ),
                    ),
                )
            )
        out = [
            self._out(
                "/tf",
                "tf2_msgs/msg/TFMessage",
                self.types.make("tf2_msgs/msg/TFMessage", transforms=tfs),
            )
        ]
        markers = []
        for i, robot in enumerate(msg.robots, start=1):
            torso = tuple(2 * h for h in TORSO_HALF)
            markers.append(
                self._box(
                    stamp,
                    frames.base_link(i),
                    f"robot_{i}/torso",
                    0,
                    (0, 0, 0, 0),
                    torso,
                    COLORS[i],
                )
            )
            for k, f in enumerate(robot.feet):
                markers.append(
                    self._box(
                        stamp,
                        frames.MAP,
                        f"robot_{i}/feet",
                        k,
                        (f[0], f[1], 0.005, f[2]),
                        FOOT_SIZE,
                        COLORS[i],
                    )
                )
            zmp_rgb = (0, 200, 0) if robot.zmp_in_support else (230, 0, 0)
            markers.append(
                self._marker(
                    stamp,
                    frames.MAP,
                    f"robot_{i}/zmp",
                    0,
                    _SPHERE,
                    pose=self._pose(robot.zmp[0], robot.zmp[1], 0.003, 0.0),
                    scale=self._vector(0.02, 0.02, 0.02),
                    color=self._color(zmp_rgb),
                )
            )
            prefix = f"{base}/robot_{i}"
            out.append(
                self._out(
                    f"{prefix}/pose",
                    "geometry_msgs/msg/PoseStamped",
                    self._pose_stamped(stamp, frames.MAP, *robot.com, robot.yaw),
                )
            )
            point = self.types.make(
                "geometry_msgs/msg/PointStamped",
                header=self._header(stamp, frames.MAP),
                point=self._vector(robot.zmp[0], robot.zmp[1], 0.0, "Point"),
            )
            out.append(self._out(f"{prefix}/zmp", "geometry_msgs/msg/PointStamped", point))
            polygon = self.types.make(
                "geometry_msgs/msg/PolygonStamped",
                header=self._header(stamp, frames.MAP),
                polygon=self.types.make(
                    "geometry_msgs/msg/Polygon",
                    points=[
                        self.types.make("geometry_msgs/msg/Point32", x=p[0], y=p[1], z=0.0)
                        for p in robot.support_polygon
                    ],
                ),
            )
            out.append(self._out(f"{prefix}/support", "geometry_msgs/msg/PolygonStamped", polygon))
        markers.append(
            self._box(
                stamp,
                frames.TABLE,
                "table",
                0,
                (0, 0, frames.TABLE_HEIGHT, 0),
                TABLE_SIZE,
                (150, 100, 60),
            )
        )
        if self._markers_at is None or not 0 <= t_ns - self._markers_at < MARKERS_EVERY_NS:
            self._markers_at = t_ns
            array = self.types.make("visualization_msgs/msg/MarkerArray", markers=markers)
            out.append(self._out(f"{base}/markers", "visualization_msgs/msg/MarkerArray", array))
        return out

    def _sensors(self, base: str, msg: m.Sensors, stamp: Any) -> list[Derived]:
        unknown = np.zeros(9)
        unknown[0] = -1.0  # REP-145: no orientation estimate
        imu = self.types.make(
            "sensor_msgs/msg/Imu",
            header=self._header(stamp, frames.base_link(msg.robot)),
            orientation_covariance=unknown,
            angular_velocity=self._vector(*msg.imu_gyro),
            linear_acceleration=self._vector(*msg.imu_acc),
        )
        names = sorted(msg.joint_positions)
        joints = self.types.make(
            "sensor_msgs/msg/JointState",
            header=self._header(stamp, frames.base_link(msg.robot)),
            name=names,
            position=np.array([msg.joint_positions[n] for n in names], dtype=np.float64),
        )
        x, y, yaw = msg.odometry
        odometry = self._pose_stamped(stamp, frames.odom(msg.robot), x, y, 0.0, yaw)
        return [
            self._out(f"{base}/imu", "sensor_msgs/msg/Imu", imu),
            self._out(f"{base}/joint_states", "sensor_msgs/msg/JointState", joints),
            self._out(f"{base}/odometry", "geometry_msgs/msg/PoseStamped", odometry),
        ]

    def _map(self, stamp: Any) -> Derived:
        assert self.scenario is not None
        world = self.scenario.world
        grey = (120, 120, 120)
        markers = [
            self._box(
                stamp,
                frames.MAP,
                "floor",
                0,
                (world.size_x / 2, world.size_y / 2, -0.005, 0),
                (world.size_x, world.size_y, 0.01),
                (200, 200, 200),
            )
        ]
        for k, o in enumerate(world.obstacles):
            if isinstance(o, cfg.Box):
                markers.append(
                    self._box(
                        stamp,
                        frames.MAP,
                        "obstacles",
                        k,
                        (o.x, o.y, o.height / 2, o.yaw),
                        (o.size_x, o.size_y, o.height),
                        grey,
                    )
                )
            else:
                markers.append(
                    self._marker(
                        stamp,
                        frames.MAP,
                        "obstacles",
                        k,
                        _CYLINDER,
                        pose=self._pose(o.x, o.y, o.height / 2, 0.0),
                        scale=self._vector(2 * o.radius, 2 * o.radius, o.height),
                        color=self._color(grey),
                    )
                )
        array = self.types.make("visualization_msgs/msg/MarkerArray", markers=markers)
        return self._out(
            ros_topic(f"{self.keys.root}/map"), "visualization_msgs/msg/MarkerArray", array
        )
