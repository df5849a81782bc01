"""Safety definitions of the PLC wrapper: status bits, return codes, limits, input checks.

Everything the hand-written guards in ``templates/hydrosmc*.c.in`` compare
against is derived from the parameter file in :mod:`codegen.limits`
(:class:`SafetyLimits`); the status bits, their reactions and recoveries and
the return codes are defined once here (:data:`STATUS_BITS`,
:data:`REACTIONS`, :data:`RETURN_CODES`) for the C header, the Python tests
and the docs' table. The reasoning behind every limit is in ``docs/safety.md``.

:func:`check_codegen_inputs` refuses a parameter set that would give a
controller whose guards or observer gains contradict the design, with a
message that names the parameter-file key.
"""
from __future__ import annotations

import math
from dataclasses import asdict, fields

import casadi as ca
import numpy as np

from design import numeric_range
from design.gain_rules import observer_lipschitz
from design.hosm_observer import load_lipschitz_bound
from design.parameters import ParameterError, Params, schema_keys

from .limits import (  # noqa: F401  (re-exported: the bounds' one home is codegen.limits)
    FORCE_LIMIT_FRACTION,
    SafetyLimits,
    safety_limits,
    state_bounds,
)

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
#: error); ``warning`` bits mean the controller acts on something it limited
#: (return HYDROSMC_OK); ``info`` bits only report. Bits 0..7: the controller,
#: 8..15: sensors and the model, 16..23: parameters, 24..31: timing.
STATUS_BITS = {
    "SATURATED": (0, "info", "|u_unsat| > 1 or not finite, u clipped to [-1, 1]"),
    "NOT_INITIALIZED": (1, "fault", "step called before a successful hydrosmc_init"),
    "EVALUATION": (2, "fault", "NULL argument or a generated function returned an error"),
    "REFERENCE": (3, "fault", "reference refused (not finite, too fast, a jump, outside the "
                  "soft limits or unable to stop inside them): the piston is held where it is"),
    "NUMERIC": (4, "fault", "the generated step gave a non-finite result; memory kept"),
    "STATE_LIMITED": (5, "info", "an observer or filter state was clamped to its bound"),
    "FORCE_LIMIT": (6, "info", "measured hydraulic force within 5 % of what supply allows"),
    "MEMORY": (7, "fault", "controller memory was not finite or out of its bounds"),
    "SENSOR_NOT_FINITE": (8, "fault", "x_p, p_A or p_B is NaN or infinite"),
    "POSITION_RANGE": (9, "fault", "x_p at or beyond a rail of its transducer (wire break, "
                       "short) or not finite"),
    "PRESSURE_A_RANGE": (10, "fault", "p_A not finite or outside the valid pressure band"),
    "PRESSURE_B_RANGE": (11, "fault", "p_B not finite or outside the valid pressure band"),
    "POSITION_JUMP": (12, "fault", "x_p moved more than the largest one-sample motion, or the "
                      "reading after a fault is not where the held piston was"),
    "MASS_BALANCE_A": (13, "fault", "chamber A's oil balance (valve flow from u, motion, "
                       "compression) violated beyond noise and tolerances"),
    "RECOVERING": (14, "fault", "signals valid again, waiting for the recovery samples"),
    "MASS_BALANCE_B": (15, "fault", "chamber B's oil balance violated beyond noise and "
                       "tolerances"),
    "PARAMS_REJECTED": (16, "info", "the last parameter set was refused; previous set in use"),
    "PARAMS_INVALID": (17, "fault", "the active parameters (ctl->params) fail the check"),
    "TIMING": (24, "fault", "the cycle counter did not advance by one (a missed, late or "
               "repeated cycle) and the gap cannot be bridged"),
    "CYCLE_BRIDGED": (25, "warning", "one missed cycle: the controller stepped over both samples "
                      "(the elapsed time) with the readings interpolated"),
}

