"""What a G1's hardware measures in one tick: the input of its on-board controller."""

from __future__ import annotations

from dataclasses import dataclass

from common.arrays import Array


@dataclass(frozen=True)
class G1Readings:
    """One robot's sensors at one tick (joints in ``common.g1.posture.joint_names`` order)."""

    time: float
    """Sim time, s."""
    q: Array
    """Joint encoders, rad (quantized)."""
    dq: Array
    """Joint velocities, rad/s."""
    tau: Array
    """Actuator torques, N·m."""
    imu_quat: Array
    """Pelvis IMU orientation w x y z, IMU frame to world (the IMU frame is the pelvis')."""
    imu_gyro: Array
    """Pelvis angular velocity, rad/s, IMU frame."""
    imu_acc: Array
    """Pelvis specific force (acceleration minus gravity), m/s², IMU frame."""
    ft_force: dict[str, Array]
    """Per F/T place (``left_ankle``, ``right_ankle``, ``left_wrist``, ``right_wrist``): the
    force the child body receives from its parent, N, sensor frame (= the link's frame)."""
    ft_torque: dict[str, Array]
    """Same places: the torque, N·m, sensor frame."""
