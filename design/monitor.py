"""The fault monitor's model: what the readings and the command must satisfy.

The PLC wrapper checks every sample that the readings obey the design model
(docs/safety.md, "Detection by models"). Two relations:

* **the valve's spool** follows the command u as the data sheet's second-order
  lag (``[valve] natural_frequency_hz``, ``damping_ratio``),
  ``s'' = omega_v^2 (u - s) - 2 zeta_v omega_v s'``, with u held over the
  sample: :func:`spool_lag_discrete` is its exact zero-order-hold discretization
  ``(s, s')_(k+1) = A_d (s, s')_k + b_d u_k``; the mean opening over the sample
  is ``(s_k + s_(k+1)) / 2``;
* **the mass balance of each chamber** over one sample, (2)-(8) of the design
  model integrated from t_(k-1) to t_k: the oil the valve passed (the mean
  opening, the pressure drops (5)-(6) at the mean measured pressures) is what
  the piston displaced plus what the measured pressure change compressed::

      A:  A_k (x_k - x_(k-1)) + V_A(x_k)/E' (p_A,k - p_A,k-1) - tau Q_A = 0
      B: -alpha A_k (x_k - x_(k-1)) + V_B(x_k)/E' (p_B,k - p_B,k-1) - tau Q_B = 0

  (the internal leakage K_li (p_A - p_B) is below a micrometre per sample and
  is left out). :func:`chamber_balance_function` gives both residuals divided
  by the chamber's area, i.e. in metres of piston travel, with their flow and
  compression parts: the wrapper sums them over a window and compares them
  with thresholds derived from the sensor noise and the model's tolerances
  (:mod:`codegen.limits`).

The hand-written C of the wrapper evaluates the same expressions
(``templates/hydrosmc_monitor.c.in``); tests/test_monitor.py holds the two equal.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from .model import chamber_volume_a, chamber_volume_b, valve_pressure_drops
from .parameters import Params

#: Outputs of :func:`chamber_balance_function`, in order.
BALANCE_OUTPUTS = ("e_A", "e_B", "f_A", "f_B", "c_A", "c_B", "g_A", "g_B")


def spool_lag_discrete(params: Params) -> tuple[np.ndarray, np.ndarray]:
    """``(A_d (2, 2), b_d (2,))``: the spool lag over one sample tau, u held (exact ZOH).

    State ``(s [-], s' [1/s])``; the exponential of the augmented matrix
    ``[[A, b], [0, 0]] tau`` gives both at once.
    """
    from scipy.linalg import expm  # here: scipy is slow to import and codegen needs it once

    omega, zeta = params.valve_natural_frequency, params.valve_damping_ratio
    augmented = np.zeros((3, 3))
    augmented[:2, :2] = [[0.0, 1.0], [-omega * omega, -2.0 * zeta * omega]]
    augmented[1, 2] = omega * omega
    phi = expm(augmented * params.sample_time)
    return phi[:2, :2], phi[:2, 2]


def chamber_balance_function(params: Params) -> ca.Function:
    """``chamber_balance(previous[3], meas[3], s_mean)``
    ``-> (e_A, e_B, f_A, f_B, c_A, c_B, g_A, g_B)``.

    ``previous`` and ``meas`` are (x_p [m], p_A [Pa], p_B [Pa]) at t_(k-1) and
    t_k, ``s_mean`` the spool's mean opening over the sample. In metres of
    piston travel (each chamber's balance divided by its area):

    * ``f`` the oil the valve passed (``tau Q / area``), ``c`` what the
      pressure change compressed (``V/E' dp / area``), ``e`` the residual:
      ``e_A = dx + c_A - f_A``, ``e_B = -dx + c_B - f_B``;
    * ``g = V/(E' area)`` [m/Pa], the chamber's compliance per area (what a
      pressure error counts in travel).
    """
    previous, meas, s_mean = ca.SX.sym("previous", 3), ca.SX.sym("meas", 3), ca.SX.sym("s_mean")
    area_a = params.piston_area
    area_b = params.area_ratio * params.piston_area
    x_p = meas[0]
    p_a, p_b = 0.5 * (previous[1] + meas[1]), 0.5 * (previous[2] + meas[2])
    xi_3, xi_4 = valve_pressure_drops(params, p_a, p_b, s_mean)
    tau, c_v = params.sample_time, params.flow_coefficient
    f_a = tau * c_v * s_mean * ca.sqrt(xi_3) / area_a
    f_b = -tau * c_v * s_mean * ca.sqrt(xi_4) / area_b
    g_a = chamber_volume_a(params, x_p) / (params.bulk_modulus * area_a)
    g_b = chamber_volume_b(params, x_p) / (params.bulk_modulus * area_b)
    c_a = g_a * (meas[1] - previous[1])
    c_b = g_b * (meas[2] - previous[2])
    dx = meas[0] - previous[0]
    return ca.Function("chamber_balance", [previous, meas, s_mean],
                       [dx + c_a - f_a, -dx + c_b - f_b, f_a, f_b, c_a, c_b, g_a, g_b],
                       ["previous", "meas", "s_mean"], list(BALANCE_OUTPUTS))
