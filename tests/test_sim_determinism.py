"""Same scenario, same seed, same commands → bitwise-identical truth and sensors."""

import math

from common.config import Fault, load_scenario
from common.messages import encode
from services.simulator.sim import SimWorld
from tests.sim_helpers import arm_cmd, com_cmd, pace_steps, start_poses


def _run(n: int) -> list[bytes]:
    sc = load_scenario()
    faults = [
        Fault(at_s=1.0, kind="push", robot=1, fx=3.0, duration_s=0.5),
        Fault(at_s=2.0, kind="slip", robot=2, dx=0.02),
    ]
    sc = type(sc)(
        **{
            **{f: getattr(sc, f) for f in sc.__struct_fields__},
            "world": type(sc.world)(
                **{
                    **{f: getattr(sc.world, f) for f in sc.world.__struct_fields__},
                    "faults": faults,
                }
            ),
        }
    )
    world = SimWorld(sc)
    poses = start_poses(world)
    g = sc.gait
    steps = {
        r: pace_steps(
            poses[r][0],
            poses[r][1],
            0.0,
            8,
            0.012,
            0.2,
            g.step_duration,
            g.double_support_ratio,
            g.foot_separation,
        )
        for r in (1, 2)
    }
    out = []
    v = 0.02
    for k in range(n):
        t = (k + 1) * world.T
        cmds = {r: com_cmd(world, r, poses[r][0] + v * t, poses[r][1], 0.0, vx=v) for r in (1, 2)}
        arms = {r: arm_cmd(world, r, {"l_shoulder_pitch": 0.01 * math.sin(t)}) for r in (1, 2)}
        world.step(cmds, arms, steps if k == 0 else None)
        out.append(encode(world.truth()))
        for r in (1, 2):
            s = world.sensors(r)
            out.append(b"" if s is None else encode(s))
    return out


def test_two_runs_of_300_ticks_are_bitwise_identical():
    a, b = _run(300), _run(300)
    assert len(a) == 900
    assert a == b


def test_the_run_actually_moves():
    from common.messages import Truth, decode

    first = decode(_run(1)[0], Truth)
    last = decode(_run(120)[-3], Truth)
    assert last.robots[0].com[0] - first.robots[0].com[0] > 0.03  # 2 s at 2 cm/s
