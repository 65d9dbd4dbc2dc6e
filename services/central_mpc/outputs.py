"""What the central MPC outputs each tick: a CoM command per robot and the plan of the solve.

Plain data (no bus): :class:`ComCommand` and :class:`PlanData` turn into the ``ComCmd`` and
``MpcPlan`` messages with ``to_message``. Positions are m, world frame; the plan's series run
along the carrying axis in each robot's own (odometric) frame.
"""

from __future__ import annotations

from dataclasses import dataclass

from common import messages as msg
from common.arrays import Array
from services.central_mpc.qp import AxisSolution


@dataclass(frozen=True)
class ComCommand:
    """CoM command of one robot for the next tick, world frame."""

    robot: int
    com: Array
    """x, y, m."""
    com_vel: Array
    """m/s."""
    com_acc: Array
    """m/s²."""
    yaw: float
    """Torso heading to hold, rad (robot 1 faces θ, robot 2 faces θ + π)."""
    safe_stop: bool = False
    rest_delta_xc: float | None = None
    """Δx_c* of the MPC's model at this command, m (:attr:`CentralMpc.rest_delta_xc`)."""
    step_offset: Array | None = None
    """x, y offset of this robot's coming steps that undoes the separation offset δ, m,
    world (:func:`~services.central_mpc.separation.step_offsets`)."""

    def to_message(self, header: msg.Header) -> msg.ComCmd:
        return msg.ComCmd(
            header=header,
            robot=self.robot,
            com=self.com.tolist(),
            com_vel=self.com_vel.tolist(),
            com_acc=self.com_acc.tolist(),
            yaw=self.yaw,
            safe_stop=self.safe_stop,
            rest_delta_xc=self.rest_delta_xc,
            step_offset=None if self.step_offset is None else self.step_offset.tolist(),
        )


@dataclass(frozen=True)
class PlanData:
    """The horizon of one tick along the carrying axis (what ``MpcPlan`` carries)."""

    com_pred: Array
    """2×N predicted CoM along the axis, robot 1 then 2, m (axis frame, world origin)."""
    zmp_pred: Array
    """2×N predicted ZMP, m."""
    zmp_ref: Array
    """2×N ZMP reference, m."""
    delta_xc: float
    """Δx_c = x_c2 − x_c1 − L now, m."""
    solve_time_s: float
    """Both axes, s."""
    status: str
    mass: float
    """Carried mass the model uses, kg."""
    theta: float
    """Carrying-axis heading, rad."""
    safe_stop: bool = False
    lateral: AxisSolution | None = None
    sagittal: AxisSolution | None = None

    def to_message(self, header: msg.Header) -> msg.MpcPlan:
        return msg.MpcPlan(
            header=header,
            com_pred=self.com_pred.tolist(),
            zmp_pred=self.zmp_pred.tolist(),
            zmp_ref=self.zmp_ref.tolist(),
            delta_xc=float(self.delta_xc),
            solve_time_s=self.solve_time_s,
            status=self.status,
            mass=self.mass,
            safe_stop=self.safe_stop,
        )


@dataclass(frozen=True)
class ControlOutput:
    commands: tuple[ComCommand, ComCommand]
    plan: PlanData
