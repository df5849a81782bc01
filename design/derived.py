"""Numbers derived from a parameter set that say what a machine can do.

All in SI, all from :class:`design.parameters.Params` (the design model's
physics, Eqs. (2)-(9)):

* forces: push ``A_k (p_s - alpha p_t)``, pull ``A_k (alpha p_s - p_t)``;
* valve-limited no-load speeds (:func:`no_load_speed`): spool fully open, no
  load, no friction, the piston at constant speed. Extending (u = 1), flow
  continuity through both metering edges and the force balance
  ``p_A = alpha p_B`` give ``A v = c_v sqrt(p_s - p_A)`` and
  ``alpha A v = c_v sqrt(p_B - p_t)``, so
  ``p_B = (p_s + p_t / alpha^2) / (alpha + 1 / alpha^2)`` and
  ``v = c_v sqrt(p_B - p_t) / (alpha A)``. Retracting (u = -1):
  ``alpha A v = c_v sqrt(p_s - p_B)``, ``A v = c_v sqrt(p_A - p_t)``, so
  ``p_B = (p_s + alpha^2 p_t) / (1 + alpha^3)`` and
  ``v = c_v sqrt(p_s - p_B) / (alpha A)``;
* the oil column's natural frequency (:func:`hydraulic_natural_frequency`):
  the piston mass on the stiffness of both compressed chambers,
  ``K_h = A^2 E' (1/V_A(x) + alpha^2 / V_B(x))``, ``omega_h = sqrt(K_h / m_k)``,
  lowest somewhere inside the stroke and highest at an end;
* the Nyquist frequency ``pi / tau`` of the sampled controller.

Used by the datasheet's plausibility checks (:mod:`design.plausibility`), the
machine folder's README, the gain rules and the simulator's JSON
(``valve_limited_speed_m_s``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .parameters import Params

#: Stroke positions (fractions) at which the oil column is evaluated.
STROKE_GRID = np.linspace(0.0, 1.0, 201)


def no_load_speed(params: Params, direction: int) -> float:
    """Valve-limited no-load speed [m/s], ``direction`` +1 extending or -1 retracting.

    Spool fully open (|u| = 1), no load, no friction (the module docstring
    derives both formulas from the design model's valve (4)-(6) and (9)).
    """
    c_v, area, alpha = params.flow_coefficient, params.piston_area, params.area_ratio
    p_s, p_t = params.supply_pressure, params.tank_pressure
    if direction > 0:
        p_b = (p_s + p_t / alpha ** 2) / (alpha + 1.0 / alpha ** 2)
        return c_v * math.sqrt(max(p_b - p_t, 0.0)) / (alpha * area)
    if direction < 0:
        p_b = (p_s + alpha ** 2 * p_t) / (1.0 + alpha ** 3)
        return c_v * math.sqrt(max(p_s - p_b, 0.0)) / (alpha * area)
    raise ValueError("direction must be +1 (extend) or -1 (retract)")


def hydraulic_stiffness(params: Params, x_p) -> np.ndarray:
    """Oil-column stiffness ``K_h = A^2 E' (1/V_A + alpha^2/V_B)`` at ``x_p`` [N/m]."""
    x_p = np.asarray(x_p, dtype=float)
    area, alpha = params.piston_area, params.area_ratio
    v_a = params.dead_volume_a + area * x_p
    v_b = params.dead_volume_b + alpha * area * (params.stroke - x_p)
    return area ** 2 * params.bulk_modulus * (1.0 / v_a + alpha ** 2 / v_b)


def hydraulic_natural_frequency(params: Params, x_p) -> np.ndarray:
    """``omega_h = sqrt(K_h(x_p) / m_k)`` [rad/s]."""
    return np.sqrt(hydraulic_stiffness(params, x_p) / params.moving_mass)


@dataclass(frozen=True)
class MachineNumbers:
    """What a parameter set says about the machine (SI).

    Attributes
    ----------
    push_force, pull_force : float
        Largest hydraulic force pushing out / pulling in [N].
    extend_speed, retract_speed : float
        Valve-limited no-load speeds [m/s].
    natural_frequency_min, natural_frequency_max : float
        Oil column's omega_h over the stroke [rad/s].
    natural_frequency_min_position : float
        Where omega_h is lowest [m].
    nyquist : float
        pi / tau [rad/s].
    swept_volume_a, swept_volume_b : float
        A_k stroke and alpha A_k stroke [m^3].
    stroke_time : float
        Time to cross the stroke at the slower no-load speed [s].
    """

    push_force: float
    pull_force: float
    extend_speed: float
    retract_speed: float
    natural_frequency_min: float
    natural_frequency_max: float
    natural_frequency_min_position: float
    nyquist: float
    swept_volume_a: float
    swept_volume_b: float
    stroke_time: float


def machine_numbers(params: Params) -> MachineNumbers:
    """The derived numbers of ``params`` (see :class:`MachineNumbers`)."""
    positions = STROKE_GRID * params.stroke
    omega = hydraulic_natural_frequency(params, positions)
    lowest = int(np.argmin(omega))
    extend, retract = no_load_speed(params, +1), no_load_speed(params, -1)
    return MachineNumbers(
        push_force=params.max_piston_force, pull_force=params.max_pull_force,
        extend_speed=extend, retract_speed=retract,
        natural_frequency_min=float(omega[lowest]), natural_frequency_max=float(np.max(omega)),
        natural_frequency_min_position=float(positions[lowest]),
        nyquist=math.pi / params.sample_time,
        swept_volume_a=params.piston_area * params.stroke,
        swept_volume_b=params.area_ratio * params.piston_area * params.stroke,
        stroke_time=params.stroke / min(extend, retract))
