"""How a tandem run looks in Rerun: one mapping for the live stream and the offline replay.

The scene, on the ``sim_time`` timeline:

- ``world/obstacles``, ``world/floor``: the scenario's map (static);
- ``world/robot{i}/base_link``: the robot's torso frame (at the CoM, yaw about z), moved by
  one ``Transform3D`` per truth; under it, logged once and static, the robot's geoms read
  from common/assets/robot.xml (:mod:`services.recorder.robot_geoms`): ``…/base_link/torso``,
  ``…/head``, ``…/l_forearm``, …;
- ``world/robot{i}/hands`` (points), ``…/feet`` (boxes), ``…/support`` (support polygon),
  ``…/zmp`` (measured ZMP on the floor), all in the world frame;
- ``world/table``; ``world/path`` (planned path); ``world/footsteps/robot{i}`` (upcoming steps);
- time series under ``plots/``, one subtree per scale so that each view's axis fits its
  quantities: ``plots/zmp/robot{i}`` (ZMP reference / predicted / measured, m, metres of the
  floor), ``plots/com_distance`` (the true CoM distance, ~0.8 m), ``plots/errors/pair``
  (RP_err along the carrying axis per robot and the MPC's Δx_c, mm-level, in m),
  ``plots/errors/zmp`` (the MPC's predicted minus reference ZMP per robot, m),
  ``plots/errors/com_tracking`` (each robot's estimated CoM off the reference its base
  holds, m), ``plots/fsm``, ``plots/mass`` (kg), ``plots/mpc`` (solve time, s);
- ``log/errors``: every ``…/error`` message as a text log.

:func:`blueprint` lays it out: the 3D scene and the error log left; right, three rows of
plots: where things are (ZMP per robot, CoM distance), how far off they are (the errors),
and how the controllers fare (FSM state, mass, MPC solve time). :func:`open_stream
<services.recorder.rerun_sink.open_stream>` sends it with every recording, live or replayed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import rerun as rr
import rerun.blueprint as rrb

from common import config as cfg
from common import messages as m
from common.keys import Keys
from services.recorder.robot_geoms import Geom, robot_geoms

TORSO_HALF = (0.05, 0.14, 0.12)
"""Half extents of the torso box the Foxglove and ROS 2 markers draw at the CoM, m."""
COLORS = {1: (66, 135, 245), 2: (245, 130, 48)}


def _yaw_rotation(yaw: float) -> rr.RotationAxisAngle:
    return rr.RotationAxisAngle(axis=(0.0, 0.0, 1.0), radians=yaw)


def base_link(robot: int) -> str:
    """The entity of robot ``robot``'s torso frame: its geoms hang under it."""
    return f"world/robot{robot}/base_link"


