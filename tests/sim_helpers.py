"""Shared builders for the simulator tests (plain functions, no fixtures)."""

from __future__ import annotations

from common.config import load_scenario
from common.messages import ArmCmd, ComCmd, Footstep, header
from services.simulator.sim import SimWorld


def default_world() -> SimWorld:
    return SimWorld(load_scenario())


def start_poses(world: SimWorld) -> dict[int, tuple[float, float, float]]:
    """Each robot's CoM x, y (m) and torso yaw (rad) as the world starts (at rest)."""
    robots = world.truth().robots
    return {r: (robots[r - 1].com[0], robots[r - 1].com[1], robots[r - 1].yaw) for r in (1, 2)}


def com_cmd(
    world: SimWorld,
    robot: int,
    x: float,
    y: float,
    yaw: float,
    vx: float = 0.0,
    vy: float = 0.0,
    ax: float = 0.0,
    ay: float = 0.0,
) -> ComCmd:
    return ComCmd(
        header=header(world.time, world.tick, "central_mpc", world.tick),
        robot=robot,
        com=[x, y],
        com_vel=[vx, vy],
        com_acc=[ax, ay],
        yaw=yaw,
    )


def arm_cmd(world: SimWorld, robot: int, targets: dict[str, float]) -> ArmCmd:
    return ArmCmd(
        header=header(world.time, world.tick, f"robot_agent.{robot}", world.tick),
        robot=robot,
        joint_targets=targets,
    )


def pace_steps(
    x0: float,
    y0: float,
    yaw: float,
    n: int,
    length: float,
    t0: float,
    duration: float,
    ds_ratio: float,
    separation: float,
) -> list[Footstep]:
    """A simple pace gait along +x: both feet of one side... alternate left/right supports."""
    steps = []
    for k in range(n):
        side = "left" if k % 2 == 0 else "right"
        off = 0.5 * separation if side == "left" else -0.5 * separation
        x = x0 + (k + 1) * length
        t_start = t0 + k * duration
        steps.append(
            Footstep(
                x=x,
                y=y0 + off,
                yaw=yaw,
                side=side,
                t_start=t_start,
                t_end=t_start + duration * (1 + ds_ratio),
            )
        )
    return steps
