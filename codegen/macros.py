"""The macros of ``hydrosmc.h``: return codes, status bits and masks, every guard's bound.

Each bound is a field of :func:`codegen.limits.safety_limits` (derived from
the parameter file) written as a literal of the build's precision; the
masks come from the reaction table :data:`codegen.safety.REACTIONS`.
"""
from __future__ import annotations

from typing import Callable

from design import Params

from .limits import FORCE_LIMIT_FRACTION, safety_limits
from .safety import (
    BRIDGE_SPACING,
    LATCHED_FAULTS,
    PARAMETER_LIMIT,
    RECOVERY_SAMPLES,
    RESTART_FAULTS,
    RETURN_CODES,
    SAFE_U,
    SHUTOFF_FAULTS,
    STATUS_BITS,
)


def _mask(names) -> str:
    return " | ".join(f"HYDROSMC_STATUS_{name}" for name in names)


def _masks(names) -> str:
    names = list(names)
    return " \\\n    | ".join(_mask(names[i:i + 3]) for i in range(0, len(names), 3))


def define(name: str, value: str, text: str, width: int = 40) -> str:
    """``#define NAME VALUE /**< text */`` with the value column at ``width``."""
    return f"#define {name + ' ' + value:<{width}} /**< {text} */"


def guard_constants(params: Params) -> tuple[tuple[str, str, float, str], ...]:
    """The guards' constants: (name without ``HYDROSMC_``, ``"real"`` or ``"count"``,
    value, description with unit).

    ``hydrosmc.h`` writes them as macros; the Structured Text port of the
    wrapper (``codegen.st.wrapper``) as ``VAR CONSTANT``: one list, two printers.
    """
    limits = safety_limits(params)
    return (
        ("POSITION_MIN", "real", limits.position_min,
         "valid x_p, z0 from (a rail of the transducer beyond) [m]"),
        ("POSITION_MAX", "real", limits.position_max, "valid x_p, z0 up to [m]"),
        ("PRESSURE_MIN", "real", limits.pressure_min, "valid p_A, p_B from [Pa]"),
        ("PRESSURE_MAX", "real", limits.pressure_max, "valid p_A, p_B up to [Pa]"),
        ("SOFT_MIN", "real", limits.soft_min, "soft limits: the reference from [m]"),
        ("SOFT_MAX", "real", limits.soft_max, "... up to [m]"),
        ("SOFT_STOP_FACTOR", "real", limits.soft_stop_factor,
         "stopping distance per dx_d |dx_d| [s^2/m]"),
        ("VELOCITY_BOUND", "real", limits.velocity_bound,
         "bound of |z1|, |filter_v_prev| [m/s]"),
        ("REFERENCE_SPEED", "real", limits.reference_speed, "valid |dx_d| up to [m/s]"),
        ("ACCELERATION_BOUND", "real", limits.acceleration_bound,
         "bound of |z2|, |ddx_d| [m/s^2]"),
        ("JERK_BOUND", "real", limits.jerk_bound, "bound of |z3| [m/s^3]"),
        ("JUMP_BOUND", "real", limits.jump_bound,
         "POSITION_JUMP above |z0 - x_p|; largest reference step [m]"),
        ("RESTART_BOUND", "real", limits.restart_bound,
         "the reading after a fault within this of the last [m]"),
        ("PUSH_FORCE", "real", limits.push_force, "A_k (p_s - alpha p_t) [N]"),
        ("PULL_FORCE", "real", limits.pull_force, "A_k (alpha p_s - p_t) [N]"),
        ("FORCE_LIMIT_FRACTION", "real", FORCE_LIMIT_FRACTION,
         "FORCE_LIMIT above this share of them"),
        ("STROKE", "real", limits.stroke, "piston stroke [m]"),
        ("PISTON_AREA", "real", limits.piston_area, "A_k [m^2]"),
        ("AREA_RATIO", "real", limits.area_ratio, "alpha [-]"),
        ("MOVING_MASS", "real", limits.moving_mass, "m_k [kg]"),
        ("SUPPLY_PRESSURE", "real", limits.supply_pressure, "p_s [Pa]"),
        ("TANK_PRESSURE", "real", limits.tank_pressure, "p_t [Pa]"),
        ("PARAMETER_LIMIT", "real", PARAMETER_LIMIT, "largest run-time parameter"),
        ("RECOVERY_SAMPLES", "count", RECOVERY_SAMPLES,
         "valid samples with u = SAFE_U after a fault"),
        ("BRIDGE_SPACING", "count", BRIDGE_SPACING,
         "cycles between two bridged missed cycles"),
        ("NOISE_POSITION", "real", limits.noise_position,
         "mass balances: position noise floor [m]"),
        ("NOISE_PRESSURE", "real", limits.noise_pressure,
         "... pressure noise floor (times g) [Pa]"),
        ("FLOW_TOLERANCE", "real", limits.flow_tolerance, "... flow error allowed [-]"),
        ("EDGE_TOLERANCE", "real", limits.edge_tolerance, "... edge mismatch [-]"),
        ("COMPLIANCE_TOLERANCE", "real", limits.compliance_tolerance,
         "... compression error [-]"),
        ("LAG_TOLERANCE", "real", limits.lag_tolerance, "... spool lag error [samples]"),
        ("LEAK", "real", limits.leak, "... factor of the leaky sums [-]"),
        ("BALANCE_BOUND_MAX", "real", limits.balance_bound_max,
         "... largest threshold from valid memory [m]"),
        ("DRIFT_SAMPLES", "count", limits.drift_samples,
         "chamber-sum balance: monitor samples per block"),
        ("DRIFT_LEAK", "real", limits.drift_leak, "... factor of its long sums per block [-]"),
        ("DRIFT_CARRY", "real", limits.drift_carry, "... DRIFT_LEAK - LEAK^DRIFT_SAMPLES [-]"),
        ("DRIFT_FLOOR", "real", limits.drift_floor, "... noise floor [m]"),
        ("LAG_WITHIN", "real", limits.lag_within, "... lag error's weight steps in a block [-]"),
        ("LAG_BOUNDARY", "real", limits.lag_boundary, "... and between blocks [-]"),
        ("EDGE_SCALE", "real", limits.edge_scale, "... max(1, alpha) [-]"),
        ("DRIFT_BOUND_MAX", "real", limits.drift_bound_max,
         "... largest threshold from valid memory [m]"),
        ("SPOOL_A11", "real", limits.spool_a11, "spool model (s, s') update [-]"),
        ("SPOOL_A12", "real", limits.spool_a12, "[s]"),
        ("SPOOL_A21", "real", limits.spool_a21, "[1/s]"),
        ("SPOOL_A22", "real", limits.spool_a22, "[-]"),
        ("SPOOL_B1", "real", limits.spool_b1, "u to s [-]"),
        ("SPOOL_B2", "real", limits.spool_b2, "u to s' [1/s]"),
        ("FLOW_GAIN_A", "real", limits.flow_gain_a, "tau c_v / A_k [m/sqrt(Pa)]"),
        ("FLOW_GAIN_B", "real", limits.flow_gain_b, "tau c_v / (alpha A_k) [m/sqrt(Pa)]"),
        ("COMPLIANCE_A0", "real", limits.compliance_a0, "V_A0 / (E' A_k) [m/Pa]"),
        ("COMPLIANCE_B0", "real", limits.compliance_b0,
         "V_B0 / (E' alpha A_k) [m/Pa]"),
        ("COMPLIANCE_X", "real", limits.compliance_x, "1 / E' [1/Pa]"),
    )


