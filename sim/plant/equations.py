"""The truth plant's equations in CasADi SX: right-hand side, friction, flows, sensors.

Symbolic expressions only, built from :class:`sim.plant.parameters.TruthParams`;
:mod:`sim.plant.model` integrates them into the named step functions, and
:mod:`sim.plant.stiffness` takes their Jacobian. The physics is described in
:mod:`sim.plant.model`.
"""
from __future__ import annotations

import casadi as ca

from design.model import chamber_volume_a, chamber_volume_b

from .parameters import TruthParams

TRUTH_STATE_NAMES = ("x_p", "v_p", "p_A", "p_B", "x_spool", "v_spool", "F_load")
N_TRUTH = len(TRUTH_STATE_NAMES)
#: One line per truth state, unit in brackets (the FMU of the plant reads them).
TRUTH_STATE_DOCS = {
    "x_p": "true piston position [m], 0 = fully retracted",
    "v_p": "true piston velocity [m/s]",
    "p_A": "true pressure in chamber A (piston side) [Pa]",
    "p_B": "true pressure in chamber B (rod side) [Pa]",
    "x_spool": "valve spool position, normalized to the full opening",
    "v_spool": "valve spool velocity [1/s]",
    "F_load": "load force on the piston, positive opposes extension [N]",
}
#: The sensed states, in the order of ``truth_sensors``' output ``meas``.
SENSED_STATES = ("x_p", "p_A", "p_B")


def signed_root(pressure_drop, smoothing_pressure):
    """``sign(dp) sqrt(|dp|)``, smoothed: ``dp / (dp^2 + dp_s^2)^(1/4)`` [sqrt(Pa)].

    Relative error against the exact root is ``(1 + (dp_s/dp)^2)^(-1/4) - 1``,
    below 0.3 % for ``|dp| > 10 dp_s``; slope ``1/sqrt(dp_s)`` at ``dp = 0``.
    The quarter power is taken as two square roots: the same function (each
    root correctly rounded, so within an ulp of ``pow(., 0.25)``) at a few
    instructions instead of a ``pow`` call.
    """
    return pressure_drop / ca.sqrt(ca.sqrt(pressure_drop ** 2 + smoothing_pressure ** 2))


def air_release_fraction(truth: TruthParams, pressure):
    """Share of E' left at ``pressure`` [Pa]: ``1 - (1 - p/p_r)^3`` below p_r, 1 above [-].

    Free air only softens the oil below the release pressure p_r (it stays
    dissolved above), so the fraction is exactly 1 there; below, it falls to
    0 at p = 0 with slope 3/p_r, and joins 1 at p_r with zero first and
    second derivative (C2). Clipped to 0 for p < 0.
    """
    deficit = 1 - ca.fmin(ca.fmax(pressure, 0) * (1 / truth.air_release_pressure), 1)
    return 1 - deficit * deficit * deficit


def pressure_rate(truth: TruthParams, pressure, volume, net_inflow):
    """dp/dt [Pa/s] of a chamber with the cavitation guard.

    ``E_eff = E' f(p)`` (:func:`air_release_fraction`, linear in p near 0)
    while the pressure falls (net outflow), so it approaches zero and never
    crosses it (p = 0 is invariant);
    at least ``e_min E'`` while it rises, so a chamber at p = 0 refills.
    Continuous in p and in the net inflow [m^3/s]; ``volume`` in m^3.
    """
    fraction = air_release_fraction(truth, pressure)
    rising = ca.fmax(fraction, truth.min_bulk_modulus_fraction) * ca.fmax(net_inflow, 0)
    falling = fraction * ca.fmin(net_inflow, 0)
    return truth.plant.bulk_modulus / volume * (rising + falling)


def stick_sigmoid(velocity, smoothing_velocity):
    """Regularized ``sign(v)`` [-]: slope ``1/v_eps`` at 0, exactly +-1 beyond ``15/8 v_eps``.

    The odd quintic ``s (15 - 10 s^2 + 3 s^4) / 8`` of ``s = v / w`` clipped to
    [-1, 1], w = 15/8 v_eps: C2 at the band edge, where it reaches the sliding
    value with zero slope and curvature.
    """
    band = 15.0 / 8.0 * smoothing_velocity
    s = ca.fmin(ca.fmax(velocity * (1 / band), -1), 1)
    s2 = s * s
    return s * (s2 * (3 * s2 - 10) + 15) * 0.125


