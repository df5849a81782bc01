"""Safety definitions of the PLC wrapper: status bits, return codes, limits, input checks.

Everything the hand-written guards in ``templates/hydrosmc.c.in`` compare
against is derived here from the parameter file (:class:`SafetyLimits`), and
the status bits and return codes are defined once (:data:`STATUS_BITS`,
:data:`RETURN_CODES`) for the C header and for the Python tests. The
reasoning behind every limit is in ``docs/safety.md``.

:func:`check_codegen_inputs` refuses a parameter set that would give a
controller whose guards or observer gains contradict the design, with a
message that names the parameter-file key.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import casadi as ca
import numpy as np

from design import numeric_range
from design.gain_rules import observer_lipschitz
from design.hosm_observer import load_lipschitz_bound
from design.parameters import ParameterError, Params, schema_keys

#: Return codes of hydrosmc_init / hydrosmc_set_params / hydrosmc_step: name -> (value, meaning).
RETURN_CODES = {
    "OK": (0, "success"),
    "ERR_NULL": (-1, "a pointer argument was NULL"),
    "ERR_NOT_INITIALIZED": (-2, "hydrosmc_init was not called (or was refused)"),
    "ERR_EVALUATION": (-3, "a generated function reported an error"),
    "ERR_PARAMS": (-4, "parameter set refused; the previous set stays active"),
    "ERR_FAULT": (-5, "a fault bit is set: output u is HYDROSMC_SAFE_U"),
    "ERR_RANGE": (-6, "x_p0 of hydrosmc_init is not a valid position"),
}

#: Status word bits: name -> (bit, kind, meaning). ``fault`` bits replace u by
#: HYDROSMC_SAFE_U (and make hydrosmc_step return HYDROSMC_ERR_FAULT or another
#: error); ``info`` bits only report.
STATUS_BITS = {
    "SATURATED": (0, "info", "|u_unsat| > 1 or not finite, u clipped to [-1, 1]"),
    "NOT_INITIALIZED": (1, "fault", "step called before a successful hydrosmc_init"),
    "EVALUATION": (2, "fault", "NULL argument or a generated function returned an error"),
    "REFERENCE": (3, "fault", "x_d, dx_d or ddx_d not finite or outside its limits"),
    "NUMERIC": (4, "fault", "the generated step gave a non-finite result; memory kept"),
    "STATE_LIMITED": (5, "info", "an observer or filter state was clamped to its bound"),
    "FORCE_LIMIT": (6, "info", "measured hydraulic force within 5 % of what supply allows"),
    "MEMORY": (7, "fault", "controller memory was not finite or out of its bounds"),
    "SENSOR_NOT_FINITE": (8, "fault", "x_p, p_A or p_B is NaN or infinite"),
    "POSITION_RANGE": (9, "fault", "x_p not finite or outside the stroke band"),
    "PRESSURE_A_RANGE": (10, "fault", "p_A not finite or outside the valid pressure band"),
    "PRESSURE_B_RANGE": (11, "fault", "p_B not finite or outside the valid pressure band"),
    "POSITION_JUMP": (12, "fault", "|z_0 - x_p| above the largest one-sample motion"),
    "POSITION_FROZEN": (13, "fault", "x_p unchanged while the valve passed oil for more travel "
                        "than the jump bound"),
    "RECOVERING": (14, "fault", "signals valid again, waiting for the recovery samples"),
    "PARAMS_REJECTED": (16, "info", "the last parameter set was refused; previous set in use"),
    "PARAMS_INVALID": (17, "fault", "the active parameters (ctl->params) fail the check"),
}

#: Faults after which the observer is re-initialized and the recovery count
#: restarts (everything except a bad reference, which does not touch the
#: observer: it keeps running and u is safe for that sample only).
LATCHING_FAULTS = ("NUMERIC", "MEMORY", "SENSOR_NOT_FINITE", "POSITION_RANGE",
                   "PRESSURE_A_RANGE", "PRESSURE_B_RANGE", "POSITION_JUMP",
                   "POSITION_FROZEN", "PARAMS_INVALID")

#: Valve command on every fault: spool centred (see docs/safety.md).
SAFE_U = 0.0

# --- tolerances of the guards (the only numbers of their own; docs/safety.md) ---
#: Position band beyond [0, stroke] still accepted [fraction of the stroke]:
#: potentiometer offset and the end stops' deflection.
POSITION_TOLERANCE = 0.01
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
#: POSITION_JUMP is armed after the residual stayed within jump_bound this
#: many consecutive samples (the observer has converged after init/restart) ...
JUMP_ARM_SAMPLES = 20
#: ... before that, only a residual above this fraction of the stroke is a jump.
START_RESIDUAL_FRACTION = 0.1
#: FORCE_LIMIT when |F_L| exceeds this fraction of the supply-limited force.
FORCE_LIMIT_FRACTION = 0.95
#: Consecutive valid samples with u = SAFE_U after a latching fault.
RECOVERY_SAMPLES = 20
#: Servo-valve lag the oil balance of POSITION_FROZEN allows for [s]: the
#: command leads the spool, so the commanded flow leads the real one by up
#: to this much (a full reversal counts twice). The design's valve model is
#: static; 5 ms covers valves whose -90 deg point is above ~50 Hz (the
#: simulator's 80 Hz / 0.7 valve lags 2 zeta / omega_n = 2.8 ms).
VALVE_LAG_ALLOWANCE = 5e-3
#: Largest run-time parameter accepted (every gain, nu, F_c0).
PARAMETER_LIMIT = 1e12
#: Headroom the compiled-in defaults must leave below PARAMETER_LIMIT.
DEFAULT_HEADROOM = 1e3


@dataclass(frozen=True)
class SafetyLimits:
    """Every bound the wrapper's guards use, in SI, derived from :class:`Params`.

    Attributes
    ----------
    position_min, position_max : float
        Valid x_p and x_d [m]: the stroke widened by POSITION_TOLERANCE.
    pressure_min, pressure_max : float
        Valid p_A, p_B [Pa]: tank minus 2 % of the range up to the smaller of
        supply plus 10 % of the range and the full scale plus 2 %.
    max_speed : float
        Fastest valve-driven piston speed, retracting with the whole supply
        drop across the B edge: c_v sqrt(p_s - p_t) / (alpha A_k) [m/s].
    velocity_bound : float
        |z_1|, |filter_v_prev| bound: VELOCITY_STATE_FACTOR * max_speed [m/s].
    reference_speed : float
        |dx_d| limit: BOUND_MARGIN * max_speed [m/s].
    acceleration_bound : float
        |z_2| and |ddx_d| limit: BOUND_MARGIN * A_k * p_range / m_k [m/s^2],
        twice the largest hydraulic force the sensors can measure on the mass.
    jerk_bound : float
        |z_3| limit: omega_b * acceleration_bound [m/s^3] (z_3 estimates the
        load's rate, band-limited to omega_b).
    jump_bound : float
        POSITION_JUMP threshold on |z_0 - x_p| once armed: BOUND_MARGIN *
        max_speed * tau [m], twice the farthest the piston can travel in one sample.
    start_jump_bound : float
        The same before arming: START_RESIDUAL_FRACTION * stroke [m].
    push_force, pull_force : float
        A_k (p_s - alpha p_t) and A_k (alpha p_s - p_t) [N].
    stroke, end_band : float
        Stroke and the band at either end within which a reading counts as
        at an end stop (POSITION_JUMP disarmed) [m].
    frozen_volume_bound : float
        POSITION_FROZEN when the oil the valve passed into chamber A, less what
        the measured pressure change compressed, exceeds A_k * jump_bound plus
        the valve-lag allowance 2 c_v sqrt(p_s - p_t) VALVE_LAG_ALLOWANCE [m^3]
        while the reading did not change.
    frozen_volume_cap : float
        Clamp of that running volume: the largest compression volume of
        chamber A over the valid pressure band plus twice the bound [m^3].
    """

    position_min: float
    position_max: float
    pressure_min: float
    pressure_max: float
    max_speed: float
    velocity_bound: float
    reference_speed: float
    acceleration_bound: float
    jerk_bound: float
    jump_bound: float
    start_jump_bound: float
    push_force: float
    pull_force: float
    stroke: float
    end_band: float
    frozen_volume_bound: float
    frozen_volume_cap: float
    flow_coefficient: float
    supply_pressure: float
    tank_pressure: float
    dead_volume_a: float
    bulk_modulus: float
    piston_area: float
    area_ratio: float
    moving_mass: float


def safety_limits(params: Params) -> SafetyLimits:
    """The guards' bounds for ``params`` (see :class:`SafetyLimits`)."""
    p = params
    band = POSITION_TOLERANCE * p.stroke
    max_speed = p.flow_coefficient * math.sqrt(p.supply_pressure - p.tank_pressure) / (
        p.area_ratio * p.piston_area)
    acceleration = BOUND_MARGIN * p.piston_area * p.pressure_sensor_max / p.moving_mass
    pressure_min = p.tank_pressure - PRESSURE_TOLERANCE_LOW * p.pressure_sensor_max
    pressure_max = min(p.supply_pressure + PRESSURE_TOLERANCE_HIGH * p.pressure_sensor_max,
                       (1 + PRESSURE_TOLERANCE_FULL_SCALE) * p.pressure_sensor_max)
    return SafetyLimits(
        position_min=-band, position_max=p.stroke + band,
        pressure_min=pressure_min, pressure_max=pressure_max,
        max_speed=max_speed, velocity_bound=VELOCITY_STATE_FACTOR * max_speed,
        reference_speed=BOUND_MARGIN * max_speed,
        acceleration_bound=acceleration,
        jerk_bound=p.observer_load_bandwidth * acceleration,
        jump_bound=BOUND_MARGIN * max_speed * p.sample_time,
        start_jump_bound=START_RESIDUAL_FRACTION * p.stroke,
        push_force=p.max_piston_force, pull_force=p.max_pull_force,
        stroke=p.stroke, end_band=band,
        frozen_volume_bound=p.piston_area * BOUND_MARGIN * max_speed * p.sample_time
        + 2 * p.flow_coefficient * math.sqrt(p.supply_pressure - p.tank_pressure)
        * VALVE_LAG_ALLOWANCE,
        frozen_volume_cap=(p.dead_volume_a + p.piston_area * (p.stroke + band)) / p.bulk_modulus
        * (pressure_max - pressure_min)
        + 2 * BOUND_MARGIN * p.piston_area * max_speed * p.sample_time
        + 4 * p.flow_coefficient * math.sqrt(p.supply_pressure - p.tank_pressure)
        * VALVE_LAG_ALLOWANCE,
        flow_coefficient=p.flow_coefficient, supply_pressure=p.supply_pressure,
        tank_pressure=p.tank_pressure, dead_volume_a=p.dead_volume_a, bulk_modulus=p.bulk_modulus,
        piston_area=p.piston_area, area_ratio=p.area_ratio, moving_mass=p.moving_mass)


def state_bounds(limits: SafetyLimits) -> dict[str, tuple[float, float]]:
    """Clamp interval of every controller state (``design.controller.CONTROLLER_STATE_NAMES``)."""
    v, a, j = limits.velocity_bound, limits.acceleration_bound, limits.jerk_bound
    return {"z0": (limits.position_min, limits.position_max), "z1": (-v, v), "z2": (-a, a),
            "z3": (-j, j), "filter_x_prev": (limits.position_min, limits.position_max),
            "filter_v_prev": (-v, v)}


#: Run-time parameter rules: name -> (lowest allowed, inclusive?). Every value
#: must also be finite and at most PARAMETER_LIMIT. kv may be 0: rule (R3) of
#: design/gain_rules.py gives it when the valve is near the oil column.
PARAMETER_RULES = {"k0": (0.0, False), "kp": (0.0, False), "kv": (0.0, True),
                   "nu": (0.0, True), "F_c0": (0.0, True), "mu0": (0.0, False),
                   "mu1": (0.0, False), "mu2": (0.0, False), "mu3": (0.0, False)}


def parameter_problems(names, values) -> list[str]:
    """Why the run-time parameters ``values`` (order ``names``) would be refused."""
    problems = []
    for name, value in zip(names, values, strict=True):
        low, inclusive = PARAMETER_RULES[name]
        value = float(value)
        if not math.isfinite(value):
            problems.append(f"{name} = {value!r} is not finite")
        elif value < low or (value == low and not inclusive):
            problems.append(f"{name} = {value!r} must be {'>=' if inclusive else '>'} {low}")
        elif value > PARAMETER_LIMIT:
            problems.append(f"{name} = {value!r} exceeds the limit {PARAMETER_LIMIT:g}")
    return problems


class InconsistentParameters(ParameterError):
    """A parameter set that loads but cannot give a safe, consistent controller."""


def check_representable(params: Params, precision: str, gain_names, default_gains) -> None:
    """Refuse parameters whose derived numbers the ``precision`` C cannot hold with margin.

    The rule of :mod:`design.numeric_range` (every quantity within
    ``[sqrt(R_min), sqrt(R_max)]`` of the precision), applied here to what
    code generation derives beyond the loader's list: the design quantities
    again (a ``Params`` built in code skips the loader), every bound of
    :func:`safety_limits` (the state bounds, the frozen-volume bounds, the
    band edges), the observer's Lipschitz bound L and the compiled-in
    default run-time parameters.

    Raises
    ------
    InconsistentParameters
        Naming the quantity, the parameter-file keys it comes from and the range.
    """
    where = params.source
    values = {f.name: getattr(params, f.name) for f in fields(Params) if f.name != "source"}
    problem = numeric_range.first_problem(values, schema_keys(), precision)
    if problem is not None:
        raise InconsistentParameters(f"{where}: {problem}")
    low, high = numeric_range.representable_range(precision)
    derived = {f"safety bound {name}": value
               for name, value in asdict(safety_limits(params)).items()}
    derived["observer Lipschitz bound L"] = load_lipschitz_bound(params)
    derived.update({f"default {name}": float(value)
                    for name, value in zip(gain_names, default_gains, strict=True)})
    for name, value in derived.items():
        if value != 0.0 and not (math.isfinite(value) and low <= abs(value) <= high):
            raise InconsistentParameters(
                f"{where}: {name} = {value:.3g} is outside [{low:.2g}, {high:.2g}], where the "
                f"generated {precision} C keeps it and its products finite "
                f"(docs/safety.md, parameter refusals)")


def check_emitted_constants(functions, precision: str, where: str) -> None:
    """Refuse a design whose generated C would fold in a constant outside the range.

    Every nonzero constant of every function's instruction list (what CasADi
    writes into the C as a literal) must lie within
    :func:`design.numeric_range.representable_range` of ``precision``; the
    last check before anything is emitted, behind the per-key rules.
    """
    low, high = numeric_range.representable_range(precision)
    for function in functions:
        for k in range(function.n_instructions()):
            if function.instruction_id(k) != ca.OP_CONST:
                continue
            value = float(function.instruction_constant(k))
            if value != 0.0 and not (math.isfinite(value) and low <= abs(value) <= high):
                raise InconsistentParameters(
                    f"{where}: the generated {function.name()} would contain the constant "
                    f"{value:.3g}, outside [{low:.2g}, {high:.2g}] where the {precision} C "
                    f"keeps it and its products finite (docs/safety.md, parameter refusals)")


def check_codegen_inputs(params: Params, gain_names, default_gains,
                         precision: str | None = None) -> None:
    """Refuse inputs of code generation that contradict the design.

    Parameters
    ----------
    params : Params
        The parameter set (may come from ``dataclasses.replace``, so the
        loader's own checks are repeated where the guards rely on them).
    gain_names, default_gains : sequences
        The run-time parameters compiled in as ``hydrosmc_default_params``.
    precision : {"double", "float"}, optional
        Also apply :func:`check_representable` for this precision.

    Raises
    ------
    InconsistentParameters
        Naming the parameter-file key (or the default parameter) and its value.
    """
    where = params.source
    tau = params.sample_time
    if not (math.isfinite(tau) and tau > 0):
        raise InconsistentParameters(f"{where}: sampling.sample_time must be positive and "
                                     f"finite, got {tau!r}")
    if precision is not None:
        check_representable(params, precision, gain_names, default_gains)
    nyquist_rad = math.pi / tau
    if params.observer_load_bandwidth >= nyquist_rad:
        raise InconsistentParameters(
            f"{where}: observer.load_bandwidth_hz = "
            f"{params.observer_load_bandwidth / (2 * math.pi)!r}"
            f" must be below the Nyquist frequency 1/(2 sampling.sample_time) = "
            f"{0.5 / tau!r} Hz: the observer gains are derived from it (L of (37))")
    if params.supply_pressure > params.pressure_sensor_max:
        raise InconsistentParameters(
            f"{where}: supply.supply_pressure_bar = {params.supply_pressure / 1e5!r} exceeds "
            f"sensors.pressure_range_bar = {params.pressure_sensor_max / 1e5!r}: the pressure "
            f"guards could not tell a working pressure from a sensor fault")
    if params.min_valve_pressure_drop >= params.supply_pressure - params.tank_pressure:
        raise InconsistentParameters(
            f"{where}: guards.min_valve_pressure_drop_bar = "
            f"{params.min_valve_pressure_drop / 1e5!r} must be below the supply-tank drop "
            f"{(params.supply_pressure - params.tank_pressure) / 1e5!r} bar")
    names = list(gain_names)
    values = [float(v) for v in np.asarray(default_gains, dtype=float)]
    problems = parameter_problems(names, values)
    if problems:
        raise InconsistentParameters(f"{where}: default run-time parameters refused by the "
                                     f"wrapper's own check: {'; '.join(problems)}")
    for name, value in zip(names, values, strict=True):
        if value > PARAMETER_LIMIT / DEFAULT_HEADROOM:
            raise InconsistentParameters(
                f"{where}: default {name} = {value!r} leaves less than {DEFAULT_HEADROOM:g}x "
                f"headroom below the run-time limit {PARAMETER_LIMIT:g}")
    observer = dict(zip(names, values, strict=True))
    lipschitz = observer_lipschitz(params)
    mu = [observer[f"mu{i}"] for i in range(4)]
    if not mu[3] > lipschitz:
        raise InconsistentParameters(
            f"{where}: observer gain mu3 = {mu[3]!r} must exceed the Lipschitz bound "
            f"L = {lipschitz!r} m/s^4 the default gains are designed for (design/gain_rules.py "
            f"(R5): the smaller of (37) from observer.load_bandwidth_hz and the noise bound "
            f"from observer.velocity_noise_budget_mm_s): z_3 must outrun the load's second "
            f"derivative")
