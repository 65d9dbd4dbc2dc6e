"""The G1's Pinocchio model, from the same URDF as the simulator's (common.g1.source).

A free-flyer root joint (``root_joint``) on the pelvis: q = [x y z, qx qy qz qw, 29 joint
angles] (m, unit quaternion x y z w, rad), v = [pelvis linear and angular velocity in the
pelvis frame, 29 joint rates]. The fixed links (IMU, hands, head) are frames of their
parent joint; the mass (33.34 kg) is the same as MuJoCo's.
"""

from __future__ import annotations

import functools

import pinocchio as pin

from common.g1.source import urdf_path


@functools.cache
def pinocchio_model() -> pin.Model:
    """The G1 with a free-flyer root (read-only: ``pin.Model(model)`` copies it)."""
    return pin.buildModelFromUrdf(str(urdf_path()), pin.JointModelFreeFlyer())
