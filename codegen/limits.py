"""Every bound the PLC wrapper's guards compare against, derived from the parameter file.

:func:`safety_limits` turns a :class:`design.Params` into a
:class:`SafetyLimits` (SI); :mod:`codegen.wrapper` writes each field into
``hydrosmc.h`` as a macro. The numbers of their own that enter are the
tolerances below, each with its reason; the derivations are in
docs/safety.md ("Status word", "Detection by models", "Soft limits").
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from design.monitor import spool_lag_discrete
from design.parameters import Params

# --- tolerances of the guards (the only numbers of their own; docs/safety.md) ---
#: A position reading is refused this far (fraction of the overtravel) from a
#: rail of the transducer: halfway between the end stop and the rail, where
#: neither a piston on its stop (0.1 mm deflection) nor a rail plus noise is.
RAIL_FRACTION = 0.5
#: Pressure accepted below tank [fraction of the sensor range]: transducer offset.
PRESSURE_TOLERANCE_LOW = 0.02
#: Pressure accepted above supply [fraction of the sensor range]: relief-valve
#: overshoot and the pressure peak of stopping the moving mass.
PRESSURE_TOLERANCE_HIGH = 0.10
#: Pressure accepted above the sensor's full scale [fraction of the range].
PRESSURE_TOLERANCE_FULL_SCALE = 0.02
#: Reference, z_2, z_3 bounds and the jump threshold: this factor times the physical limit.
BOUND_MARGIN = 2.0
#: |z_1| bound in units of the fastest valve-driven speed. Wider than the
#: others: from the design's start-up state (z_2 = 0) under a held load the
#: observer's velocity overshoots to 6.1 m/s = 7.2 x that speed at 1.1 kN
#: (docs/safety.md), and the bound must never alter a run the design handles.
VELOCITY_STATE_FACTOR = 20.0
#: FORCE_LIMIT when |F_L| exceeds this fraction of the supply-limited force.
FORCE_LIMIT_FRACTION = 0.95
#: The mass balances' residuals are flagged beyond this many standard deviations
#: of the reading noise (Gaussian: 2e-9 per check and sample, so 0.004 false
#: alarms expected over 100 runs of 10 000 samples and four checks).
NOISE_SIGMAS = 6.0
#: The mass balances are summed over a window of this length [s] (a leaky sum,
#: factor 1 - tau / window per sample): long enough that a pressure reading
#: drifting by 1 bar/s is seen within seconds, short enough that a model error
#: within the tolerances never adds up to a threshold.
MONITOR_WINDOW = 0.2
#: The chamber-sum balance (both chambers' oil together: the internal leakage
#: cancels) is also summed over this longer window [s], for a slow pressure
#: drift: the drift's compression grows with the window while the noise floor
#: does not and the model's tolerances grow only with the flow actually
#: passed, so at rest the drift outgrows them; a move's tolerances (hundreds of
#: times a drift's compression) fade from the sum within a second of rest.
DRIFT_WINDOW = 0.5
#: The long sum is updated once per block of DRIFT_WINDOW / DRIFT_BLOCKS
#: (62 samples at 1 kHz) from the short sums, so it costs the wrapper about one
#: accumulation per sample (docs/safety.md, "The chamber-sum drift check").
DRIFT_BLOCKS = 8
#: The valve's bandwidth is taken as known within this factor either way (a
#: data sheet's -90 deg point is typical, not guaranteed): the spool's lag
#: 2 zeta / omega is known to within (factor - 1) of itself.
VALVE_BANDWIDTH_FACTOR = 1.5
#: Mismatch of the two metering edges of one valve, as a share of the flow
#: tolerance (servo valves' edges are matched within 1-2 %): unlike a common
#: flow-gain error it adds up over a back-and-forth motion instead of cancelling.
EDGE_TOLERANCE_SHARE = 0.2
#: Largest spool opening the spool model reaches from |u| <= 1 (its overshoot),
#: with margin: a bound of the monitor's memory, not a threshold.
SPOOL_MODEL_LIMIT = 2.0


@dataclass(frozen=True)
class SafetyLimits:
    """Every bound the wrapper's guards use, in SI, derived from :class:`Params`.

    Attributes
    ----------
    position_min, position_max : float
        Valid x_p [m]: the transducer's rails (``-overtravel``, ``stroke +
        overtravel``) moved in by RAIL_FRACTION of the overtravel. At or
        beyond them a reading is a wire break or a short.
    pressure_min, pressure_max : float
        Valid p_A, p_B [Pa]: tank minus 2 % of the range up to the smaller of
        supply plus 10 % of the range and the full scale plus 2 %.
    soft_min, soft_max : float
        The band the reference must stay in [m]: the stroke less the soft-limit margin.
    soft_stop_factor : float
        A reference at x_d moving at dx_d comes to rest at
        ``x_d + soft_stop_factor dx_d |dx_d|`` [s^2/m]: decelerating at
        ``v_max^2 / margin`` (the fastest valve-driven speed stops within half
        the margin), ``soft_stop_factor = margin / (2 v_max^2)``.
    max_speed : float
        Fastest valve-driven piston speed, retracting with the whole supply
        drop across the B edge: c_v sqrt(p_s - p_t) / (alpha A_k) [m/s].
    velocity_bound, reference_speed, acceleration_bound, jerk_bound : float
        |z_1| (VELOCITY_STATE_FACTOR v_max), |dx_d| (BOUND_MARGIN v_max), |z_2|
        and |ddx_d| (BOUND_MARGIN A_k p_range / m_k), |z_3| (omega_b times that).
    jump_bound : float
        POSITION_JUMP threshold on |x_p(k) - x_p(k-1)| (always armed): BOUND_MARGIN *
        max_speed * tau [m], twice the farthest the piston can travel in one
        sample; also how far a reference may move in one sample, and how
        close it must come to a held reference to be taken again.
    restart_bound : float
        After a fault that held the piston, the first valid reading must be
        within this of the last one [m]: the jump bound plus what the piston
        travels while the valve closes, v_max times twice the spool's lag.
    push_force, pull_force : float
        A_k (p_s - alpha p_t) and A_k (alpha p_s - p_t) [N].
    noise_position, noise_pressure : float
        NOISE_SIGMAS sqrt(2) times the RMS error of one reading of position [m]
        and of pressure [Pa]: the noise of a difference of two readings.
    flow_tolerance, edge_tolerance, compliance_tolerance : float
        Relative errors the mass balances allow: of the valve's flow (the
        parameter file's), between its edges (EDGE_TOLERANCE_SHARE of that),
        of the compression (the file's bulk-modulus tolerance).
    lag_tolerance : float
        (VALVE_BANDWIDTH_FACTOR - 1) 2 zeta / omega / tau [-]: the spool's lag
        error in samples; times the change of a flow per sample it is the flow
        error a valve slower or faster than the data sheet makes.
    leak : float
        1 - tau / MONITOR_WINDOW, the factor of the mass balances' leaky sums [-].
    spool_a11 .. spool_a22, spool_b1, spool_b2 : float
        :func:`design.monitor.spool_lag_discrete`.
    flow_gain_a, flow_gain_b : float
        tau c_v / A_k and tau c_v / (alpha A_k) [m/sqrt(Pa)]: travel per unit
        opening and sqrt(Pa) of drop in one sample.
    compliance_a0, compliance_b0, compliance_x : float
        V_A0 / (E' A_k), V_B0 / (E' alpha A_k) [m/Pa] and 1 / E' [1/Pa]:
        g_A = compliance_a0 + x_p compliance_x, g_B = compliance_b0 +
        (stroke - x_p) compliance_x.
    balance_bound_max : float
        The largest threshold the mass balances reach from any state the
        accepted readings lead to [m]; a larger one means the monitor's
        memory was corrupted (MEMORY).
    drift_samples : int
        Monitor samples per block of the long chamber-sum balance (>= 1).
    drift_leak : float
        Its factor per block, 1 - drift_samples tau / DRIFT_WINDOW [-].
    drift_carry : float
        drift_leak - leak^drift_samples [-]: the long sum is built from the
        short sums (:func:`design.monitor.drift_sums`), sample k of block j
        (j blocks back, m samples before its block's end) weighted
        ``drift_leak^j leak^m``.
    drift_floor : float
        The long sum's noise floor [m]: NOISE_SIGMAS kappa ((1 - alpha)
        sigma_x + sigma_p max(g_A + alpha g_B)), kappa =
        :func:`drift_noise_gain`, the compliance at its largest over the
        valid positions (the pressure part is a few per cent of the floor).
    lag_within, lag_boundary : float
        lag_tolerance times the relative weight steps of the long sum inside
        a block, (1 - leak) / leak, and at a block's start,
        1 - leak^(N-1) / drift_leak (summation by parts of a lag error).
    edge_scale : float
        max(1, alpha) [-]: the wrapper adds |f_A| + |f_B| per sample (fewer
        instructions), times this an upper bound of |f_A| + alpha |f_B|.
    drift_bound_max : float
        The largest long-sum threshold valid memory gives [m] (MEMORY above).
    """

    position_min: float
    position_max: float
    pressure_min: float
    pressure_max: float
    soft_min: float
    soft_max: float
    soft_stop_factor: float
    max_speed: float
    velocity_bound: float
    reference_speed: float
    acceleration_bound: float
    jerk_bound: float
    jump_bound: float
    restart_bound: float
    push_force: float
    pull_force: float
    stroke: float
    supply_pressure: float
    tank_pressure: float
    piston_area: float
    area_ratio: float
    moving_mass: float
    noise_position: float
    noise_pressure: float
    flow_tolerance: float
    edge_tolerance: float
    compliance_tolerance: float
    lag_tolerance: float
    leak: float
    spool_a11: float
    spool_a12: float
    spool_a21: float
    spool_a22: float
    spool_b1: float
    spool_b2: float
    flow_gain_a: float
    flow_gain_b: float
    compliance_a0: float
    compliance_b0: float
    compliance_x: float
    balance_bound_max: float
    drift_samples: int
    drift_leak: float
    drift_carry: float
    drift_floor: float
    lag_within: float
    lag_boundary: float
    edge_scale: float
    drift_bound_max: float


def max_speed(p: Params) -> float:
    """Fastest valve-driven piston speed c_v sqrt(p_s - p_t) / (alpha A_k) [m/s]."""
    return p.flow_coefficient * math.sqrt(p.supply_pressure - p.tank_pressure) / (
        p.area_ratio * p.piston_area)


def _balance_bound_max(p: Params, pressure_min: float, pressure_max: float, noise_position: float,
                       noise_pressure: float, leak: float, lag: float) -> float:
    """The largest mass-balance threshold valid readings can produce [m] (see SafetyLimits)."""
    drop = (pressure_max - pressure_min) + (p.supply_pressure - p.tank_pressure)
    gain = p.sample_time * p.flow_coefficient / (p.area_ratio * p.piston_area)   # the larger
    flow = gain * SPOOL_MODEL_LIMIT * math.sqrt(drop)
    span = p.stroke + 2.0 * p.position_overtravel
    compliance = (max(p.dead_volume_a / p.piston_area,
                      p.dead_volume_b / (p.area_ratio * p.piston_area)) + span) / p.bulk_modulus
    compression = compliance * (pressure_max - pressure_min)
    sums = 1.0 / (1.0 - leak)
    return 2.0 * (noise_position + noise_pressure * compliance
                  + (1.0 + EDGE_TOLERANCE_SHARE) * p.flow_tolerance * flow * sums
                  + p.bulk_modulus_tolerance * compression * sums + lag * 2.0 * flow)


def drift_noise_gain(leak: float, drift_leak: float, samples: int) -> float:
    """kappa [-]: RMS of the long sum's noise over the RMS of one reading.

    A reading's noise n enters the sum through its differences, sum_k w_k
    (n_k - n_(k-1)) = w_n n_n + sum_k n_k (w_k - w_(k+1)): weight 1 on the
    newest reading and the weight steps on the older ones. Inside a block the
    steps are w (1 - leak), between blocks drift_leak - leak^(N-1) times the
    block's weight; summed in closed form (independent readings).
    """
    n = samples
    within = (1.0 - leak) ** 2 * (1.0 - leak ** (2 * (n - 1))) / (1.0 - leak * leak)
    boundary = (drift_leak - leak ** (n - 1)) ** 2
    return math.sqrt(1.0 + (within + boundary) / (1.0 - drift_leak * drift_leak))


def _drift_bound_max(p: Params, pressure_min: float, pressure_max: float, kappa: float,
                     leak: float, drift_leak: float, samples: int, lag: float) -> float:
    """The largest long-sum threshold valid readings can produce [m] (see SafetyLimits)."""
    drop = (pressure_max - pressure_min) + (p.supply_pressure - p.tank_pressure)
    gain = p.sample_time * p.flow_coefficient / p.piston_area
    flow = 2.0 * gain * SPOOL_MODEL_LIMIT * math.sqrt(drop) * max(1.0, 1.0 / p.area_ratio,
                                                                  p.area_ratio)
    span = p.stroke + 2.0 * p.position_overtravel
    compliance = (p.dead_volume_a / p.piston_area + p.dead_volume_b / p.piston_area
                  + 2.0 * span) / p.bulk_modulus                 # g_A + alpha g_B
    sums = samples / (1.0 - drift_leak)                          # sum of the weights
    steps = (1.0 - leak) / leak + max(0.0, 1.0 - leak ** (samples - 1) / drift_leak)
    floor = NOISE_SIGMAS * kappa * (p.position_noise_rms + p.pressure_noise_rms * compliance)
    return 2.0 * (floor + ((1.0 + EDGE_TOLERANCE_SHARE) * p.flow_tolerance * flow
                           + p.bulk_modulus_tolerance * compliance * (pressure_max - pressure_min))
                  * sums + lag * flow * (1.0 + steps * sums))


def safety_limits(params: Params) -> SafetyLimits:
    """The guards' bounds for ``params`` (see :class:`SafetyLimits`)."""
    p = params
    speed = max_speed(p)
    acceleration = BOUND_MARGIN * p.piston_area * p.pressure_sensor_max / p.moving_mass
    pressure_min = p.tank_pressure - PRESSURE_TOLERANCE_LOW * p.pressure_sensor_max
    pressure_max = min(p.supply_pressure + PRESSURE_TOLERANCE_HIGH * p.pressure_sensor_max,
                       (1 + PRESSURE_TOLERANCE_FULL_SCALE) * p.pressure_sensor_max)
    rail_low, rail_high = p.position_sensor_span
    band = RAIL_FRACTION * p.position_overtravel
    spool_lag = 2.0 * p.valve_damping_ratio / p.valve_natural_frequency
    jump = BOUND_MARGIN * speed * p.sample_time
    noise_position = NOISE_SIGMAS * math.sqrt(2.0) * p.position_noise_rms
    noise_pressure = NOISE_SIGMAS * math.sqrt(2.0) * p.pressure_noise_rms
    leak = 1.0 - p.sample_time / MONITOR_WINDOW
    lag = (VALVE_BANDWIDTH_FACTOR - 1.0) * spool_lag / p.sample_time
    a_d, b_d = spool_lag_discrete(p)
    drift_samples = max(1, int(round(DRIFT_WINDOW / (DRIFT_BLOCKS * p.sample_time))))
    drift_leak = max(0.0, 1.0 - drift_samples * p.sample_time / DRIFT_WINDOW)
    kappa = drift_noise_gain(leak, drift_leak, drift_samples)
    compliance_sum = max(                 # g_A + alpha g_B, linear in x_p: at an end
        (p.dead_volume_a / p.piston_area + x) / p.bulk_modulus
        + p.area_ratio * (p.dead_volume_b / (p.area_ratio * p.piston_area) + p.stroke - x)
        / p.bulk_modulus for x in (rail_low + band, rail_high - band))
    return SafetyLimits(
        position_min=rail_low + band, position_max=rail_high - band,
        pressure_min=pressure_min, pressure_max=pressure_max,
        soft_min=p.soft_limit_margin, soft_max=p.stroke - p.soft_limit_margin,
        soft_stop_factor=p.soft_limit_margin / (2.0 * speed * speed),
        max_speed=speed, velocity_bound=VELOCITY_STATE_FACTOR * speed,
        reference_speed=BOUND_MARGIN * speed, acceleration_bound=acceleration,
        jerk_bound=p.observer_load_bandwidth * acceleration,
        jump_bound=jump, restart_bound=jump + 2.0 * speed * spool_lag,
        push_force=p.max_piston_force, pull_force=p.max_pull_force, stroke=p.stroke,
        supply_pressure=p.supply_pressure, tank_pressure=p.tank_pressure,
        piston_area=p.piston_area, area_ratio=p.area_ratio, moving_mass=p.moving_mass,
        noise_position=noise_position, noise_pressure=noise_pressure,
        flow_tolerance=p.flow_tolerance, edge_tolerance=EDGE_TOLERANCE_SHARE * p.flow_tolerance,
        compliance_tolerance=p.bulk_modulus_tolerance, lag_tolerance=lag, leak=leak,
        spool_a11=float(a_d[0, 0]), spool_a12=float(a_d[0, 1]), spool_a21=float(a_d[1, 0]),
        spool_a22=float(a_d[1, 1]), spool_b1=float(b_d[0]), spool_b2=float(b_d[1]),
        flow_gain_a=p.sample_time * p.flow_coefficient / p.piston_area,
        flow_gain_b=p.sample_time * p.flow_coefficient / (p.area_ratio * p.piston_area),
        compliance_a0=p.dead_volume_a / (p.bulk_modulus * p.piston_area),
        compliance_b0=p.dead_volume_b / (p.bulk_modulus * p.area_ratio * p.piston_area),
        compliance_x=1.0 / p.bulk_modulus,
        balance_bound_max=_balance_bound_max(p, pressure_min, pressure_max, noise_position,
                                             noise_pressure, leak, lag),
        drift_samples=drift_samples, drift_leak=drift_leak,
        drift_carry=drift_leak - leak ** drift_samples,
        drift_floor=NOISE_SIGMAS * kappa * ((1.0 - p.area_ratio) * p.position_noise_rms
                                            + p.pressure_noise_rms * compliance_sum),
        lag_within=lag * (1.0 - leak) / leak,
        lag_boundary=lag * max(0.0, 1.0 - leak ** (drift_samples - 1) / drift_leak),
        edge_scale=max(1.0, p.area_ratio),
        drift_bound_max=_drift_bound_max(p, pressure_min, pressure_max, kappa, leak, drift_leak,
                                         drift_samples, lag))


def state_bounds(limits: SafetyLimits) -> dict[str, tuple[float, float]]:
    """Clamp interval of every controller state (``design.controller.CONTROLLER_STATE_NAMES``)."""
    v, a, j = limits.velocity_bound, limits.acceleration_bound, limits.jerk_bound
    return {"z0": (limits.position_min, limits.position_max), "z1": (-v, v), "z2": (-a, a),
            "z3": (-j, j), "filter_x_prev": (limits.position_min, limits.position_max),
            "filter_v_prev": (-v, v)}
