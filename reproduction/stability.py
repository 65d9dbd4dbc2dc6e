"""Closed-loop stability of the unconstrained MPC (section 6.4, Fig. 5).

Without active constraints the receding-horizon MPC applies u(k) = K X(k) + (preview of
the reference), with K the first two rows of the preview gain K_x (:mod:`preview`). The
closed loop X(k+1) = (A + B K) X(k) is stable iff every eigenvalue of A + B K lies inside
the unit circle; the *dominant* pole is the one of largest modulus.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from common.arrays import Array
from common.config import ModelConfig, MpcConfig
from common.model import axis_model
from services.central_mpc.preview import preview_gains
from services.central_mpc.qp import horizon_steps


def closed_loop_poles(model_cfg: ModelConfig, mpc_cfg: MpcConfig, m0: float) -> Array:
    """The six closed-loop poles (complex) of the sagittal axis for carried mass m0, kg."""
    model = axis_model(model_cfg, "sagittal", m0)
    gains = preview_gains(model, mpc_cfg, horizon_steps(mpc_cfg, model_cfg.T))
    K = gains.K_x[:2]
    return np.linalg.eigvals(model.A + model.B @ K)


@dataclass(frozen=True)
class PoleSweep:
    """Dominant pole against K_eq for one carried mass."""

    m0: float
    """kg."""
    k_eq: Array
    """(n,) N/m."""
    dominant: Array
    """(n,) complex dominant pole."""

    @property
    def modulus(self) -> Array:
        return np.abs(self.dominant)


def sweep_k_eq(
    model_cfg: ModelConfig, mpc_cfg: MpcConfig, k_eq_values: Sequence[float], m0: float
) -> PoleSweep:
    """Dominant closed-loop pole for each K_eq (K1 = K2 = 2 K_eq), N/m."""
    dom = []
    for ke in k_eq_values:
        cfg = msgspec_replace(model_cfg, K1=2.0 * ke, K2=2.0 * ke)
        poles = closed_loop_poles(cfg, mpc_cfg, m0)
        dom.append(poles[np.argmax(np.abs(poles))])
    return PoleSweep(m0=m0, k_eq=np.asarray(k_eq_values, dtype=float), dominant=np.array(dom))


def msgspec_replace(cfg: ModelConfig, **changes: float) -> ModelConfig:
    """A copy of a (frozen) config section with some fields changed."""
    import msgspec

    return msgspec.structs.replace(cfg, **changes)
