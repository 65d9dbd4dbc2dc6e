"""CentralMpc (both axes, world frame) and the ZMP reference from footsteps."""

import math

import numpy as np
import pytest

from common.config import ModelConfig, MpcConfig
from common.geometry import wrap_angle
from common.messages import Footstep
from common.pair import robot_pose
from services.central_mpc.controller import CentralMpc
from services.central_mpc.zmp_reference import ReferenceOffset, zmp_reference_at


def steps_at(x, y, t_end=100.0):
    return [
        Footstep(x=x, y=y + 0.05, yaw=0.0, side="left", t_start=0.0, t_end=t_end),
        Footstep(x=x, y=y - 0.05, yaw=0.0, side="right", t_start=0.0, t_end=t_end),
    ]


def test_zmp_reference_moves_smoothly_during_double_support():
    a = Footstep(x=0.0, y=0.0, yaw=0.0, side="left", t_start=0.0, t_end=1.0)
    b = Footstep(x=0.1, y=0.0, yaw=0.0, side="right", t_start=0.8, t_end=2.0)
    assert zmp_reference_at([a, b], 0.5)[0] == pytest.approx(0.0)  # single support on a
    assert zmp_reference_at([a, b], 0.9)[0] == pytest.approx(0.05)  # halfway (smoothstep)
    assert zmp_reference_at([a, b], 1.5)[0] == pytest.approx(0.1)
    xs = [zmp_reference_at([a, b], t)[0] for t in np.linspace(0.8, 1.0, 21)]
    assert np.all(np.diff(xs) >= 0.0)  # monotone transfer


def test_reference_offset_shifts_only_already_planned_steps():
    old = Footstep(x=0.0, y=0.0, yaw=0.0, side="left", t_start=0.5, t_end=1.0)
    new = Footstep(x=0.1, y=0.0, yaw=0.0, side="right", t_start=5.0, t_end=6.0)
    off = ReferenceOffset()
    off.add([0.02, 0.0], t=0.6, horizon_s=1.2)
    shifted = off.apply([old, new])
    assert shifted[0].x == pytest.approx(0.02)
    assert shifted[1].x == pytest.approx(0.1)


def rest_shift(ctl):
    """ZMP − CoM of each robot at rest with Δx_c = 0 (the load moment, eq. 5), m."""
    m = ctl.sagittal.model
    return m.zmp([0.0, 0, 0, m.L, 0, 0]) - np.array([0.0, m.L])


def rest_steps(ctl, p1, p2):
    """Each robot's feet where its CoM is at rest (shifted by rest_shift), heading 0."""
    off = rest_shift(ctl)
    return steps_at(p1[0] + off[0], p1[1]), steps_at(p2[0] + off[1], p2[1])


def pair_at(theta, L=0.2):
    c = (1.0, 2.0, theta)
    return robot_pose(c, L, 1), robot_pose(c, L, 2)


@pytest.mark.parametrize("theta", [0.0, 0.7, -2.5])
def test_standing_pair_at_equilibrium_holds_still_in_any_heading(theta):
    mc, cfg = ModelConfig(), MpcConfig()
    ctl = CentralMpc(mc, cfg)
    p1, p2 = pair_at(theta)
    # feet under each CoM shifted by the load moment (eq. 5): the rest ZMP of the model
    zmp_rest = rest_shift(ctl)
    d = np.array([math.cos(theta), math.sin(theta)])
    f1 = np.array(p1[:2]) + zmp_rest[0] * d
    f2 = np.array(p2[:2]) + (zmp_rest[1]) * d
    out = None
    for k in range(5):
        out = ctl.step(p1, p2, steps_at(*f1), steps_at(*f2), 1.0, k * mc.T)
    for cmd, p in zip(out.commands, (p1, p2), strict=True):
        np.testing.assert_allclose(cmd.com, p[:2], atol=1e-6)  # µm: rest is an equilibrium
        np.testing.assert_allclose(cmd.com_vel, 0.0, atol=1e-5)
        assert wrap_angle(cmd.yaw - p[2]) == pytest.approx(0.0, abs=1e-6)
    assert out.plan.status.startswith("solved")
    assert abs(out.plan.delta_xc) < 1e-9


