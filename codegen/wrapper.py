"""The PLC-facing wrapper ``hydrosmc.h`` / ``hydrosmc.c``, rendered from templates.

The struct layouts are derived from the design's own name lists
(``design.controller.MEAS_NAMES`` ...), so the wrapper cannot drift from
``controller_step``: a renamed or added input fails here, at generation time.
:func:`struct_layouts` gives the same layouts to the ctypes loader
(``cbuild/binding.py``).
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass, fields
from pathlib import Path
from string import Template
from typing import Sequence

import casadi as ca

from design import Params
from design.controller import (
    CONTROLLER_STATE_NAMES,
    GAIN_NAMES,
    MEAS_NAMES,
    MODE_NAMES,
    REF_NAMES,
    default_gains,
)

from .macros import guard_constants, header_macros  # noqa: F401  (guard_constants: re-exported for codegen.st)
from .plcshape import FP_PRAGMA
from .safety import (
    PARAMETER_RULES,
    InconsistentParameters,
    check_codegen_inputs,
    parameter_problems,
)

TEMPLATES = Path(__file__).with_name("templates")

#: Every field of the wrapper structs: name -> one-line description with unit.
FIELD_DOCS = {
    "x_p": "measured piston position [m], 0 = fully retracted",
    "p_A": "measured pressure in chamber A (piston side) [Pa]",
    "p_B": "measured pressure in chamber B (rod side) [Pa]",
    "x_d": "position reference [m]",
    "dx_d": "velocity reference, time derivative of x_d [m/s]",
    "ddx_d": "acceleration reference [m/s^2]",
    "load_compensation": "nonzero: feed the load estimate F_ext_hat forward in (16)",
    "friction_compensation": "nonzero: feed the friction estimate F_r_hat forward in (16)",
    "velocity_from_filter": "nonzero: velocity from the linear filter (41), else the HOSM observer",
    "cycle": "PLC cycle counter, one more every sample (wraps at 2^32): missed cycles are detected",
    "k0": "inner force-loop gain k_0 of (14) [1/s]",
    "kp": "position gain k_p of (16) [N/m]",
    "kv": "velocity gain k_v of (16) [N s/m]",
    "nu": "viscous friction coefficient of model (21) [N s/m]",
    "F_c0": "Coulomb friction force of model (21) [N]",
    "mu0": "HOSM observer gain mu_0 of (39)",
    "mu1": "HOSM observer gain mu_1 of (39)",
    "mu2": "HOSM observer gain mu_2 of (39)",
    "mu3": "HOSM observer gain mu_3 of (39)",
    "z0": "observer: position estimate [m]",
    "z1": "observer: velocity estimate [m/s]",
    "z2": "observer: load acceleration estimate, -F_ext/m_k [m/s^2]",
    "z3": "observer: its time derivative [m/s^3]",
    "filter_x_prev": "linear filter (41): position one sample ago [m]",
    "filter_v_prev": "linear filter (41): its last velocity output [m/s]",
    "u": "valve command, saturated to [-1, 1]",
    "v_hat": "velocity estimate used by the law [m/s]",
    "F_ext_hat": "load force estimate, positive opposes extension [N]",
    "F_r_hat": "friction force estimate [N]",
    "u_unsat": "valve command before saturation",
    "enable": "drive enable: 1 = load-holding shut-off valve open, 0 = close it (both ports)",
    "status": "status bits HYDROSMC_STATUS_*",
}

#: The argument of hydrosmc_init besides the controller and its parameters.
INIT_DOCS = {"x_p0": "piston position at rest when the controller starts [m]"}

#: controller_step input -> (C struct it comes from, element names).
STEP_INPUTS = {
    "meas": ("input", MEAS_NAMES),
    "ref": ("input", REF_NAMES),
    "state": ("state", CONTROLLER_STATE_NAMES),
    "gains": ("params", GAIN_NAMES),
    "modes": ("flags", MODE_NAMES),
}
STATE_OUTPUT = "state_next"

#: Bound of each controller state as (low, high) macros of hydrosmc.h; the
#: values are codegen.safety.state_bounds (docs/safety.md says why).
STATE_BOUND_MACROS = {
    "z0": ("HYDROSMC_POSITION_MIN", "HYDROSMC_POSITION_MAX"),
    "z1": ("-HYDROSMC_VELOCITY_BOUND", "HYDROSMC_VELOCITY_BOUND"),
    "z2": ("-HYDROSMC_ACCELERATION_BOUND", "HYDROSMC_ACCELERATION_BOUND"),
    "z3": ("-HYDROSMC_JERK_BOUND", "HYDROSMC_JERK_BOUND"),
    "filter_x_prev": ("HYDROSMC_POSITION_MIN", "HYDROSMC_POSITION_MAX"),
    "filter_v_prev": ("-HYDROSMC_VELOCITY_BOUND", "HYDROSMC_VELOCITY_BOUND"),
}

#: hydrosmc_controller: (name, kind, description); kinds ``params``/``state``
#: are the structs above, ``uint32``/``real`` scalars. cbuild/binding.py mirrors it.
CONTROLLER_FIELDS = (
    ("params", "params", "parameters in use (always a set that passed the check)"),
    ("params_check", "uint32", "checksum of params, written by hydrosmc_set_params/init"),
    ("state", "state", "observer and filter memory (finite, within its bounds)"),
    ("initialized", "uint32", "HYDROSMC_INITIALIZED after a successful hydrosmc_init"),
    ("recovering", "uint32", "nonzero from a fault until the recovery samples passed"),
    ("valid_samples", "uint32", "valid samples since the last fault"),
    ("latched", "uint32", "latched fault bits: held until hydrosmc_init"),
    ("sticky", "uint32", "info bits carried into every status word (PARAMS_REJECTED)"),
    ("last_cycle", "uint32", "cycle counter of the previous call"),
    ("cycle_known", "uint32", "nonzero once last_cycle holds a counter"),
    ("bridge_gap", "uint32", "cycles since the last bridged one (saturates)"),
    ("ref_holding", "uint32", "nonzero while the reference is refused (piston held at ref_hold)"),
    ("last_x_p", "real", "previous valid position reading [m]"),
    ("last_p_A", "real", "previous valid p_A reading [Pa]"),
    ("last_p_B", "real", "previous valid p_B reading [Pa]"),
    ("last_u", "real", "valve command sent in the previous sample"),
    ("last_x_d", "real", "previous reference position received [m]"),
    ("ref_hold", "real", "position the piston is held at while ref_holding [m]"),
    ("spool", "real", "spool model: opening at the last sample [-]"),
    ("spool_rate", "real", "spool model: its rate [1/s]"),
    ("balance_A", "real", "mass balance A: residual, leaky sum [m]"),
    ("balance_B", "real", "mass balance B: residual, leaky sum [m]"),
    ("flow_sum_A", "real", "mass balance A: flow part, leaky sum [m]"),
    ("flow_sum_B", "real", "mass balance B: flow part, leaky sum [m]"),
    ("compression_A", "real", "mass balance A: compression part, leaky sum [m]"),
    ("compression_B", "real", "mass balance B: compression part, leaky sum [m]"),
    ("drift_count", "uint32", "chamber-sum balance: monitor samples in this block"),
    ("drift_abs", "real", "... |f_A| + |f_B| summed over this block [m]"),
    ("drift_r", "real", "... long sum of e_A + alpha e_B less the short sums' part [m]"),
    ("drift_f", "real", "... the same of f_A + alpha f_B [m]"),
    ("drift_c_A", "real", "... the same of c_A [m]"),
    ("drift_c_B", "real", "... the same of c_B [m]"),
    ("drift_edge", "real", "... long sum of |f_A| + alpha |f_B| [m]"),
    ("drift_flow", "real", "... long sum of f_A + alpha f_B at the blocks' ends [m]"),
)


@dataclass(frozen=True)
class StructLayouts:
    """Field lists of the wrapper structs; kinds are ``real``, ``int``, ``uint32``."""

    input: tuple[tuple[str, str], ...]
    params: tuple[tuple[str, str], ...]
    state: tuple[tuple[str, str], ...]
    output: tuple[tuple[str, str], ...]


def _scalar_outputs(step: ca.Function) -> tuple[str, ...]:
    return tuple(n for n in step.name_out() if n != STATE_OUTPUT)


def struct_layouts(step_outputs: Sequence[str]) -> StructLayouts:
    """Layouts of ``hydrosmc_input/params/state/output``.

    ``step_outputs`` are the output names of ``controller_step`` (from the
    function or from the manifest), in order.
    """
    return StructLayouts(
        input=tuple((n, "real") for n in (*MEAS_NAMES, *REF_NAMES))
        + tuple((n, "int") for n in MODE_NAMES) + (("cycle", "uint32"),),
        params=tuple((n, "real") for n in GAIN_NAMES),
        state=tuple((n, "real") for n in CONTROLLER_STATE_NAMES),
        output=tuple((n, "real") for n in step_outputs if n != STATE_OUTPUT)
        + (("enable", "int"), ("status", "uint32")),
    )


def check_step_signature(step: ca.Function) -> None:
    """Fail with a clear message if ``controller_step`` does not match the wrapper."""
    if list(step.name_in()) != list(STEP_INPUTS):
        raise ValueError(f"controller_step inputs {step.name_in()} "
                         f"!= wrapper's {list(STEP_INPUTS)}")
    for index, (name, (_, names)) in enumerate(STEP_INPUTS.items()):
        if step.size_in(index) != (len(names), 1):
            raise ValueError(f"controller_step input {name} has shape {step.size_in(index)}, "
                             f"the wrapper expects ({len(names)}, 1)")
    if STATE_OUTPUT not in step.name_out():
        raise ValueError(f"controller_step has no output {STATE_OUTPUT}")
    if step.size_out(STATE_OUTPUT) != (len(CONTROLLER_STATE_NAMES), 1):
        raise ValueError(f"{STATE_OUTPUT} must have {len(CONTROLLER_STATE_NAMES)} elements")
    for name in _scalar_outputs(step):
        if step.size_out(name) != (1, 1):
            raise ValueError(f"controller_step output {name} must be scalar")
    names = (*CONTROLLER_STATE_NAMES, *GAIN_NAMES, *MEAS_NAMES, *REF_NAMES, *MODE_NAMES,
             *_scalar_outputs(step))
    missing = [n for n in names if n not in FIELD_DOCS]
    if missing:
        raise ValueError(f"wrapper fields without a description in FIELD_DOCS: {missing}")


def c_literal(value: float, precision: str) -> str:
    """``value`` as a C floating literal that round-trips (``f`` suffix for float).

    For float the value is rounded to the nearest float first and written with
    9 significant digits, which identifies a float uniquely; so the literal is
    exactly the float that ``(float) value`` gives, as ctypes' ``c_float`` does.
    """
    if not math.isfinite(value):
        raise ValueError(f"cannot write the non-finite value {value!r} as a C literal")
    if precision == "float":
        value = struct.unpack("<f", struct.pack("<f", float(value)))[0]
    text = f"{float(value):.9g}" if precision == "float" else f"{float(value):.17g}"
    if not any(c in text for c in ".e"):
        text += ".0"
    elif "e" in text and "." not in text.split("e")[0]:
        mantissa, exponent = text.split("e")
        text = f"{mantissa}.0e{exponent}"
    return text + ("f" if precision == "float" else "")


_C_TYPES = {"real": "hydrosmc_real", "int": "int32_t", "uint32": "uint32_t",
            "params": "hydrosmc_params", "state": "hydrosmc_state"}


def controller_layout() -> tuple[tuple[str, str], ...]:
    """(name, kind) of every ``hydrosmc_controller`` field, in order (for ctypes)."""
    return tuple((name, kind) for name, kind, _ in CONTROLLER_FIELDS)


def _controller_fields() -> str:
    width = max(len(f"{_C_TYPES[kind]} {name};") for name, kind, _ in CONTROLLER_FIELDS)
    return "\n".join(f"  {_C_TYPES[kind] + ' ' + name + ';':<{width}}  /**< {text} */"
                      for name, kind, text in CONTROLLER_FIELDS)


def _fields(layout) -> str:
    width = max(len(f"{_C_TYPES[kind]} {name};") for name, kind in layout)
    lines = []
    for name, kind in layout:
        declaration = f"{_C_TYPES[kind]} {name};"
        lines.append(f"  {declaration:<{width}}  /**< {FIELD_DOCS[name]} */")
    return "\n".join(lines)


def _compiled_in(params: Params, runtime: set[str]) -> str:
    lines = []
    for field in fields(Params):
        if field.name in runtime or field.name == "source":
            continue
        lines.append(f" *   {field.name:<24} = {getattr(params, field.name)!r}")
    return "\n".join(lines)


# Params attributes whose values are only defaults of run-time parameters.
_RUNTIME_PARAMS = {"force_gain", "position_gain", "velocity_gain", "friction_viscous",
                   "friction_coulomb", "observer_paper_gains"}


def render_header(step: ca.Function, params: Params, precision: str,
                  params_file: str, params_sha256: str) -> str:
    """Text of ``hydrosmc.h``.

    Raises :class:`codegen.safety.InconsistentParameters` for a parameter
    set the guards or the observer gain rule cannot accept.
    """
    check_step_signature(step)
    check_codegen_inputs(params, GAIN_NAMES, default_gains(params), precision)
    layouts = struct_layouts(step.name_out())
    template = Template((TEMPLATES / "hydrosmc.h.in").read_text(encoding="utf-8"))
    return template.substitute(
        precision=precision, params_file=params_file, params_sha256=params_sha256,
        sample_time_text=f"{params.sample_time!r} s",
        sample_time_literal=c_literal(params.sample_time, precision),
        compiled_in_list=_compiled_in(params, _RUNTIME_PARAMS),
        real_type="float" if precision == "float" else "double",
        input_fields=_fields(layouts.input), params_fields=_fields(layouts.params),
        state_fields=_fields(layouts.state), output_fields=_fields(layouts.output),
        controller_fields=_controller_fields(), **header_macros(params, precision, c_literal))


def render_source(step: ca.Function, initial_state: ca.Function, default_gains,
                  precision: str, prefix: str) -> str:
    """Text of ``hydrosmc.c``.

    ``step`` and ``initial_state`` are the design functions; their generated
    C symbols are ``prefix + name``. ``default_gains`` is the gain vector in
    the order of ``GAIN_NAMES``; it must pass the wrapper's own parameter
    check (:class:`codegen.safety.InconsistentParameters` otherwise), so
    ``hydrosmc_init(ctl, NULL, x)`` cannot be refused.
    """
    check_step_signature(step)
    check_guard_names()
    problems = parameter_problems(GAIN_NAMES, default_gains)
    if problems:
        raise InconsistentParameters("default run-time parameters refused by the wrapper's "
                                     "own check: " + "; ".join(problems))
    layouts = struct_layouts(step.name_out())
    n_state = len(CONTROLLER_STATE_NAMES)
    if initial_state.name_in() != ["x_p0"] or initial_state.size_out(0) != (n_state, 1):
        raise ValueError("initial_state must map x_p0 to the controller state")
    step_symbol, init_symbol = prefix + step.name(), prefix + initial_state.name()
    used = (step_symbol, init_symbol)

    def largest(kind: str) -> str:
        expression = f"{used[0]}_SZ_{kind}"
        for symbol in used[1:]:
            expression = f"HYDROSMC_MAX({expression}, {symbol}_SZ_{kind})"
        return expression

    # the reference acted on (hydrosmc_reference) is already an array: passed as it is
    locals_ = [f"  casadi_real {name}[{len(names)}];" for name, (_, names) in STEP_INPUTS.items()
               if name != "ref"]
    locals_.append(f"  casadi_real {STATE_OUTPUT}[{n_state}];")
    pack = []
    one, zero = c_literal(1.0, precision), c_literal(0.0, precision)
    for name, (source, names) in STEP_INPUTS.items():
        for index, element in enumerate(names):
            if name == "ref":           # bound as it is (below)
                continue
            if source == "input":
                pack.append(f"  {name}[{index}] = input->{element};")
            elif source == "flags":
                pack.append(f"  {name}[{index}] = (input->{element} != 0) ? {one} : {zero};")
            elif source == "state":
                pack.append(f"  {name}[{index}] = ctl->state.{element};")
            else:
                pack.append(f"  {name}[{index}] = ctl->params.{element};")
    bind = [f"  arg[{i}] = {'reference' if name == 'ref' else name};"
            for i, name in enumerate(STEP_INPUTS)]
    for index, name in enumerate(step.name_out()):
        target = STATE_OUTPUT if name == STATE_OUTPUT else f"&output->{name}"
        bind.append(f"  res[{index}] = {target};")
    template = Template((TEMPLATES / "hydrosmc.c.in").read_text(encoding="utf-8"))
    sqrt = "sqrtf" if precision == "float" else "sqrt"
    params_words = len(GAIN_NAMES) * (1 if precision == "float" else 2)   # 32-bit words
    half, two = c_literal(0.5, precision), c_literal(2.0, precision)
    monitor = Template((TEMPLATES / "hydrosmc_monitor.c.in").read_text(encoding="utf-8"))
    return template.substitute(
        precision=precision, sqrt=sqrt, half=half,
        monitor=monitor.substitute(sqrt=sqrt, half=half,
                                   fabs="fabsf" if precision == "float" else "fabs").rstrip("\n"),
        fp_pragma=FP_PRAGMA, zero=zero, one=one, two=two,
        params_words=params_words, params_bytes=f"{4 * params_words}u",
        checksum_words="\n".join(
            f"  sum = (sum ^ hydrosmc_params_word(bytes, {k}u)) * HYDROSMC_FNV_PRIME;"
            for k in range(params_words)),
        includes="\n".join(f'#include "{symbol}.h"' for symbol in used),
        sz_arg=largest("ARG"), sz_res=largest("RES"), sz_iw=largest("IW"), sz_w=largest("W"),
        default_params="\n".join(f"  params->{name} = {c_literal(value, precision)};"
                                 for name, value in zip(GAIN_NAMES, default_gains, strict=True)),
        n_state=n_state, initial_state_symbol=init_symbol, step_symbol=step_symbol,
        state_from_array="\n".join(f"  out->{n} = state[{i}];"
                                   for i, n in enumerate(CONTROLLER_STATE_NAMES)),
        safe_output="\n".join(["  output->u = HYDROSMC_SAFE_U;"]
                              + [f"  output->{n} = 0;" for n, _ in layouts.output
                                 if n not in ("u", "status", "enable")]),
        step_locals="\n".join(locals_), pack_inputs="\n".join(pack), bind_arguments="\n".join(bind),
        param_checks="\n".join(
            f"    if (hydrosmc_param_bad(params->{name}, {int(PARAMETER_RULES[name][1])}) != 0)"
            f" {{\n      problems |= 0x{1 << index:X}u;\n    }}"
            for index, name in enumerate(GAIN_NAMES)),
        state_checks="\n".join(_state_check(n) for n in CONTROLLER_STATE_NAMES),
        output_checks=" +\n".join(
            [f"               output->{n}" for n, kind in layouts.output if kind == "real"]
            + [f"               {STATE_OUTPUT}[{i}]" for i in range(n_state)]),
        state_from_next="\n".join(_state_store(i, n) for i, n in enumerate(CONTROLLER_STATE_NAMES)))


def _symmetric(name: str) -> bool:
    low, high = STATE_BOUND_MACROS[name]
    return low == "-" + high


def _state_check(name: str) -> str:
    """One term of hydrosmc_state_valid: |x| <= B for a symmetric bound (exact,
    false for NaN), else lo <= x <= hi."""
    low, high = STATE_BOUND_MACROS[name]
    if _symmetric(name):
        return f"      && (hydrosmc_abs(state->{name}) <= {high})"
    return f"      && (hydrosmc_within(state->{name}, {low}, {high}) != 0)"


def _state_store(index: int, name: str) -> str:
    """Store of one next state, clamped to its bound (*limited set if it had to be)."""
    low, high = STATE_BOUND_MACROS[name]
    if _symmetric(name):
        return (f"  ctl->state.{name} = hydrosmc_clamp_symmetric({STATE_OUTPUT}[{index}], {high}, "
                "limited);")
    return f"  ctl->state.{name} = hydrosmc_clamp({STATE_OUTPUT}[{index}], {low}, {high}, limited);"


#: Names the hand-written guards of templates/hydrosmc.c.in refer to.
_GUARDED_NAMES = {"meas": ("x_p", "p_A", "p_B"), "ref": ("x_d", "dx_d", "ddx_d")}


def check_guard_names() -> None:
    """Fail at generation time if the design's names no longer match the guards.

    The input checks, the hold-here reference, the observer restart
    (``z2`` = static load) and the state bounds are written for these
    names; a renamed or added signal must be handled there first.
    """
    actual = {"meas": MEAS_NAMES, "ref": REF_NAMES}
    for group, names in _GUARDED_NAMES.items():
        if tuple(actual[group]) != names:
            raise ValueError(f"the wrapper's guards are written for {group} {names}, the design "
                             f"has {tuple(actual[group])}: update codegen/templates/hydrosmc.c.in")
    if tuple(STATE_BOUND_MACROS) != tuple(CONTROLLER_STATE_NAMES):
        raise ValueError(f"the wrapper bounds the states {tuple(STATE_BOUND_MACROS)}, the design "
                         f"has {tuple(CONTROLLER_STATE_NAMES)}: "
                         "update codegen/wrapper.STATE_BOUND_MACROS")