def blueprint() -> rrb.Blueprint:
    """The viewer's layout: every time-series view has its own origin under ``plots/``, so
    quantities of different scale never share an axis."""

    def plot(name: str, origin: str) -> rrb.TimeSeriesView:
        return rrb.TimeSeriesView(name=name, origin=origin)

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(name="scene", origin="world"),
                rrb.TextLogView(name="errors", origin="log"),
                row_shares=[4, 1],
            ),
            rrb.Vertical(
                rrb.Horizontal(
                    plot("ZMP robot 1 (m)", "plots/zmp/robot1"),
                    plot("ZMP robot 2 (m)", "plots/zmp/robot2"),
                    plot("CoM distance (m)", "plots/com_distance"),
                    name="where",
                ),
                rrb.Horizontal(
                    plot("RP_err and Δx_c (m)", "plots/errors/pair"),
                    plot("ZMP error (m)", "plots/errors/zmp"),
                    plot("CoM tracking error (m)", "plots/errors/com_tracking"),
                    name="errors",
                ),
                rrb.Horizontal(
                    plot("FSM state", "plots/fsm"),
                    plot("mass (kg)", "plots/mass"),
                    plot("MPC solve time (s)", "plots/mpc"),
                    name="controllers",
                ),
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


def log_geom(rec: rr.RecordingStream, path: str, geom: Geom, color: tuple[int, int, int]) -> None:
    """One MJCF geom, static at ``path``: its pose in the parent frame as the entity's
    transform, its shape centred on the entity's origin (MuJoCo's convention)."""
    a, b, c = geom.size
    if geom.kind == "box":
        shape: rr.AsComponents = rr.Boxes3D(
            half_sizes=[(a, b, c)], colors=[color], fill_mode="solid"
        )
    elif geom.kind in ("sphere", "ellipsoid"):
        semi = (a, a, a) if geom.kind == "sphere" else (a, b, c)
        shape = rr.Ellipsoids3D(half_sizes=[semi], colors=[color], fill_mode="solid")
    elif geom.kind == "capsule":  # Rerun's starts at the origin, MuJoCo's is centred on it
        shape = rr.Capsules3D(
            lengths=[2 * b], radii=[a], translations=[(0.0, 0.0, -b)], colors=[color]
        )
    else:
        shape = rr.Cylinders3D(lengths=[2 * b], radii=[a], colors=[color], fill_mode="solid")
    pose = rr.Transform3D(translation=geom.pos, quaternion=geom.quat)
    rec.log(path, pose, shape, static=True)


def com_tracking_error(com: Sequence[float], reference: Sequence[float]) -> float:
    """How far the estimated CoM (x, y, m, world) is from the reference its base holds, m."""
    return math.hypot(com[0] - reference[0], com[1] - reference[1])


def zmp_error(
    pred: Sequence[Sequence[float]], ref: Sequence[Sequence[float]], robot: int
) -> float | None:
    """Robot ``robot``'s predicted minus reference ZMP at the horizon's first sample, along
    the carrying axis, m; None when the plan has no such series."""
    if len(pred) >= robot and len(ref) >= robot and pred[robot - 1] and ref[robot - 1]:
        return pred[robot - 1][0] - ref[robot - 1][0]
    return None


class RerunMapper:
    """Logs decoded tandem messages to one Rerun recording stream."""

    def __init__(self, stream: rr.RecordingStream, keys: Keys | None = None) -> None:
        self.rec = stream
        self.keys = keys or Keys()
        self._mass_shares: dict[int, tuple[int, float]] = {}
        """Each robot's newest (tick, mass share)."""
        self.log_robots()

    # -- static scene ------------------------------------------------------------------------

    def log_robots(self) -> None:
        """Both robots' geoms from the MJCF, static, under their ``base_link`` entities."""
        for i in (1, 2):
            for geom in robot_geoms():
                log_geom(self.rec, f"{base_link(i)}/{geom.name}", geom, COLORS[i])

    def log_scenario(self, scenario: cfg.Scenario) -> None:
        world = scenario.world
        self.rec.log(
            "world/floor",
            rr.Boxes3D(
                centers=[(world.size_x / 2, world.size_y / 2, -0.005)],
                half_sizes=[(world.size_x / 2, world.size_y / 2, 0.005)],
                colors=[(200, 200, 200)],
            ),
            static=True,
        )
        boxes = [o for o in world.obstacles if isinstance(o, cfg.Box)]
        cylinders = [o for o in world.obstacles if isinstance(o, cfg.Cylinder)]
        if boxes:
            self.rec.log(
                "world/obstacles/boxes",
                rr.Boxes3D(
                    centers=[(b.x, b.y, b.height / 2) for b in boxes],
                    half_sizes=[(b.size_x / 2, b.size_y / 2, b.height / 2) for b in boxes],
                    rotation_axis_angles=[_yaw_rotation(b.yaw) for b in boxes],
                    colors=[(120, 120, 120)],
                    fill_mode="solid",
                ),
                static=True,
            )
        if cylinders:
            self.rec.log(
                "world/obstacles/cylinders",
                rr.Cylinders3D(
                    centers=[(c.x, c.y, c.height / 2) for c in cylinders],
                    radii=[c.radius for c in cylinders],
                    lengths=[c.height for c in cylinders],
                    colors=[(120, 120, 120)],
                    fill_mode="solid",
                ),
                static=True,
            )
        if world.goal is not None:
            self._log_goal(world.goal.x, world.goal.y)

    def _log_goal(self, x: float, y: float) -> None:
        self.rec.log(
            "world/goal", rr.Points3D([(x, y, 0.01)], radii=[0.04], colors=[(40, 200, 80)])
        )

    # -- per message -------------------------------------------------------------------------

    def log(self, key: str, msg: m.Message) -> None:
        """Log one message received on ``key``."""
        header = getattr(msg, "header", None)
        if header is not None:
            self.rec.set_time("sim_time", duration=header.stamp)
        handler = _HANDLERS.get(type(msg))
        if handler is not None:
            handler(self, key, msg)

    def _truth(self, _key: str, msg: m.Truth) -> None:
        for i, robot in enumerate(msg.robots, start=1):
            base = f"world/robot{i}"
            self.rec.log(
                base_link(i),
                rr.Transform3D(translation=robot.com, rotation_axis_angle=_yaw_rotation(robot.yaw)),
            )
            self.rec.log(f"{base}/hands", rr.Points3D(robot.hands, radii=[0.015]))
            self.rec.log(
                f"{base}/feet",
                rr.Boxes3D(
                    centers=[(f[0], f[1], 0.005) for f in robot.feet],
                    half_sizes=[(0.08, 0.044, 0.005)],
                    rotation_axis_angles=[_yaw_rotation(f[2]) for f in robot.feet],
                    colors=[COLORS[i]],
                ),
            )
            if robot.support_polygon:
                ring = [
                    (p[0], p[1], 0.002) for p in [*robot.support_polygon, robot.support_polygon[0]]
                ]
                self.rec.log(f"{base}/support", rr.LineStrips3D([ring], colors=[COLORS[i]]))
            self.rec.log(
                f"{base}/zmp",
                rr.Points3D(
                    [(robot.zmp[0], robot.zmp[1], 0.003)],
                    radii=[0.01],
                    colors=[(0, 200, 0) if robot.zmp_in_support else (230, 0, 0)],
                ),
            )
            self.rec.log(f"plots/zmp/robot{i}/measured_x", rr.Scalars(robot.zmp[0]))
            self.rec.log(f"plots/zmp/robot{i}/measured_y", rr.Scalars(robot.zmp[1]))
        tx, ty, tyaw = msg.table
        self.rec.log(
            "world/table",
            rr.Boxes3D(
                centers=[(tx, ty, 0.25)],
                half_sizes=[(0.3, 0.1, 0.01)],
                rotation_axis_angles=[_yaw_rotation(tyaw)],
                colors=[(150, 100, 60)],
                fill_mode="solid",
            ),
        )
        c1, c2 = msg.robots[0].com, msg.robots[1].com
        self.rec.log(
            "plots/com_distance/true", rr.Scalars(math.hypot(c2[0] - c1[0], c2[1] - c1[1]))
        )
        self.rec.log("plots/mass/true", rr.Scalars(msg.carried_mass))

    def _state(self, _key: str, msg: m.RobotState) -> None:
        self.rec.log(f"plots/fsm/robot{msg.robot}", rr.Scalars(msg.fsm_state))
        self.rec.log(f"plots/errors/pair/rp_err_robot{msg.robot}", rr.Scalars(msg.rp_error[0]))
        if msg.com_reference is not None:
            self.rec.log(
                f"plots/errors/com_tracking/robot{msg.robot}",
                rr.Scalars(com_tracking_error(msg.com, msg.com_reference)),
            )
        self.rec.log(f"plots/mass/share_robot{msg.robot}", rr.Scalars(msg.mass_share))
        # The pair's estimate (both robots' eq. 29 shares summed) once per tick, when both are in.
        self._mass_shares[msg.robot] = (msg.header.tick, msg.mass_share)
        other = self._mass_shares.get(2 if msg.robot == 1 else 1)
        if other is not None and other[0] == msg.header.tick:
            self.rec.log("plots/mass/estimated", rr.Scalars(msg.mass_share + other[1]))

    def _plan(self, _key: str, msg: m.MpcPlan) -> None:
        for i in (1, 2):
            if len(msg.zmp_ref) >= i and msg.zmp_ref[i - 1]:
                self.rec.log(f"plots/zmp/robot{i}/reference", rr.Scalars(msg.zmp_ref[i - 1][0]))
            if len(msg.zmp_pred) >= i and msg.zmp_pred[i - 1]:
                self.rec.log(f"plots/zmp/robot{i}/predicted", rr.Scalars(msg.zmp_pred[i - 1][0]))
            error = zmp_error(msg.zmp_pred, msg.zmp_ref, i)
            if error is not None:
                self.rec.log(f"plots/errors/zmp/robot{i}", rr.Scalars(error))
        self.rec.log("plots/mpc/solve_time", rr.Scalars(msg.solve_time_s))
        self.rec.log("plots/mass/mpc_model", rr.Scalars(msg.mass))
        self.rec.log("plots/errors/pair/delta_xc", rr.Scalars(msg.delta_xc))

    def _path(self, _key: str, msg: m.Path) -> None:
        self.rec.log(
            "world/path",
            rr.LineStrips3D([[(p[0], p[1], 0.01) for p in msg.poses]], colors=[(40, 200, 80)]),
        )
        self._log_goal(msg.goal.x, msg.goal.y)

    def _footsteps(self, _key: str, msg: m.Footsteps) -> None:
        self.rec.log(
            f"world/footsteps/robot{msg.robot}",
            rr.Boxes3D(
                centers=[(s.x, s.y, 0.001) for s in msg.steps],
                half_sizes=[(0.08, 0.044, 0.001)],
                rotation_axis_angles=[_yaw_rotation(s.yaw) for s in msg.steps],
                colors=[(*COLORS[msg.robot], 90)],
            ),
        )

    def _planner_footsteps(self, key: str, msg: m.PlannerFootsteps) -> None:
        for robot in msg.robots:
            self.rec.log(
                f"world/nominal_footsteps/robot{robot.robot}",
                rr.Points3D([(s.x, s.y, 0.001) for s in robot.steps], radii=[0.01]),
            )

    def _error(self, _key: str, msg: m.Error) -> None:
        self.rec.log(
            "log/errors", rr.TextLog(f"{msg.service} {msg.key}: {msg.reason}", level="WARN")
        )


_HANDLERS = {
    m.Truth: RerunMapper._truth,
    m.RobotState: RerunMapper._state,
    m.MpcPlan: RerunMapper._plan,
    m.Path: RerunMapper._path,
    m.Footsteps: RerunMapper._footsteps,
    m.PlannerFootsteps: RerunMapper._planner_footsteps,
    m.Error: RerunMapper._error,
}