def header_macros(params: Params, precision: str, literal: Callable[[float, str], str]) -> dict:
    """Substitutions of hydrosmc.h: return codes, status bits, masks, bounds, safe u."""

    def real(value: float) -> str:
        text = literal(value, precision)
        return f"({text})" if text.startswith("-") else text

    codes = [define(f"HYDROSMC_{name}", f"({value})" if value < 0 else str(value), text, 36)
             for name, (value, text) in RETURN_CODES.items()]
    bits = [define(f"HYDROSMC_STATUS_{name}", f"0x{1 << bit:08X}u", f"bit {bit}, {kind}: {text}",
                   46) for name, (bit, kind, text) in STATUS_BITS.items()]
    faults = [name for name, (_, kind, _) in STATUS_BITS.items() if kind == "fault"]
    warnings = [name for name, (_, kind, _) in STATUS_BITS.items() if kind == "warning"]
    values = [(f"HYDROSMC_{name}", real(value) if kind == "real" else f"{int(value)}u", text)
              for name, kind, value, text in guard_constants(params)]
    width = max(len(f"{n} {v}") for n, v, _ in values)
    return {
        "return_codes": "\n".join(codes), "status_bits": "\n".join(bits),
        "fault_mask": _masks(faults), "warning_mask": _masks(warnings),
        "restart_mask": _masks(RESTART_FAULTS), "latched_mask": _masks(LATCHED_FAULTS),
        "shutoff_mask": _masks(SHUTOFF_FAULTS),
        "safe_u": str(int(SAFE_U)) if SAFE_U == int(SAFE_U) else real(SAFE_U),
        "safety_limits": "\n".join(define(n, v, t, width) for n, v, t in values),
    }
