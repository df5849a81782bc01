"""The valve and the oil column as the loop sees them: lag, phase, hydraulic stiffness.

The design model (2)-(8) has an ideal valve: the flow follows u at once. A
real spool follows u as a second-order lag (data sheet, ``[valve]
natural_frequency_hz``, ``damping_ratio``)

    G_v(s) = omega_v^2 / (s^2 + 2 zeta_v omega_v s + omega_v^2),

and the PLC holds u over the sample, a delay of tau/2 on average. Below the
valve's bandwidth both together are a dead time of

    T = 2 zeta_v / omega_v + tau / 2                                  (V1)

(the first Taylor term of the phase: G_v(j w) ~ exp(-j w 2 zeta_v/omega_v)):
:func:`valve_lag`, 3.29 ms for the bench's 80 Hz / 0.7 valve at 1 ms.

The oil column is the spring the law (11) cancels: ``L_f h`` contains
``-K_h v`` with

    K_h(x_p) = -d L_f h / d v = A_k^2 (kappa_A + alpha^2 kappa_B),    (V2)

kappa = E'/V of each chamber (:func:`hydraulic_stiffness_function`, CasADi's
derivative of the design's own L_f h). The piston on it rings at
``omega_h = sqrt(K_h / m_k)`` (:func:`oil_column_frequency`), 725-1440 rad/s
(115-230 Hz) over the bench's stroke: above the 80 Hz valve.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np

from .linearization import build_lie_derivatives
from .model import build_cylinder_model
from .parameters import Params

#: Stroke positions (fractions of the stroke) at which the oil column is evaluated.
STROKE_FRACTIONS = tuple(np.linspace(0.0, 1.0, 21))


def valve_lag(params: Params) -> float:
    """T of (V1) [s]: the spool's low-frequency dead time plus half a sample."""
    return (2.0 * params.valve_damping_ratio / params.valve_natural_frequency
            + 0.5 * params.sample_time)


def valve_phase(params: Params, omega: float) -> float:
    """Phase [rad] of the spool lag and the sample hold at ``omega`` [rad/s] (negative)."""
    w_v, zeta = params.valve_natural_frequency, params.valve_damping_ratio
    spool = math.atan2(2.0 * zeta * omega * w_v, w_v * w_v - omega * omega)
    return -spool - 0.5 * omega * params.sample_time


def hydraulic_stiffness_function(params: Params) -> ca.Function:
    """``hydraulic_stiffness(x) -> K_h`` [N/m] of (V2), x = [x_p, v_p, p_A, p_B].

    The derivative of the design's ``L_f h`` (design.linearization) with respect
    to the velocity, negated: it depends on x_p only (through the chamber
    volumes).
    """
    model = build_cylinder_model(params)
    lie = build_lie_derivatives(model)
    return ca.Function("hydraulic_stiffness", [model.x], [-ca.jacobian(lie.lie_f, model.x)[1]],
                       ["x"], ["K_h"])


def stiffness_at(params: Params, stiffness: ca.Function, x_p: float) -> float:
    """K_h [N/m] at position ``x_p`` [m] (pressures do not enter (V2))."""
    mid = 0.5 * (params.supply_pressure + params.tank_pressure)
    return float(stiffness(ca.DM([x_p, 0.0, mid, mid])))


def oil_column_frequency(params: Params, stiffness: ca.Function, x_p: float) -> float:
    """omega_h = sqrt(K_h(x_p) / m_k) [rad/s]: the piston on its oil springs."""
    return math.sqrt(stiffness_at(params, stiffness, x_p) / params.moving_mass)


def slowest_oil_column(params: Params, stiffness: ca.Function) -> tuple[float, float]:
    """(omega_h,min [rad/s], x_p where it occurs [m]) over :data:`STROKE_FRACTIONS`."""
    values = [(oil_column_frequency(params, stiffness, f * params.stroke), f * params.stroke)
              for f in STROKE_FRACTIONS]
    return min(values)
