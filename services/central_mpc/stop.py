"""How a hold brings a moving CoM to rest: a critically damped stop.

The stop is gradual because braking in one tick (velocity and acceleration set to zero at
once) decelerates a CoM walking at 0.2 m/s at about 6 m/s², and the measured ZMP
(``c − c̈/ω²`` of the LIPM, eq. 10) jumps 15-22 cm ahead of the feet. So the velocity v of
each axis follows

    v̈ + 2λ·v̇ + λ²·v = 0,

the jerk the MPC commands being ``−λ²·v − 2λ·a``: the acceleration stays continuous from the
state's, the CoM comes to rest ``2v₀/λ + a₀/λ²`` further on, and the deceleration peaks at
about ``λ·v₀/e``. λ is ``mpc.stop_rate``.
"""

from __future__ import annotations

import math

from common.arrays import Array


def stop_step(
    pos: Array, vel: Array, acc: Array, rate: float, dt: float
) -> tuple[Array, Array, Array]:
    """The CoM state (m, m/s, m/s², any frame) ``dt`` seconds along a critically damped stop
    at ``rate`` λ (1/s), exactly: v(t) = (v₀ + (a₀ + λv₀)·t)·e^(−λt) and its integral."""
    c1 = vel
    c2 = acc + rate * vel
    decay = math.exp(-rate * dt)
    new_vel = (c1 + c2 * dt) * decay
    new_acc = c2 * decay - rate * new_vel
    travelled = c1 * (1.0 - decay) / rate + c2 * (1.0 - decay * (1.0 + rate * dt)) / rate**2
    return pos + travelled, new_vel, new_acc