def test_step_forward_moves_both_robots_along_the_axis():
    mc, cfg = ModelConfig(), MpcConfig()
    ctl = CentralMpc(mc, cfg)
    theta = 0.5
    p1, p2 = pair_at(theta)
    d = np.array([math.cos(theta), math.sin(theta)])
    off = rest_shift(ctl)
    f1 = np.array(p1[:2]) + (off[0] + 0.03) * d  # both references 3 cm ahead
    f2 = np.array(p2[:2]) + (off[1] + 0.03) * d
    s1, s2 = steps_at(*f1), steps_at(*f2)
    c1, c2 = np.array(p1[:2]), np.array(p2[:2])
    for k in range(120):
        out = ctl.step(c1, c2, s1, s2, 1.0, k * mc.T)
        c1, c2 = out.commands[0].com, out.commands[1].com
    # after 2 s both CoMs are within 2 mm of 3 cm ahead, no lateral drift
    np.testing.assert_allclose(c1 - np.array(p1[:2]), 0.03 * d, atol=2e-3)
    np.testing.assert_allclose(c2 - np.array(p2[:2]), 0.03 * d, atol=2e-3)


def test_detected_jump_enters_state_and_offsets_reference():
    mc, cfg = ModelConfig(), MpcConfig(reference_offset=True)
    ctl = CentralMpc(mc, cfg)
    p1, p2 = pair_at(0.0)
    s1, s2 = rest_steps(ctl, p1, p2)
    out = ctl.step(p1, p2, s1, s2, 1.0, 0.0)
    slipped = (out.commands[1].com[0] + 0.02, out.commands[1].com[1])
    out = ctl.step(out.commands[0].com, slipped, s1, s2, 1.0, mc.T)
    assert len(ctl.detected_errors) == 1
    assert ctl.detected_errors[0][1] == 2
    # with the offset, robot 2's reference follows its slipped feet: it is not pulled back
    assert out.commands[1].com[0] >= slipped[0] - 1e-4


def test_hold_returns_zero_velocity_safe_stop():
    ctl = CentralMpc(ModelConfig(), MpcConfig())
    p1, p2 = pair_at(0.3)
    cmds = ctl.hold(com1=p1, com2=p2)
    for c, p in zip(cmds, (p1, p2), strict=True):
        assert c.safe_stop
        np.testing.assert_allclose(c.com, p[:2])
        np.testing.assert_allclose(c.com_vel, 0.0)


def test_standing_holds_the_first_reading_and_the_walk_starts_from_it():
    """A stand keeps the MPC's state: later noisy readings do not move the held CoMs, and
    the first solve continues from where the robots stood, not from a fresh reading."""
    mc, cfg = ModelConfig(), MpcConfig()
    ctl = CentralMpc(mc, cfg)
    p1, p2 = pair_at(0.0)
    s1, s2 = rest_steps(ctl, p1, p2)
    noise = np.array([0.004, -0.003])  # a 2σ odometry reading, well below jump_threshold
    for k in range(3):
        cmds = ctl.stand(p1, np.array(p2[:2]) + (noise if k else 0.0), k * mc.T)
        for c, p in zip(cmds, (p1, p2), strict=True):
            assert not c.safe_stop
            np.testing.assert_allclose(c.com, p[:2])
            np.testing.assert_allclose(c.com_vel, 0.0)
    out = ctl.step(p1, np.array(p2[:2]) + noise, s1, s2, 1.0, 3 * mc.T)
    for c, p in zip(out.commands, (p1, p2), strict=True):
        np.testing.assert_allclose(c.com, p[:2], atol=1e-6)  # at rest: it stays


def test_a_controller_rebuilt_for_new_parameters_continues_from_the_old_state():
    """A parameter change mid-walk rebuilds the controller; the new one must not start over
    from the (drifted) readings."""
    mc, cfg = ModelConfig(), MpcConfig()
    old = CentralMpc(mc, cfg)
    p1, p2 = pair_at(0.0)
    s1, s2 = rest_steps(old, p1, p2)
    held = old.step(p1, p2, s1, s2, 1.0, 0.0).commands
    drifted = np.array(p2[:2]) + np.array([0.008, 0.0])  # drift, below jump_threshold
    new = CentralMpc(mc, MpcConfig(Q_d=1e-3))
    new.take_state(old)
    out = new.step(p1, drifted, s1, s2, 1.0, mc.T)
    for c, h in zip(out.commands, held, strict=True):
        np.testing.assert_allclose(c.com, h.com, atol=1e-4)  # not stepped by the 8 mm
    fresh = CentralMpc(mc, MpcConfig(Q_d=1e-3)).step(p1, drifted, s1, s2, 1.0, mc.T)
    assert fresh.commands[1].com[0] - held[1].com[0] > 0.007  # what a fresh one does


