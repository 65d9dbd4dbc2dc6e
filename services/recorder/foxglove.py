"""The run as Foxglove well-known schemas (protobuf), so Foxglove's 3D panel shows the scene.

Topics (every timestamp is run time, :mod:`services.recorder.timeline`; frames are
:mod:`services.recorder.frames`):

- ``/foxglove/tf`` (``foxglove.FrameTransforms``): ``map → robot_{i}/odom →
  robot_{i}/base_link`` and ``map → table``, from each ``sim/truth`` and the robots' latest
  ``state``;
- ``/foxglove/scene`` (``foxglove.SceneUpdate``): each torso (a cube at its base_link),
  hands, feet, support polygon and measured ZMP (green inside the support, red outside),
  the table, from each ``sim/truth``;
- ``/foxglove/map`` (``foxglove.SceneUpdate``): the floor and the obstacles, at the start of
  every file (so a viewer that opens any segment, or seeks, has them);
- ``/foxglove/plan`` (``foxglove.SceneUpdate``): the planned path and each robot's
  upcoming footsteps;
- ``/foxglove/robot_{i}/pose`` (``foxglove.PoseInFrame``): the true torso pose in ``map``
  (the robot's own estimate is ``odom → base_link`` in the TF);
- ``/foxglove/log`` (``foxglove.Log``): every service's log lines (``<root>/<service>/log``)
  and every refused input (``…/error``, as warnings).

Sizes in m, angles in rad; colours RGBA in [0, 1].
"""

from __future__ import annotations

import math
from collections.abc import Iterable

from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.CubePrimitive_pb2 import CubePrimitive
from foxglove_schemas_protobuf.CylinderPrimitive_pb2 import CylinderPrimitive
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.LinePrimitive_pb2 import LinePrimitive
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.Point3_pb2 import Point3
from foxglove_schemas_protobuf.Pose_pb2 import Pose
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from foxglove_schemas_protobuf.SpherePrimitive_pb2 import SpherePrimitive
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3
from google.protobuf.descriptor_pb2 import FileDescriptorSet
from google.protobuf.timestamp_pb2 import Timestamp

from common import config as cfg
from common import messages as m
from common.keys import Keys
from services.recorder import frames
from services.recorder.extra import Derived
from services.recorder.rerun_mapping import COLORS, TORSO_HALF

FOOT_SIZE = (0.16, 0.088, 0.01)
"""A foot's box, m (the rerun scene's)."""
TABLE_SIZE = (0.6, 0.2, 0.02)
"""The table top drawn, m."""
_LEVELS = {"debug": Log.DEBUG, "info": Log.INFO, "warning": Log.WARNING, "error": Log.ERROR}
_TYPES = (FrameTransforms, SceneUpdate, PoseInFrame, Log)


def file_descriptor_set(message_class: type) -> bytes:
    """The schema data Foxglove expects: the FileDescriptorSet of the type and its imports."""
    fds = FileDescriptorSet()
    seen: set[str] = set()

    def add(fd) -> None:  # noqa: ANN001 — a protobuf FileDescriptor
        for dep in fd.dependencies:
            if dep.name not in seen:
                seen.add(dep.name)
                add(dep)
        fd.CopyToProto(fds.file.add())

    add(message_class.DESCRIPTOR.file)
    return fds.SerializeToString()


def _stamp(t_ns: int) -> Timestamp:
    return Timestamp(seconds=t_ns // 1_000_000_000, nanos=t_ns % 1_000_000_000)


def _rgba(rgb: tuple[int, ...], alpha: float = 1.0) -> Color:
    return Color(r=rgb[0] / 255, g=rgb[1] / 255, b=rgb[2] / 255, a=alpha)


def _pose(x: float, y: float, z: float, yaw: float) -> Pose:
    qx, qy, qz, qw = frames.Transform("", "", x, y, z, yaw).quaternion()
    return Pose(position=Vector3(x=x, y=y, z=z), orientation=Quaternion(x=qx, y=qy, z=qz, w=qw))


def _cube(x: float, y: float, z: float, yaw: float, size: tuple, color: Color) -> CubePrimitive:
    return CubePrimitive(
        pose=_pose(x, y, z, yaw), size=Vector3(x=size[0], y=size[1], z=size[2]), color=color
    )


def _set_yaw(q: Quaternion, yaw: float) -> None:
    q.x, q.y, q.z, q.w = 0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)


def _set_pose(pose: Pose, x: float, y: float, z: float, yaw: float) -> None:
    pose.position.x, pose.position.y, pose.position.z = x, y, z
    _set_yaw(pose.orientation, yaw)