def truth_friction_force(truth: TruthParams, velocity):
    """Friction force [N] of the truth plant at ``velocity`` [m/s] (opposes motion).

    ``nu v + (F_c + (F_s - F_c) / (1 + (v/v_s)^2)) sigma(v)``: viscous, a
    Lorentzian Stribeck curve (Hess and Soom's form) and the stick
    regularization :func:`stick_sigmoid`.
    """
    plant = truth.plant
    coulomb = plant.friction_coulomb
    static = coulomb * truth.static_to_coulomb_ratio
    ratio = velocity * (1 / truth.stribeck_velocity)
    stribeck = coulomb + (static - coulomb) / (1 + ratio * ratio)
    return (plant.friction_viscous * velocity
            + stribeck * stick_sigmoid(velocity, truth.smoothing_velocity))


def end_stop_force(truth: TruthParams, x_p, v_p):
    """Contact force [N] of the end stops on the piston (positive = pushes outwards)."""
    k, c = truth.stop_stiffness, truth.stop_damping
    low = ca.fmax(-x_p, 0)                                     # penetration at 0
    high = ca.fmax(x_p - truth.plant.stroke, 0)                # penetration at stroke
    damping = c * v_p                                          # k d + c d d' = d (k + c d')
    return ca.fmax(low * (k - damping), 0) - ca.fmax(high * (k + damping), 0)


def valve_flows(truth: TruthParams, opening, p_a, p_b, shutoff_opening=1.0):
    """Flows into chamber A and into chamber B [m^3/s] through the 4/3 servo valve.

    ``opening > 0`` connects supply to A and B to tank, ``opening < 0`` the
    reverse; a critically lapped, symmetric spool like the design model's.
    ``shutoff_opening`` in [0, 1] is the load-holding shut-off valve between
    the servo valve and both ports (1 open, 0 closed): it scales both flows
    (a seat valve in series whose flow area is a fraction of the line's).
    """
    plant = truth.plant
    c_v, p_s, p_t = plant.flow_coefficient, plant.supply_pressure, plant.tank_pressure
    dp_s = truth.flow_smoothing_pressure
    # Only one metering edge per chamber is open: A is fed from supply for
    # x > 0 and drains to tank for x < 0 (B the reverse). Choosing the edge's
    # pressure drop first and taking one root per chamber is the same flow as
    # x+ root(p_s - p_A) - x- root(p_A - p_t) (the closed edge contributes an
    # exact zero), at half the roots; at x = 0 both forms are 0.
    extending = opening >= 0
    drop_a = ca.if_else(extending, p_s - p_a, p_a - p_t)
    drop_b = ca.if_else(extending, p_b - p_t, p_s - p_b)
    q_a = shutoff_opening * (c_v * (opening * signed_root(drop_a, dp_s)))
    q_b = shutoff_opening * (c_v * (-opening * signed_root(drop_b, dp_s)))
    return q_a, q_b


def valve_amplifier(u):
    """The valve amplifier's output: the command ``u`` clipped to [-1, 1]."""
    return ca.fmin(ca.fmax(u, -1), 1)


def truth_rhs_expr(truth: TruthParams, x, u, f_load_ref):
    """Right-hand side dx/dt (7,) of the truth plant, symbolic."""
    return amplified_rhs_expr(truth, x, valve_amplifier(u), f_load_ref)


