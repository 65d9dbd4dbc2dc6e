"""Ground truth of the MuJoCo state: each robot's CoM, hands, measured ZMP and support.

Everything is in the world frame, m, m/s, m/s² (gravity removed), N, N·m, rad:

- the measured ZMP (eq. A.7, :func:`zmp.measured_zmp`) of the torso, the body the legs
  carry, from its external wrench: the arms' forces at the shoulder force/torque sensors,
  and the pushes and obstacle contacts on the torso (``cfrc_ext``);
- the support polygon: the convex hull of the soles in contact;
- the normal force per foot: the support's load shared by the lever rule on the ZMP;
- the whole robot's CoM acceleration, mass-weighted over its bodies;
- the force the table exerts on the hands (constraint forces);
- the table's planar pose.

The measurements of one state are cached: the ZMP is computed once per tick and shared by
the sensors and the truth (:meth:`Measurements.clear` starts a new state), the support
polygon is recomputed only when a foot lands or lifts. Like the drive they work on plain
Python floats.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from common.config import Scenario
from common.geometry import foot_corners, wrap_angle
from common.messages import RobotTruth
from services.simulator.feet import FootPose
from services.simulator.scene import WorldIndex, base_addresses
from services.simulator.state import SIDES
from services.simulator.zmp import (
    Vec2,
    Vec3,
    convex_hull,
    cross,
    inside_polygon,
    measured_zmp,
    split_normal_force,
)


class Measurements:
    """The ground-truth measurements of the current MuJoCo state.

    Args:
        scenario: the run's configuration (gravity, feet size).
        model: the compiled scene.
        data: its state, read only (after mj_forward, mj_rnePostConstraint, mj_subtreeVel).
        index: the scene's element indices.
    """

    def __init__(
        self, scenario: Scenario, model: mujoco.MjModel, data: mujoco.MjData, index: WorldIndex
    ) -> None:
        self.scenario = scenario
        self.model = model
        self.data = data
        self.index = index
        self.g = scenario.model.g
        self._cache: dict[tuple[str, int], object] = {}
        """Measurements of the current state shared by sensors and truth; emptied by clear()."""
        self._base_qpos: dict[int, int] = {}
        """qpos address of each robot's x (y, yaw follow)."""
        self._robot_mass: dict[int, float] = {}
        """Mass of each robot's bodies (torso subtree), kg."""
        self._body_masses: dict[int, list[tuple[int, float]]] = {}
        """(body id, mass in kg) of each robot's bodies (constant: the payload is not one)."""
        self._hull_memo: dict[int, tuple[tuple[tuple[float, float, float], ...], list[Vec2]]] = {}
        """Last support polygon of each robot and the (x, y, yaw) of the feet it was made of."""
        for robot, ri in index.robots.items():
            self._base_qpos[robot], _, _ = base_addresses(ri)
            self._robot_mass[robot] = float(model.body_mass[ri.bodies].sum())
            self._body_masses[robot] = list(
                zip(ri.bodies.tolist(), model.body_mass[ri.bodies].tolist(), strict=True)
            )
        self._acc6 = np.zeros(6)
        """Output buffer of mj_objectAcceleration."""

    def clear(self) -> None:
        """Forget the cached measurements: the MuJoCo state changed (a tick, a slip, a reset)."""
        self._cache = {}

    def point_acc(self, body: int) -> Vec3:
        """Linear acceleration of a body's CoM, m/s², world, gravity removed."""
        res = self._acc6
        mujoco.mj_objectAcceleration(self.model, self.data, mujoco.mjtObj.mjOBJ_BODY, body, res, 0)
        ax, ay, az = res[3:6].tolist()
        return ax, ay, az - self.g

    def com_acc(self, robot: int) -> Vec3:
        """Acceleration of the whole robot's CoM (mass-weighted over its bodies), m/s², world,
        gravity removed."""
        m, d, res, g = self.model, self.data, self._acc6, self.g
        body = mujoco.mjtObj.mjOBJ_BODY
        object_acc = mujoco.mj_objectAcceleration
        sx = sy = sz = 0.0
        for b, mass in self._body_masses[robot]:  # as point_acc, inlined (11 bodies)
            object_acc(m, d, body, b, res, 0)
            _, _, _, ax, ay, az = res.tolist()
            sx, sy, sz = sx + mass * ax, sy + mass * ay, sz + mass * (az - g)
        total = self._robot_mass[robot]
        return sx / total, sy / total, sz / total

    def hand_force(self, robot: int) -> Vec3:
        """Sum of the forces the table exerts on the two hands, N, world (constraint forces)."""
        cfrc = self.data.cfrc_ext
        h_left, h_right = self.index.robots[robot].hands
        left, right = cfrc[h_left, 3:6].tolist(), cfrc[h_right, 3:6].tolist()
        return left[0] + right[0], left[1] + right[1], left[2] + right[2]

    def torso_wrench(self, robot: int) -> tuple[Vec3, Vec3]:
        """External force on the torso (N) and its moment about the torso CoM (N·m), world:
        F^ext and τ^ext of eq. A.7.

        The arms act through the shoulder force/torque sensors (site frame; MuJoCo reports the
        force the parent exerts on the child, so the force the arm exerts on the torso is minus
        the reading); contacts and pushes come from cfrc_ext.
        """
        m, d = self.model, self.data
        ri = self.index.robots[robot]
        cx, cy, cz = d.xipos[ri.torso].tolist()
        sd = d.sensordata
        fx = fy = fz = 0.0
        tx = ty = tz = 0.0
        sensors = zip(ri.shoulder_force, ri.shoulder_torque, ri.shoulder_sites, strict=True)
        for fa, ta, site in sensors:
            R = d.site_xmat[site].tolist()  # row-major 3×3, site → world
            f = _neg_rotate(R, sd[fa : fa + 3].tolist())
            tau = _neg_rotate(R, sd[ta : ta + 3].tolist())
            px, py, pz = d.site_xpos[site].tolist()
            mx, my, mz = cross((px - cx, py - cy, pz - cz), f)
            fx, fy, fz = fx + f[0], fy + f[1], fz + f[2]
            tx, ty, tz = tx + (tau[0] + mx), ty + (tau[1] + my), tz + (tau[2] + mz)
        # other external forces on the torso (push via xfrc_applied, obstacle contacts)
        rx, ry, rz = d.subtree_com[m.body_rootid[ri.torso]].tolist()
        ox_t, oy_t, oz_t, ox, oy, oz = d.cfrc_ext[ri.torso].tolist()
        mx, my, mz = cross((rx - cx, ry - cy, rz - cz), (ox, oy, oz))
        f_ext = (fx + ox, fy + oy, fz + oz)
        tau_ext = (tx + (ox_t + mx), ty + (oy_t + my), tz + (oz_t + mz))
        return f_ext, tau_ext

    def zmp(self, robot: int) -> tuple[Vec2, float]:
        """Measured ZMP (x, y), m, and f_n°, N (eq. A.7, see zmp.measured_zmp); cached."""
        key = ("zmp", robot)
        hit = self._cache.get(key)
        if hit is None:
            ri = self.index.robots[robot]
            f_ext, tau_ext = self.torso_wrench(robot)
            hit = self._cache[key] = measured_zmp(
                float(self.model.body_mass[ri.torso]),
                self.data.xipos[ri.torso].tolist(),
                self.point_acc(ri.torso),
                f_ext,
                tau_ext,
                self.g,
            )
        return hit  # type: ignore[return-value]

    def support(self, robot: int, feet: dict[str, FootPose]) -> list[Vec2]:
        """Convex hull of the soles of ``feet`` in contact, counter-clockwise, m, world.

        Memoized on the contact feet's poses: they change only when a foot lands or lifts.
        """
        key = tuple((f.x, f.y, f.yaw) for f in feet.values() if f.contact)
        memo = self._hull_memo.get(robot)
        if memo is not None and memo[0] == key:
            return memo[1]
        g = self.scenario.gait
        corners = [
            c for x, y, yaw in key for c in foot_corners(x, y, yaw, g.foot_length, g.foot_width)
        ]
        hull = convex_hull(corners)
        self._hull_memo[robot] = (key, hull)
        return hull

    def foot_forces(self, robot: int, feet: dict[str, FootPose]) -> dict[str, float]:
        """Noise-free normal force per foot, N: the support's load split by the lever rule."""
        zmp, f_n = self.zmp(robot)
        contact = [side for side in SIDES if feet[side].contact]
        shares = split_normal_force(-f_n, zmp, [(feet[s].x, feet[s].y) for s in contact])
        out = dict.fromkeys(SIDES, 0.0)
        out.update(zip(contact, shares, strict=True))
        return out

    def robot_truth(self, robot: int, feet: dict[str, FootPose]) -> RobotTruth:
        """Robot ``robot``'s ground truth, its feet being ``feet`` (world)."""
        d = self.data
        ri = self.index.robots[robot]
        zmp, _ = self.zmp(robot)
        hull = self.support(robot, feet)
        return RobotTruth(
            com=d.subtree_com[ri.torso].tolist(),
            com_vel=d.subtree_linvel[ri.torso].tolist(),
            com_acc=list(self.com_acc(robot)),
            yaw=wrap_angle(float(d.qpos[self._base_qpos[robot] + 2])),
            hands=d.site_xpos[list(ri.hand_sites)].tolist(),
            hand_force=list(self.hand_force(robot)),
            zmp=list(zmp),
            zmp_in_support=inside_polygon(zmp, hull),
            support_polygon=[list(p) for p in hull],
            feet=[[float(feet[s].x), float(feet[s].y), float(feet[s].yaw)] for s in SIDES],
        )

    def table_pose(self) -> list[float]:
        """The table's x, y (m) and yaw (rad), world (from its free joint's quaternion)."""
        tq = self.data.qpos[self.index.table_qpos : self.index.table_qpos + 7].tolist()
        w, x, y, z = tq[3:7]
        table_yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        return [tq[0], tq[1], table_yaw]


def _neg_rotate(R: list[float], v: list[float]) -> Vec3:
    """−R v for a row-major 3×3 matrix R (9 floats) and a 3-vector v."""
    x, y, z = v
    return (
        -(R[0] * x + R[1] * y + R[2] * z),
        -(R[3] * x + R[4] * y + R[5] * z),
        -(R[6] * x + R[7] * y + R[8] * z),
    )
