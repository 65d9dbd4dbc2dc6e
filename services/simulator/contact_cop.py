"""A humanoid's measured ZMP: the centre of pressure of its soles' contact forces.

On a flat floor (z = 0) the ZMP is the CoP: p = Σ f_z,i p_i / Σ f_z,i over the contact
points p_i (m, world) with vertical forces f_z,i (N). The support polygon is the convex hull
of the contact points (services.simulator.zmp.convex_hull). MuJoCo gives a box sole up to
four contact points, so a flat foot's polygon is its sole.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from services.simulator.zmp import Vec2, convex_hull


@dataclass(frozen=True)
class SoleContacts:
    """The contact points of a set of soles with the floor at one instant."""

    points: list[Vec2]
    """Contact points x, y, m, world."""
    forces: list[float]
    """Vertical force the floor exerts at each point, N (≥ 0)."""
    per_sole: dict[int, float]
    """Total vertical force per sole geom id, N (0 for a sole in the air)."""

    @property
    def total(self) -> float:
        """Total vertical ground reaction, N."""
        return float(sum(self.forces))

    def cop(self) -> Vec2 | None:
        """The centre of pressure, m, world; None with no load."""
        return centre_of_pressure(self.points, self.forces)

    def support_polygon(self) -> list[Vec2]:
        """Convex hull of the loaded contact points, counter-clockwise, m, world."""
        return convex_hull([p for p, f in zip(self.points, self.forces, strict=True) if f > 0.0])


def centre_of_pressure(points: Sequence[Sequence[float]], forces: Sequence[float]) -> Vec2 | None:
    """Σ f_i p_i / Σ f_i of points (m) with vertical forces (N); None when Σ f_i ≤ 0."""
    total = float(sum(forces))
    if total <= 0.0:
        return None
    x = sum(f * p[0] for p, f in zip(points, forces, strict=True)) / total
    y = sum(f * p[1] for p, f in zip(points, forces, strict=True)) / total
    return (float(x), float(y))


def sole_contacts(model: mujoco.MjModel, data: mujoco.MjData, soles: Sequence[int]) -> SoleContacts:
    """The contacts of the geoms ``soles`` in ``data`` (after mj_forward), world frame."""
    wanted = set(soles)
    points: list[Vec2] = []
    forces: list[float] = []
    per_sole = dict.fromkeys(soles, 0.0)
    wrench = np.zeros(6)
    for i in range(data.ncon):
        contact = data.contact[i]
        sole = contact.geom1 if contact.geom1 in wanted else contact.geom2
        if sole not in wanted:
            continue
        mujoco.mj_contactForce(model, data, i, wrench)
        # the contact frame's rows are its normal and tangents, in the world frame; the
        # force is what geom1 exerts on geom2 (the sign is that of the floor's push up)
        f_world = contact.frame.reshape(3, 3).T @ wrench[:3]
        fz = abs(float(f_world[2]))
        points.append((float(contact.pos[0]), float(contact.pos[1])))
        forces.append(fz)
        per_sole[sole] += fz
    return SoleContacts(points=points, forces=forces, per_sole=per_sole)