def amplified_rhs_expr(truth: TruthParams, x, u_valve, f_load_ref, shutoff_opening=1.0,
                       spool_free=1.0, region: bool = False):
    """dx/dt (7,) for the amplifier output ``u_valve`` (already in [-1, 1]).

    The integrator's substeps hold the input, so the step clips it once per
    sample instead of once per right-hand side (clipping is idempotent: the
    same numbers). ``shutoff_opening`` (1 open, 0 closed) is the load-holding
    valve of :func:`valve_flows`; ``spool_free`` 0 freezes the spool where it
    is (a jammed spool: neither its position nor its velocity changes), 1
    lets it follow ``u_valve``. With the defaults (numbers 1.0) CasADi folds
    both away: the healthy plant's expressions are unchanged.

    ``region=True`` gives the same function restricted to the working region
    (piston between the stops, both pressures between the air-release and
    the relief cracking pressure): there the end-stop force and the relief
    flows are exact zeros and the cavitation guard's factor is exactly 1, so
    dropping them leaves the same doubles at 69 % of the instructions (115
    against 167 on the bench; tests/test_truth_integration.py). Only valid where the caller has
    checked the region (sim/plant/integration.py).
    """
    plant = truth.plant
    x_p, v_p, p_a, p_b, x_s, v_s, f_load = (x[i] for i in range(N_TRUTH))
    omega, zeta = truth.valve_natural_frequency, truth.valve_damping_ratio
    limit = truth.spool_travel_limit
    opening = ca.fmin(ca.fmax(x_s, -limit), limit)

    q_a, q_b = valve_flows(truth, opening, p_a, p_b, shutoff_opening)
    leakage_a_to_b = plant.leakage_coefficient * (p_a - p_b)
    area_a = plant.piston_area
    area_b = plant.area_ratio * plant.piston_area
    if region:
        # relief closed (q - 0 = q), E_eff = E' (rising + falling = 1 * q + 0)
        dp_a = plant.bulk_modulus / chamber_volume_a(plant, x_p) * (
            q_a - leakage_a_to_b - area_a * v_p)
        dp_b = plant.bulk_modulus / chamber_volume_b(plant, x_p) * (
            q_b + leakage_a_to_b + area_b * v_p)
    else:
        relief_a = truth.relief_flow_gain * ca.fmax(p_a - truth.relief_cracking_pressure, 0)
        relief_b = truth.relief_flow_gain * ca.fmax(p_b - truth.relief_cracking_pressure, 0)
        dp_a = pressure_rate(truth, p_a, chamber_volume_a(plant, x_p),
                             q_a - leakage_a_to_b - relief_a - area_a * v_p)
        dp_b = pressure_rate(truth, p_b, chamber_volume_b(plant, x_p),
                             q_b + leakage_a_to_b - relief_b + area_b * v_p)

    hydraulic = area_a * p_a - area_b * p_b
    # constant divisors as products with their reciprocals (a multiply, not a divide)
    net = hydraulic - truth_friction_force(truth, v_p) - f_load
    if not region:                   # between the stops the contact force is + 0
        net = net + end_stop_force(truth, x_p, v_p)
    accel = net * (1 / plant.moving_mass)
    if truth.load_time_constant > 0:
        d_load = (f_load_ref - f_load) * (1 / truth.load_time_constant)
    else:
        d_load = 0 * f_load          # ideal source: F_load is set to the reference
    return ca.vertcat(v_p, accel, dp_a, dp_b, spool_free * v_s,
                      spool_free * (omega ** 2 * (u_valve - x_s) - 2 * zeta * omega * v_s),
                      d_load)


def sensor_expr(truth: TruthParams, x, noise_volt):
    """Measured [x_p, p_A, p_B] in SI from 0..full-scale transducers and the ADC.

    Each channel: voltage = (value - low) * full_scale / span + noise, clipped
    to [0, full_scale] (transducer output limits), rounded to the nearest of
    the 2^bits - 1 ADC steps, scaled back to SI. The position transducer's
    0 V is at ``-overtravel`` (:attr:`design.Params.position_sensor_span`),
    the pressure transducers' at 0 Pa.
    """
    values = tuple(x[TRUTH_STATE_NAMES.index(name)] for name in SENSED_STATES)
    return sensor_reading_expr(truth, values, noise_volt)


def sensor_channels(truth: TruthParams) -> tuple[tuple[float, float], ...]:
    """(SI value at 0 V, SI span of 0 V .. full scale) of x_p, p_A, p_B."""
    design = truth.design
    low, high = design.position_sensor_span
    return ((low, high - low), (0.0, design.pressure_sensor_max),
            (0.0, design.pressure_sensor_max))


def sensor_reading_expr(truth: TruthParams, values, noise_volt):
    """The ADC readings [SI] of the transducer inputs ``values`` (x_p, p_A, p_B) plus
    ``noise_volt`` [V] at the transducers' outputs (see :func:`sensor_expr`)."""
    full_scale = truth.design.full_scale_voltage
    levels = 2.0 ** truth.adc_bits - 1
    out = []
    for i, (value, (low, span)) in enumerate(zip(values, sensor_channels(truth), strict=True)):
        shifted = value if low == 0.0 else value - low
        volt = ca.fmin(ca.fmax(shifted * full_scale / span + noise_volt[i], 0), full_scale)
        code = ca.floor(volt / full_scale * levels + 0.5)
        reading = code / levels * span
        out.append(reading if low == 0.0 else reading + low)
    return ca.vertcat(*out)