_IN = _rgba((0, 200, 0))
"""The ZMP inside the support polygon."""
_OUT = _rgba((230, 0, 0))
"""The ZMP outside it."""


class _TruthTemplates:
    """The messages one ``sim/truth`` fills: TF, the scene, the true poses."""

    def __init__(self, robots: int) -> None:
        self.tf = FrameTransforms(transforms=[FrameTransform() for _ in range(2 * robots + 1)])
        self.scene = SceneUpdate()
        self.feet: list[SceneEntity] = []
        self.zmp: list[SceneEntity] = []
        self.poses = [PoseInFrame(frame_id=frames.MAP) for _ in range(robots)]
        for i in range(1, robots + 1):
            color = _rgba(COLORS[i])
            size = tuple(2 * h for h in TORSO_HALF)
            self.scene.entities.add(
                frame_id=frames.base_link(i),
                id=f"robot_{i}/torso",
                frame_locked=True,
                cubes=[_cube(0, 0, 0, 0, size, color)],
            )
            hand = Vector3(x=0.03, y=0.03, z=0.03)
            self.feet.append(
                self.scene.entities.add(
                    frame_id=frames.MAP,
                    id=f"robot_{i}/feet",
                    cubes=[_cube(0, 0, 0, 0, FOOT_SIZE, color) for _ in range(2)],
                    spheres=[SpherePrimitive(size=hand, color=color) for _ in range(2)],
                )
            )
            self.zmp.append(
                self.scene.entities.add(
                    frame_id=frames.MAP,
                    id=f"robot_{i}/zmp",
                    spheres=[SpherePrimitive(size=Vector3(x=0.02, y=0.02, z=0.02))],
                    lines=[
                        LinePrimitive(
                            type=LinePrimitive.LINE_LOOP,
                            pose=_pose(0, 0, 0, 0),
                            thickness=0.005,
                            color=color,
                        )
                    ],
                )
            )
        self.scene.entities.add(
            frame_id=frames.TABLE,
            id="table",
            frame_locked=True,
            cubes=[_cube(0, 0, frames.TABLE_HEIGHT, 0, TABLE_SIZE, _rgba((150, 100, 60)))],
        )


