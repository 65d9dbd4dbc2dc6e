"""Whole-body differential IK of the G1 with pink: feet, CoM, pelvis and torso upright, a
posture.

The IK integrates its own configuration (the *desired* robot, Pinocchio's q: free flyer
x y z, x y z w, then the joints), warm-started from tick to tick; the joint part is the
servos' target. Targets are world-frame poses (m); the feet are ankle-roll frames.
"""

from __future__ import annotations

import numpy as np
import pink
import pinocchio as pin
from pink.tasks import ComTask, FrameTask, PostureTask

from common.arrays import Array

FOOT_FRAMES = {"left": "left_ankle_roll_link", "right": "right_ankle_roll_link"}

SOLVER = "daqp"
"""The QP solver pink calls (qpsolvers' name)."""


class WholeBodyIK:
    """Pink tasks on one G1 configuration.

    Args:
        model: the G1's Pinocchio model (common.g1.pinocchio_model).
        q0: the start configuration; also the posture task's target.
        iterations: IK solves per tick, each integrating over a share of the tick.
    """

    def __init__(self, model: pin.Model, q0: Array, iterations: int = 2) -> None:
        self.model = model
        self.iterations = iterations
        self.config = pink.Configuration(model, model.createData(), q0.copy())
        self.feet = {
            s: FrameTask(f, position_cost=10.0, orientation_cost=10.0)
            for s, f in FOOT_FRAMES.items()
        }
        upright = pin.SE3(np.eye(3), np.zeros(3))
        self.pelvis = FrameTask("pelvis", position_cost=0.0, orientation_cost=2.0)
        self.pelvis.set_target(upright)
        self.torso = FrameTask("torso_link", position_cost=0.0, orientation_cost=2.0)
        self.torso.set_target(upright)
        self.com = ComTask(cost=10.0)
        self.posture = PostureTask(cost=1e-2)
        self.posture.set_target(q0.copy())
        self.tasks = [*self.feet.values(), self.pelvis, self.torso, self.com, self.posture]

    @property
    def q(self) -> Array:
        """The desired configuration now."""
        return self.config.q

    def set_heading(self, yaw: float) -> None:
        """Keep the pelvis and the torso upright at ``yaw`` (rad, world, about +z)."""
        heading = pin.SE3(pin.utils.rpyToMatrix(0.0, 0.0, yaw), np.zeros(3))
        self.pelvis.set_target(heading)
        self.torso.set_target(heading)

    def translate(self, offset: Array) -> None:
        """Move the desired configuration's base by ``offset`` (x, y, m, world); the joints
        stay."""
        q = self.config.q.copy()
        q[:2] += offset
        self.config.update(q)

    def converge(self, feet: dict[str, pin.SE3], com: Array, dt: float, n: int = 50) -> None:
        """Run ``n`` solves on fixed targets (before the first tick: a settled start)."""
        self._set(feet, com)
        for _ in range(n):
            v = pink.solve_ik(self.config, self.tasks, dt, solver=SOLVER, damping=1e-8)
            self.config.integrate_inplace(v, dt)

    def step(self, feet: dict[str, pin.SE3], com: Array, dt: float) -> Array:
        """Move the desired configuration toward the targets over one tick ``dt`` (s) and
        return it."""
        self._set(feet, com)
        for _ in range(self.iterations):
            v = pink.solve_ik(self.config, self.tasks, dt, solver=SOLVER, damping=1e-8)
            self.config.integrate_inplace(v, dt / self.iterations)
        return self.config.q.copy()

    def _set(self, feet: dict[str, pin.SE3], com: Array) -> None:
        for side, target in feet.items():
            self.feet[side].set_target(target)
        self.com.set_target(np.asarray(com, dtype=float))
