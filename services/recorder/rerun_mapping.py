"""How a tandem run looks in Rerun: one mapping for the live stream and the offline replay.

The scene, on the ``sim_time`` timeline:

- ``world/obstacles``, ``world/floor``: the scenario's map (static);
- ``world/robot{i}/torso`` (box at the CoM), ``…/hands`` (points), ``…/feet`` (boxes),
  ``…/support`` (support polygon), ``…/zmp`` (measured ZMP on the floor);
- ``world/table``; ``world/path`` (planned path); ``world/footsteps/robot{i}`` (upcoming steps);
- time series under ``plots/``: ZMP reference / predicted / measured per robot, the CoM
  distance, the FSM state, estimated vs true mass, and the MPC solve time;
- ``log/errors``: every ``…/error`` message as a text log.

:func:`blueprint` lays it out: the 3D scene left, the plots stacked right.
"""

from __future__ import annotations

import math

import rerun as rr
import rerun.blueprint as rrb

from common import config as cfg
from common import messages as m
from common.keys import Keys

TORSO_HALF = (0.05, 0.14, 0.12)
"""Half extents of the torso box drawn at the CoM, m (Nao-sized)."""
COLORS = {1: (66, 135, 245), 2: (245, 130, 48)}


def _yaw_rotation(yaw: float) -> rr.RotationAxisAngle:
    return rr.RotationAxisAngle(axis=(0.0, 0.0, 1.0), radians=yaw)


def blueprint() -> rrb.Blueprint:
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(name="scene", origin="world"),
                rrb.TextLogView(name="errors", origin="log"),
                row_shares=[4, 1],
            ),
            rrb.Vertical(
                rrb.TimeSeriesView(name="ZMP robot 1 (m)", origin="plots/zmp/robot1"),
                rrb.TimeSeriesView(name="ZMP robot 2 (m)", origin="plots/zmp/robot2"),
                rrb.TimeSeriesView(name="CoM distance (m)", origin="plots/com_distance"),
                rrb.TimeSeriesView(name="FSM state", origin="plots/fsm"),
                rrb.TimeSeriesView(name="mass (kg)", origin="plots/mass"),
                rrb.TimeSeriesView(name="MPC solve time (s)", origin="plots/mpc"),
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


class RerunMapper:
    """Logs decoded tandem messages to one Rerun recording stream."""

    def __init__(self, stream: rr.RecordingStream, keys: Keys | None = None) -> None:
        self.rec = stream
        self.keys = keys or Keys()
        self._mass_shares: dict[int, tuple[int, float]] = {}
        """Each robot's newest (tick, mass share)."""

    # -- static scene ------------------------------------------------------------------------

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
                f"{base}/torso",
                rr.Boxes3D(
                    centers=[robot.com],
                    half_sizes=[TORSO_HALF],
                    rotation_axis_angles=[_yaw_rotation(robot.yaw)],
                    colors=[COLORS[i]],
                    fill_mode="solid",
                ),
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
        self.rec.log(f"plots/com_distance/rp_error_robot{msg.robot}", rr.Scalars(msg.rp_error[0]))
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
        self.rec.log("plots/mpc/solve_time", rr.Scalars(msg.solve_time_s))
        self.rec.log("plots/mass/mpc_model", rr.Scalars(msg.mass))
        self.rec.log("plots/com_distance/delta_xc", rr.Scalars(msg.delta_xc))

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