class FoxgloveChannels:
    """:class:`~services.recorder.extra.ExtraChannels` in Foxglove's protobuf schemas."""

    name = "foxglove"
    schema_encoding = "protobuf"
    message_encoding = "protobuf"
    kinds = frozenset({m.Truth, m.RobotState, m.Path, m.Footsteps, m.LogLine, m.Error, m.Clock})

    def __init__(self, keys: Keys, scenario: cfg.Scenario | None = None) -> None:
        self.keys = keys
        self.scenario = scenario
        self._schemas = {t.DESCRIPTOR.full_name: file_descriptor_set(t) for t in _TYPES}
        self._estimates: dict[int, m.RobotState] = {}
        self._map_due = True
        self._templates: _TruthTemplates | None = None

    def schema(self, name: str) -> bytes:
        return self._schemas[name]

    def on_file(self) -> None:
        self._map_due = True

    def derive(self, key: str, msg: m.Message, log_time_ns: int) -> Iterable[Derived]:
        out: list[Derived] = []
        if self._map_due and self.scenario is not None:
            self._map_due = False
            out.append(self._msg("/foxglove/map", self.map_scene(log_time_ns)))
        if isinstance(msg, m.Truth):
            out += self._truth(msg, log_time_ns)
        elif isinstance(msg, m.RobotState):
            self._estimates[msg.robot] = msg  # odom → base_link of the next truth's TF
        elif isinstance(msg, m.Path):
            out.append(self._msg("/foxglove/plan", self._path(msg, log_time_ns)))
        elif isinstance(msg, m.Footsteps):
            out.append(self._msg("/foxglove/plan", self._footsteps(msg, log_time_ns)))
        elif isinstance(msg, m.LogLine):
            log = Log(
                timestamp=_stamp(log_time_ns),
                level=_LEVELS[msg.level],
                message=msg.line,
                name=msg.header.sender,
            )
            out.append(self._msg("/foxglove/log", log))
        elif isinstance(msg, m.Error):
            log = Log(
                timestamp=_stamp(log_time_ns),
                level=Log.WARNING,
                message=f"refused {msg.key}: {msg.reason}",
                name=msg.service,
            )
            out.append(self._msg("/foxglove/log", log))
        return out

    @staticmethod
    def _msg(topic: str, proto: object) -> Derived:
        return Derived(topic, proto.DESCRIPTOR.full_name, proto.SerializeToString())

    # -- per message -------------------------------------------------------------------------

    def _truth(self, msg: m.Truth, t_ns: int) -> list[Derived]:
        """TF, the scene and the true poses: templates filled in place (constructing
        protobuf messages costs some 50 times more than setting their fields)."""
        if self._templates is None:
            self._templates = _TruthTemplates(len(msg.robots))
        tpl = self._templates
        seconds, nanos = t_ns // 1_000_000_000, t_ns % 1_000_000_000
        for t, ft in zip(frames.transforms(msg, self._estimates), tpl.tf.transforms, strict=True):
            ft.timestamp.seconds, ft.timestamp.nanos = seconds, nanos
            ft.parent_frame_id, ft.child_frame_id = t.parent, t.child
            ft.translation.x, ft.translation.y, ft.translation.z = t.x, t.y, t.z
            _set_yaw(ft.rotation, t.yaw)
        for entity in tpl.scene.entities:
            entity.timestamp.seconds, entity.timestamp.nanos = seconds, nanos
        out = [self._msg("/foxglove/tf", tpl.tf)]
        for i, robot in enumerate(msg.robots, start=1):
            feet = tpl.feet[i - 1]
            for cube, f in zip(feet.cubes, robot.feet, strict=False):
                _set_pose(cube.pose, f[0], f[1], 0.005, f[2])
            for sphere, h in zip(feet.spheres, robot.hands, strict=False):
                _set_pose(sphere.pose, h[0], h[1], h[2], 0.0)
            zmp = tpl.zmp[i - 1]
            _set_pose(zmp.spheres[0].pose, robot.zmp[0], robot.zmp[1], 0.003, 0.0)
            zmp.spheres[0].color.CopyFrom(_IN if robot.zmp_in_support else _OUT)
            ring = zmp.lines[0].points
            del ring[:]
            for q in robot.support_polygon:
                ring.add(x=q[0], y=q[1], z=0.002)
            pose = tpl.poses[i - 1]
            pose.timestamp.seconds, pose.timestamp.nanos = seconds, nanos
            _set_pose(pose.pose, robot.com[0], robot.com[1], robot.com[2], robot.yaw)
            out.append(self._msg(f"/foxglove/robot_{i}/pose", pose))
        out.append(self._msg("/foxglove/scene", tpl.scene))
        return out

    def _path(self, msg: m.Path, t_ns: int) -> SceneUpdate:
        line = LinePrimitive(
            type=LinePrimitive.LINE_STRIP,
            pose=_pose(0, 0, 0, 0),
            thickness=0.01,
            points=[Point3(x=p[0], y=p[1], z=0.01) for p in msg.poses],
            color=_rgba((40, 200, 80)),
        )
        entity = SceneEntity(timestamp=_stamp(t_ns), frame_id=frames.MAP, id="path", lines=[line])
        return SceneUpdate(entities=[entity])

    def _footsteps(self, msg: m.Footsteps, t_ns: int) -> SceneUpdate:
        color = _rgba(COLORS[msg.robot], 0.35)
        size = (FOOT_SIZE[0], FOOT_SIZE[1], 0.002)
        entity = SceneEntity(
            timestamp=_stamp(t_ns),
            frame_id=frames.MAP,
            id=f"robot_{msg.robot}/footsteps",
            cubes=[_cube(s.x, s.y, 0.001, s.yaw, size, color) for s in msg.steps[:200]],
        )
        return SceneUpdate(entities=[entity])

    def map_scene(self, t_ns: int) -> SceneUpdate:
        """The floor and the obstacles (world frame ``map``)."""
        assert self.scenario is not None
        world = self.scenario.world
        grey = _rgba((120, 120, 120))
        entity = SceneEntity(
            timestamp=_stamp(t_ns),
            frame_id=frames.MAP,
            id="map",
            cubes=[
                _cube(
                    world.size_x / 2,
                    world.size_y / 2,
                    -0.005,
                    0,
                    (world.size_x, world.size_y, 0.01),
                    _rgba((200, 200, 200)),
                ),
                *(
                    _cube(o.x, o.y, o.height / 2, o.yaw, (o.size_x, o.size_y, o.height), grey)
                    for o in world.obstacles
                    if isinstance(o, cfg.Box)
                ),
            ],
            cylinders=[
                CylinderPrimitive(
                    pose=_pose(o.x, o.y, o.height / 2, 0),
                    size=Vector3(x=2 * o.radius, y=2 * o.radius, z=o.height),
                    bottom_scale=1.0,
                    top_scale=1.0,
                    color=grey,
                )
                for o in world.obstacles
                if isinstance(o, cfg.Cylinder)
            ],
        )
        return SceneUpdate(entities=[entity])
