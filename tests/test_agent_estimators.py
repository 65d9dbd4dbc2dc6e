"""Force observer (eqs. 26-28 + Kalman) and mass share (eq. 29) on synthetic Pinocchio data.

The synthetic servo errors are what a static arm shows: τ_m = g(q) − Jᵀ F_ext, and
q_d − q = τ_m / K (eq. 28), plus seeded noise of a few encoder quanta.
"""

import numpy as np
import pytest

from common.config import ArmConfig, EstimatorConfig
from common.robot_model import servo_gains
from services.robot_agent.force import ForceObserver, hand_force_least_squares, motor_torques
from services.robot_agent.kinematics import ArmModel
from services.robot_agent.mass import MassEstimator

DT = 1.0 / 60.0
G = 9.81
ENCODER = 2 * np.pi / 4096


@pytest.fixture(scope="module")
def arm():
    return ArmModel.from_mjcf()


@pytest.fixture(scope="module")
def kp(arm):
    gains = servo_gains(ArmConfig())
    return np.array([gains[n].kp for n in arm.joint_names])


def servo_errors(arm, kp, q, f_ext):
    """q_d − q of static servos holding q against gravity and hand forces f_ext (6, N)."""
    arm.forward(q)
    jl, jr = arm.hand_jacobians(q)
    tau = arm.gravity(q) - jl[:3].T @ f_ext[:3] - jr[:3].T @ f_ext[3:]
    return tau / kp


def run_observer(arm, kp, q, f_ext, ticks, rng, noise=ENCODER):
    cfg = EstimatorConfig()
    obs = ForceObserver(cfg, DT)
    mass = MassEstimator(g=G, dt=DT, time_constant=cfg.mass_time_constant)
    for _ in range(ticks):
        err = servo_errors(arm, kp, q, f_ext) + rng.normal(0.0, noise, arm.nq)
        jl, jr = arm.hand_jacobians(q)
        meas = hand_force_least_squares(
            motor_torques(err, kp), arm.gravity(q), jl, jr, cfg.force_regularization
        )
        obs.update(meas)
        mass.update(float(obs.total[2]), float(obs.total_variance[2]))
    return obs, mass


def test_least_squares_recovers_hand_forces_exactly_without_noise(arm, kp):
    rng = np.random.default_rng(1)
    q = rng.uniform(-0.3, 0.3, arm.nq)
    f_ext = np.array([1.0, 0.3, -3.0, -0.5, 0.2, -2.5])
    jl, jr = arm.hand_jacobians(q)
    est = hand_force_least_squares(
        motor_torques(servo_errors(arm, kp, q, f_ext), kp), arm.gravity(q), jl, jr, 1e-9
    )
    # The damping 1e-9 biases by ~1e-6 N; 1 mN is far below any meaningful force.
    assert np.allclose(est, f_ext, atol=1e-3)


def test_kalman_filter_recovers_force_and_mass_share_with_noise(arm, kp):
    rng = np.random.default_rng(7)
    q = np.array([0.05, 0.02, -0.04, 0.1, 0.05, -0.02, -0.04, 0.1])
    m_share = 0.715  # (0.3 kg table + 1.13 kg payload) / 2
    f_ext = np.array([0.8, 0.0, -m_share * G / 2, 0.8, 0.0, -m_share * G / 2])
    obs, mass = run_observer(arm, kp, q, f_ext, ticks=120, rng=rng)  # 2 s
    # Two encoder quanta of noise through kp = 8 N·m/rad and ~0.1 m levers is ~0.2 N per
    # sample; the filter averages ~10 samples: 0.15 N on the total is a 3-sigma bound.
    assert np.allclose(obs.total, f_ext[:3] + f_ext[3:], atol=0.15)
    # 5 % of the share is the lead's acceptance tolerance on the total mass.
    assert mass.share == pytest.approx(m_share, rel=0.05)
    assert 0.0 < mass.std < 0.05
    assert abs(mass.share - m_share) < 3 * mass.std + 0.01


def test_mass_std_shrinks_as_evidence_accumulates(arm, kp):
    rng = np.random.default_rng(3)
    q = np.zeros(arm.nq)
    f_ext = np.array([0.0, 0.0, -3.0, 0.0, 0.0, -3.0])
    _, early = run_observer(arm, kp, q, f_ext, ticks=2, rng=rng)
    _, late = run_observer(arm, kp, q, f_ext, ticks=120, rng=rng)
    assert late.std < 0.5 * early.std


def test_deadband_zeroes_small_forces_and_keeps_large_ones(arm, kp):
    rng = np.random.default_rng(5)
    q = np.zeros(arm.nq)
    small = np.array([0.05, 0.0, 0.0, 0.05, 0.0, 0.0])  # 0.1 N total < 0.2 N deadband
    obs, _ = run_observer(arm, kp, q, small, ticks=120, rng=rng, noise=0.0)
    assert np.all(obs.output() == 0.0)
    assert obs.total[0] == pytest.approx(0.1, abs=0.01)  # the state itself is not clipped
    large = np.array([0.5, 0.0, 0.0, 0.5, 0.0, 0.0])
    obs, _ = run_observer(arm, kp, q, large, ticks=120, rng=rng, noise=0.0)
    assert obs.output()[0] == pytest.approx(1.0, abs=0.01)
