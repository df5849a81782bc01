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

Over a longer window the wrapper also sums **both chambers together**,
``e_A + alpha e_B`` (chamber A's travel units: the internal leakage, which
moves oil from A to B, cancels), for a slow pressure-sensor drift the loop
absorbs into its load estimate: :func:`drift_sums` is that sum as the wrapper
builds it, once per block from the short leaky sums.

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


#: The memory of the long chamber-sum balance, as the wrapper's fields ``drift_*``.
DRIFT_FIELDS = ("drift_count", "drift_abs", "drift_r", "drift_f", "drift_c_A", "drift_c_B",
                "drift_edge", "drift_flow")


def drift_sums(terms: dict, area_ratio: float, leak: float, drift_leak: float, samples: int,
               edge_scale: float) -> tuple[dict, list[dict]]:
    """The long chamber-sum balance over a sequence of monitor samples.

    Parameters
    ----------
    terms : dict of (K,) arrays
        Per sample ``e_A, e_B, f_A, f_B, c_A, c_B`` (:func:`chamber_balance_function`)
        and ``g_A, g_B`` [m, m/Pa], from the first sample after a reset on.
    area_ratio : float
        alpha [-].
    leak : float
        The short sums' factor per sample [-].
    drift_leak, samples, edge_scale : float, int, float
        The long sum's factor per block, samples per block, max(1, alpha).

    Returns
    -------
    (memory, blocks)
        ``memory``: the fields :data:`DRIFT_FIELDS` after the last sample;
        ``blocks``: per block end, ``k`` (sample index), the long sums
        ``long_r, long_f, long_c_A, long_c_B``, ``edge`` and ``flow`` (the
        block ends' sum of f_A + alpha f_B), ``flow_now`` and ``compliance``
        (this sample's f_A + alpha f_B and g_A + alpha g_B). Sample k of block
        j (j blocks back, m samples before its end) is weighted
        ``drift_leak^j leak^m`` in every long sum but ``edge``, which weights
        it ``drift_leak^j`` (an upper bound: the tolerance it carries is positive).
    """
    a = area_ratio
    carry = drift_leak - leak ** samples
    short = {"r": 0.0, "f": 0.0, "c_A": 0.0, "c_B": 0.0}
    mem = dict.fromkeys(DRIFT_FIELDS, 0.0)
    mem["drift_count"] = 0
    blocks = []
    for k in range(len(terms["e_A"])):
        t = {name: float(v[k]) for name, v in terms.items()}
        short["r"] = leak * short["r"] + (t["e_A"] + a * t["e_B"])
        short["f"] = leak * short["f"] + (t["f_A"] + a * t["f_B"])
        short["c_A"] = leak * short["c_A"] + t["c_A"]
        short["c_B"] = leak * short["c_B"] + t["c_B"]
        mem["drift_abs"] += abs(t["f_A"]) + abs(t["f_B"])
        mem["drift_count"] += 1
        if mem["drift_count"] < samples:
            continue
        flow = t["f_A"] + a * t["f_B"]
        block = {"k": k, "long_r": mem["drift_r"] + short["r"],
                 "long_f": mem["drift_f"] + short["f"],
                 "long_c_A": mem["drift_c_A"] + short["c_A"],
                 "long_c_B": mem["drift_c_B"] + short["c_B"],
                 "flow_now": flow, "compliance": t["g_A"] + a * t["g_B"]}
        for name, key in (("drift_r", "r"), ("drift_f", "f"), ("drift_c_A", "c_A"),
                          ("drift_c_B", "c_B")):
            mem[name] = drift_leak * mem[name] + carry * short[key]
        mem["drift_edge"] = drift_leak * mem["drift_edge"] + edge_scale * mem["drift_abs"]
        mem["drift_flow"] = drift_leak * mem["drift_flow"] + flow
        mem["drift_abs"], mem["drift_count"] = 0.0, 0
        block.update(edge=mem["drift_edge"], flow=mem["drift_flow"])
        blocks.append(block)
    return mem, blocks
