"""The linear-filter comparison loop linearized with the residual K_h (v - v_hat) kept.

Law (11) cancels the oil column's stiffness term ``K_h v`` with ``K_h v_hat``;
with the filter (40) ``v_hat = s/(1 + s T_f) x`` the residual
``K_h (v - v_hat) = K_h T_f s^2 x / (1 + s T_f)`` stays in the force loop.
On the design model (ideal valve, force loop ``(s + k_0) F = k_0 F_d - K_h (v - v_hat)``,
``F_d = -k_p x - k_v v_hat``, ``m s^2 x = F``) the characteristic polynomial is

    m s^2 (s + k_0)(1 + s T_f) + K_h T_f s^2 + k_0 (k_v s + k_p (1 + s T_f)).

An earlier analysis dropped the ``K_h T_f s^2`` term and found poles at
+36.8 +- 123.6j 1/s (what README and docs/simulator.md said before this analysis); with it the
loop is stable over the stroke (tests/test_linearization.py).
"""
from __future__ import annotations

import numpy as np

from design.derived import hydraulic_stiffness
from design.parameters import Params


def characteristic_polynomial(params: Params, stiffness: float) -> np.ndarray:
    """Coefficients (5,), descending powers of s, for oil-column stiffness ``stiffness`` [N/m].

    ``stiffness = 0`` gives the earlier analysis (the residual dropped).
    """
    m, k0 = params.moving_mass, params.force_gain
    kp, kv, t_f = params.position_gain, params.velocity_gain, params.filter_time_constant
    return np.array([m * t_f, m * (1 + k0 * t_f), m * k0 + stiffness * t_f,
                     k0 * (kv + kp * t_f), k0 * kp])


def poles(params: Params, x_p: float | None) -> np.ndarray:
    """Closed-loop poles [1/s] at piston position ``x_p`` [m] (None: the residual dropped)."""
    stiffness = 0.0 if x_p is None else float(hydraulic_stiffness(params, x_p))
    return np.roots(characteristic_polynomial(params, stiffness))
