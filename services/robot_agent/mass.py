"""This robot's share of the carried mass from the vertical hand force (eq. 29).

m_share = F_z / g with F_z the upward force the hands hold the table with (eq. 29), i.e.
−(external force on the hands)_z. Low-passed with time constant ``mass_time_constant``;
both agents' shares sum to the carried mass m0 the central MPC uses.

The estimate states its own confidence: ``std`` combines the spread of the raw shares
around the filtered mean (exponentially weighted variance, scaled to the variance of an
exponentially weighted mean) and the force observer's own uncertainty on F_z.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from common.filters import low_pass, low_pass_gain


@dataclass
class MassEstimator:
    """Filtered mass share (kg) and its 1-sigma (kg); call :meth:`update` every tick."""

    g: float
    """Gravity, m/s²."""
    dt: float
    """Control period T, s."""
    time_constant: float
    """Low-pass time constant, s."""
    mean: float | None = None
    _var: float = 0.0
    _force_var: float = math.inf

    @property
    def gain(self) -> float:
        """α of the low-pass (:func:`common.filters.low_pass_gain`), dimensionless."""
        return low_pass_gain(self.dt, self.time_constant)

    def update(self, external_force_z: float, force_variance_z: float) -> float:
        """New share from the external vertical hand force (N, +up) and its variance (N²)."""
        raw = max(0.0, -external_force_z / self.g)  # a robot cannot carry a negative mass
        if self.mean is None:
            self.mean, self._var = raw, 0.0
        else:
            a = self.gain
            delta = raw - self.mean
            self.mean = low_pass(self.mean, raw, a)
            self._var = (1.0 - a) * (self._var + a * delta * delta)
        self._force_var = force_variance_z
        return self.mean

    @property
    def share(self) -> float:
        """Mass share, kg (0 before the first update)."""
        return self.mean if self.mean is not None else 0.0

    @property
    def std(self) -> float:
        """1-sigma of :attr:`share`, kg (inf before the first update)."""
        if self.mean is None:
            return math.inf
        a = self.gain
        return math.sqrt(self._var * a / (2.0 - a) + self._force_var / self.g**2)