#: The reaction and the recovery of every non-info bit (the one table of
#: docs/safety.md and the README): name -> (reaction, recovery). Reactions:
#: ``shut_off`` u = 0 and enable = 0 (the load-holding valve closes), ``hold``
#: u = 0 with enable = 1 (the zero-lapped valve locks the chambers; the
#: observer and the mass balances keep running), ``bridge`` two steps over
#: the elapsed time (a warning: the controller's own u).
#: Recoveries: ``init`` latched until hydrosmc_init (the fault cannot be seen
#: to have gone: while the piston is held every model check is satisfied),
#: ``samples`` by itself once RECOVERY_SAMPLES consecutive samples are valid
#: (the condition is visible in every sample it is present; the observer
#: restarts at the reading), ``reference`` once a valid reference within the
#: jump bound of the held position arrives, ``set_params`` after a valid
#: hydrosmc_set_params or hydrosmc_init, ``next`` on the next sample.
REACTIONS = {
    "NOT_INITIALIZED": ("shut_off", "init"),
    "EVALUATION": ("shut_off", "next"),
    "REFERENCE": ("hold", "reference"),
    "NUMERIC": ("shut_off", "samples"),
    "MEMORY": ("shut_off", "samples"),
    "SENSOR_NOT_FINITE": ("shut_off", "samples"),
    "POSITION_RANGE": ("shut_off", "samples"),
    "PRESSURE_A_RANGE": ("shut_off", "samples"),
    "PRESSURE_B_RANGE": ("shut_off", "samples"),
    "POSITION_JUMP": ("shut_off", "init"),
    "MASS_BALANCE_A": ("shut_off", "init"),
    "MASS_BALANCE_B": ("shut_off", "init"),
    "RECOVERING": ("hold", "samples"),
    "PARAMS_INVALID": ("shut_off", "set_params"),
    "TIMING": ("shut_off", "samples"),
    "CYCLE_BRIDGED": ("bridge", "next"),
}

#: Faults after which the observer restarts at the reading and the recovery
#: count starts again (REACTIONS: "samples").
RESTART_FAULTS = tuple(n for n, (_, recovery) in REACTIONS.items() if recovery == "samples"
                       and n != "RECOVERING")
#: Faults that latch until hydrosmc_init (REACTIONS: "init", except NOT_INITIALIZED).
LATCHED_FAULTS = tuple(n for n, (_, recovery) in REACTIONS.items() if recovery == "init"
                       and n != "NOT_INITIALIZED")
#: Faults that drop the drive enable (REACTIONS: "shut_off").
SHUTOFF_FAULTS = tuple(n for n, (reaction, _) in REACTIONS.items() if reaction == "shut_off")

#: Valve command on every fault: spool centred (see docs/safety.md).
SAFE_U = 0.0
#: Consecutive valid samples with u = SAFE_U (and the shut-off valve open
#: again) after a fault that recovers by itself (REACTIONS: "samples").
RECOVERY_SAMPLES = 20
#: Largest run-time parameter accepted (every gain, nu, F_c0).
PARAMETER_LIMIT = 1e12
#: Headroom the compiled-in defaults must leave below PARAMETER_LIMIT.
DEFAULT_HEADROOM = 1e3
#: One missed PLC cycle is bridged (the controller steps over both samples)
#: at most once in this many cycles; a second one sooner is TIMING.
BRIDGE_SPACING = RECOVERY_SAMPLES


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
    nyquist_rad = math.pi / tau
    if params.observer_load_bandwidth >= nyquist_rad:
        raise InconsistentParameters(
            f"{where}: observer.load_bandwidth_hz = "
            f"{params.observer_load_bandwidth / (2 * math.pi)!r}"
            f" must be below the Nyquist frequency 1/(2 sampling.sample_time) = "
            f"{0.5 / tau!r} Hz: the observer gains are derived from it (L of (37))")
    # after the sample-time checks: the representability check derives the monitor's
    # limits from tau (a tau past Nyquist divides by zero in the drift window)
    if precision is not None:
        check_representable(params, precision, gain_names, default_gains)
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