def test_a_controller_taking_over_held_references_continues_from_them_not_the_odometry():
    """A restarted MPC process: the bases hold the last commands, each odometry reading is
    off by its own drift (larger than jump_threshold after a minute); neither the first
    command nor later readings may step the CoMs to the readings."""
    mc, cfg = ModelConfig(), MpcConfig()
    p1, p2 = pair_at(0.0)
    s1, s2 = rest_steps(CentralMpc(mc, cfg), p1, p2)
    drift = (np.array([0.025, 0.004]), np.array([-0.02, -0.01]))
    readings = [np.array(p[:2]) + d for p, d in zip((p1, p2), drift, strict=True)]
    ctl = CentralMpc(mc, cfg)
    ctl.start_from_references([p1[:2], p2[:2]], readings)
    for k in range(3):
        cmds = ctl.stand(*readings, k * mc.T, safe_stop=True)
        for c, p in zip(cmds, (p1, p2), strict=True):
            np.testing.assert_allclose(c.com, p[:2])
    out = ctl.step(*readings, s1, s2, 1.0, 3 * mc.T)
    for c, p in zip(out.commands, (p1, p2), strict=True):
        np.testing.assert_allclose(c.com, p[:2], atol=1e-6)  # at rest: it stays
    assert not ctl.detected_errors  # the drift is no slip
    with pytest.raises(ValueError, match="has a state"):
        ctl.start_from_references([p1[:2], p2[:2]], readings)


def test_state_outside_the_delta_bound_is_solved_not_safe_stopped():
    # Δx_c = 0 now, eq. 20 asks 3-4 cm: infeasible as a hard bound at k+1, soft here
    cfg = MpcConfig(zmp_constraints=True, e_minus=0.03, e_plus=0.04)
    ctl = CentralMpc(ModelConfig(), cfg)
    p1, p2 = pair_at(0.0)
    out = ctl.step(p1, p2, steps_at(p1[0], 0.0), steps_at(p2[0], 0.0), 1.0, 0.0)
    assert not out.plan.safe_stop
    assert out.plan.status.startswith("solved")
    assert out.plan.sagittal.violation > 0.02  # k+1 cannot be inside yet
    assert out.plan.sagittal.delta_xc[-1] >= cfg.e_minus - 1e-9  # inside by the horizon end


def test_solver_failure_gives_safe_stop_not_exception(monkeypatch):
    from services.central_mpc.axis_mpc import AxisMpc
    from services.central_mpc.qp import MpcSolveError

    def fail(*_a, **_k):
        raise MpcSolveError("PIQP_MAX_ITER_REACHED")

    ctl = CentralMpc(ModelConfig(), MpcConfig())
    monkeypatch.setattr(AxisMpc, "solve", fail)
    p1, p2 = pair_at(0.0)
    out = ctl.step(p1, p2, steps_at(p1[0], 0.0), steps_at(p2[0], 0.0), 1.0, 0.0)
    assert out.plan.safe_stop
    assert out.plan.status == "PIQP_MAX_ITER_REACHED"
    assert all(c.safe_stop for c in out.commands)


def test_plan_converts_to_messages():
    from common import messages as m

    ctl = CentralMpc(ModelConfig(), MpcConfig())
    p1, p2 = pair_at(0.0)
    out = ctl.step(p1, p2, steps_at(p1[0], 0.0), steps_at(p2[0], 0.0), 1.0, 0.0)
    h = m.header(0.0, 0, "central_mpc", 0)
    plan = m.decode(m.encode(out.plan.to_message(h)), m.MpcPlan)
    assert len(plan.com_pred) == 2 and len(plan.com_pred[0]) == ctl.N
    cmd = m.decode(m.encode(out.commands[1].to_message(h)), m.ComCmd)
    assert cmd.robot == 2
