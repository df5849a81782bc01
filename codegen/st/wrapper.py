"""``FB_Hydrosmc``: the PLC wrapper ``hydrosmc.c`` ported to Structured Text.

A port of ``templates/hydrosmc.c.in`` with ``hydrosmc_monitor.c.in`` (the
wrapper's cycle counter, drive enable, mass balances, soft limits and
latching faults) in the C's arithmetic order, held bit for bit against
``hydrosmc_step`` by ``tests/test_st_wrapper.py``; ``hydrosmc export st``
ships it (``FB_Hydrosmc.st`` and inside ``hydrosmc.xml``).

What is derived, and what is a port:

* declarations: ``VAR_INPUT`` from ``hydrosmc_input`` (the cycle counter
  ``cycle`` a ``UDINT``; and the requests ``init`` / ``set_params`` with
  ``x_p0`` and the ``hydrosmc_params`` fields, start values the design's
  defaults), ``VAR_OUTPUT`` from ``hydrosmc_output`` (``enable`` a ``BOOL``)
  plus the return codes, ``VAR`` from the ``hydrosmc_controller`` fields
  (``codegen.wrapper.CONTROLLER_FIELDS``), ``VAR CONSTANT`` from
  ``codegen.macros.guard_constants`` and ``codegen.safety`` (the list the C
  header's macros are printed from; the latched mask from the same
  reaction table);
* the repetitive statements (parameter checks, state bounds, clamps,
  finiteness of the law's results, the law call, the fault reaction, the
  monitor's reset) from the design's name lists;
* the guards themselves: ``codegen/templates/FB_Hydrosmc.st.in`` and
  ``FB_Hydrosmc_monitor.st.in`` (rendered twice: the bridged half sample
  and the sample), a statement-for-statement port of the C.

Differences that cannot change an output: ``params_check`` (the C's
checksum against writes behind ``hydrosmc_set_params``, PARAMS_INVALID)
has no port, since an FB's ``VAR`` cannot be written from outside, and the
flags ``recovering``, ``cycle_known``, ``ref_holding`` are ``BOOL`` (the C
checks its ``uint32_t`` copies are 0 or 1); finite means
``-MAX <= x <= MAX`` (ST has no ``isfinite``; false for NaN and Inf under
IEEE comparisons); ``EVALUATION`` cannot occur (the law block has no error
return). The cycle counter: ``cycle - last_cycle`` in ``UDINT``, which wraps
modulo 2^32 as the C's ``uint32_t`` does, so a counter that wraps is one
cycle on. The calling convention of a cyclic task: ``init`` and
``set_params`` are requests evaluated before the sample of the same call
(``hydrosmc_init`` / ``hydrosmc_set_params``, then ``hydrosmc_step``).
"""
from __future__ import annotations

import struct
from pathlib import Path
from string import Template
from typing import Sequence

import numpy as np

from design import Params
from design.controller import CONTROLLER_STATE_NAMES, GAIN_NAMES, MODE_NAMES, default_gains

from ..safety import LATCHED_FAULTS, PARAMETER_RULES, RETURN_CODES, SAFE_U, STATUS_BITS
from ..wrapper import (
    CONTROLLER_FIELDS,
    FIELD_DOCS,
    INIT_DOCS,
    STATE_BOUND_MACROS,
    STEP_INPUTS,
    StructLayouts,
    guard_constants,
)
from .law import REAL_TYPES, st_literal
from .pou import Pou, Variable

WRAPPER_BLOCK = "FB_Hydrosmc"
#: The blocks it calls (codegen.st.project emits them under these names).
LAW_BLOCK = "FB_HydrosmcLaw"
INITIAL_STATE_BLOCK = "FB_HydrosmcInitialState"
TEMPLATES = Path(__file__).resolve().parent.parent / "templates"
TEMPLATE = TEMPLATES / "FB_Hydrosmc.st.in"
MONITOR_TEMPLATE = TEMPLATES / "FB_Hydrosmc_monitor.st.in"
#: Largest finite value per precision: ``-MAX <= x <= MAX`` is false for NaN and +-Inf.
MAX_FINITE = {"double": float(np.finfo(np.float64).max), "float": float(np.finfo(np.float32).max)}
#: Controller fields whose ST type is not the C kind's (flags as BOOL, bit words as DWORD).
FIELD_TYPES = {"initialized": "BOOL", "recovering": "BOOL", "cycle_known": "BOOL",
               "ref_holding": "BOOL", "sticky": "DWORD", "latched": "DWORD", "enable": "BOOL"}
#: Controller fields without a port, and why.
NOT_PORTED = {"params_check": "an FB's VAR cannot be written behind hydrosmc_set_params"}
#: The C's uint32 kinds in ST (the status word is a bit word).
_INTEGER_TYPES = {"uint32": "UDINT", "int": "DINT"}


def _real_value(value: float, precision: str) -> float:
    """``value`` as the C build holds it (rounded to float for the float build)."""
    return struct.unpack("<f", struct.pack("<f", value))[0] if precision == "float" else value


def _bounds(name: str) -> tuple[str, str]:
    """ST constants of a state's bounds (``STATE_BOUND_MACROS`` without ``HYDROSMC_``)."""
    low, high = STATE_BOUND_MACROS[name]
    return low.replace("HYDROSMC_", ""), high.replace("HYDROSMC_", "")


def constants(params: Params, precision: str) -> tuple[Variable, ...]:
    """The ``VAR CONSTANT`` block: the guards' constants, status bits, return codes."""
    real = REAL_TYPES[precision]
    out = []
    for name, kind, value, text in guard_constants(params):
        if kind == "real":
            out.append(Variable(name, real, text, st_literal(value, precision)))
        else:
            out.append(Variable(name, "UDINT", text, str(int(value))))
    values = {n: _real_value(v, precision) for n, k, v, _ in guard_constants(params)
              if k == "real"}
    # HYDROSMC_NO_READING = POSITION_MAX + STROKE, evaluated in the C build's type
    number = np.float32 if precision == "float" else np.float64
    no_reading = float(number(values["POSITION_MAX"]) + number(values["STROKE"]))
    out += [Variable("SAFE_U", real, "valve command on a fault", st_literal(SAFE_U, precision)),
            Variable("MAX_FINITE", real, "largest finite value",
                     st_literal(MAX_FINITE[precision], precision)),
            Variable("NO_READING", real, "last_x_p, last_x_d when there is none [m]",
                     st_literal(no_reading, precision))]
    out += [Variable(f"STATUS_{name}", "DWORD", f"bit {bit}, {kind}: {text}",
                     f"16#{1 << bit:08X}") for name, (bit, kind, text) in STATUS_BITS.items()]
    out += [Variable(name, "DINT", text, str(value)) for name, (value, text) in
            RETURN_CODES.items()]
    latched = sum(1 << STATUS_BITS[name][0] for name in LATCHED_FAULTS)
    out.append(Variable("STATUS_LATCHED_MASK", "DWORD", "faults held until init: "
                        + ", ".join(LATCHED_FAULTS), f"16#{latched:08X}"))
    return tuple(out)


def _bool_doc(text: str, type_name: str) -> str:
    """A C flag's description for its ``BOOL`` (``nonzero`` is ``TRUE`` there)."""
    return text.replace("nonzero", "TRUE", 1) if type_name == "BOOL" else text


def declarations(layouts: StructLayouts, params: Params, precision: str) -> tuple:
    """The declaration sections of ``FB_Hydrosmc``, from the wrapper's layouts."""
    real = REAL_TYPES[precision]

    def typed(name: str, kind: str) -> str:
        return "BOOL" if name in MODE_NAMES else real if kind == "real" else _INTEGER_TYPES[kind]

    gains = dict(zip(GAIN_NAMES, default_gains(params), strict=True))
    inputs = [Variable("init", "BOOL", "request: hydrosmc_init at x_p0 with the parameters "
                                       "below, before this call's sample"),
              Variable("set_params", "BOOL", "request: hydrosmc_set_params with the "
                                             "parameters below, before this call's sample"),
              Variable("x_p0", real, INIT_DOCS["x_p0"])]
    inputs += [Variable(n, typed(n, k), _bool_doc(FIELD_DOCS[n], typed(n, k)))
               for n, k in layouts.input]
    inputs += [Variable(n, real, FIELD_DOCS[n], st_literal(gains[n], precision))
               for n, _ in layouts.params]
    outputs = [Variable(n, "DWORD" if n == "status" else FIELD_TYPES.get(n, typed(n, k)),
                        FIELD_DOCS[n].replace("1 = ", "TRUE = ").replace("0 = ", "FALSE = "))
               for n, k in layouts.output]
    outputs += [Variable("code", "DINT", "return code of this sample (OK, ERR_...)"),
                Variable("init_code", "DINT", "return code of the last init request"),
                Variable("set_code", "DINT", "return code of the last set_params request")]
    memory = []
    for name, kind, text in CONTROLLER_FIELDS:
        if name in NOT_PORTED:
            continue
        if kind in ("params", "state"):
            fields = layouts.params if kind == "params" else layouts.state
            prefix = "p_" if kind == "params" else "s_"
            memory += [Variable(prefix + n, real, f"{text}: {FIELD_DOCS[n]}") for n, _ in fields]
        else:
            kind_st = FIELD_TYPES.get(name, typed(name, kind))
            memory.append(Variable(name, kind_st, _bool_doc(text, kind_st)))
    memory += [Variable("law", LAW_BLOCK, "one controller sample"),
               Variable("initial", INITIAL_STATE_BLOCK, "the start-up state")]
    temps = [Variable(n, t) for n, t in (
        ("faults", "DWORD"), ("balance_faults", "DWORD"), ("drift_faults", "DWORD"),
        ("elapsed", "UDINT"),
        *((n, "BOOL") for n in ("reference_ok", "limited", "bridge", "x_ok", "a_ok", "b_ok")),
        *((n, real) for n in TEMP_REALS))]
    return (("VAR_INPUT", tuple(inputs)), ("VAR_OUTPUT", tuple(outputs)),
            ("VAR", tuple(memory)), ("VAR_TEMP", tuple(temps)),
            ("VAR CONSTANT", constants(params, precision)))


#: The real temporaries of the templates (the monitor's intermediates as in the C).
TEMP_REALS = ("force", "z2", "bookkeeping", "stop", "ref_x", "ref_v", "ref_a", "m_x_p", "m_p_A",
              "m_p_B", "spool_0", "rate_0", "spool_new", "opening", "change", "mean_A",
              "mean_B", "g_A", "g_B", "dx", "c_A", "c_B", "drop_A", "drop_B", "root_A",
              "root_B", "f_A", "f_B", "e_A", "e_B", "floor_A", "floor_B", "bound_A", "bound_B",
              "drift_flow_now", "drift_sum", "drift_bound")
#: hydrosmc_monitor_reset's sums, zeroed with the spool model.
MONITOR_SUMS = ("spool", "spool_rate", "balance_A", "balance_B", "flow_sum_A", "flow_sum_B",
                "compression_A", "compression_B", "drift_abs", "drift_r", "drift_f", "drift_c_A",
                "drift_c_B", "drift_edge", "drift_flow")


def _params_bad(prefix: str, precision: str) -> str:
    """hydrosmc_param_bad of every gain: not finite, above the limit, or not above/at 0."""
    terms = []
    for name in GAIN_NAMES:
        low, zero_allowed = PARAMETER_RULES[name]
        compare = ">=" if zero_allowed else ">"
        terms.append(f"NOT ({prefix}{name} <= PARAMETER_LIMIT) OR NOT ({prefix}{name} {compare} "
                     f"{st_literal(low, precision)})")
    return "(" + "\n      OR ".join(terms) + ")"


def _indent(lines: Sequence[str], spaces: int) -> str:
    return "\n".join(" " * spaces + line for line in lines)


def _reset_monitor(x_p: str, p_A: str, p_B: str, zero: str, spaces: int) -> str:
    """hydrosmc_monitor_reset: the given readings become the last ones, the sums zero."""
    return _indent([f"last_x_p := {x_p};", f"last_p_A := {p_A};", f"last_p_B := {p_B};",
                    *(f"{n} := {zero};" for n in MONITOR_SUMS[:8]), "drift_count := 0;",
                    *(f"{n} := {zero};" for n in MONITOR_SUMS[8:])], spaces)


def _block(text: str, spaces: int) -> str:
    return _indent(text.rstrip("\n").split("\n"), spaces)


def body(layouts: StructLayouts, precision: str) -> tuple[str, ...]:
    """The statements of ``FB_Hydrosmc`` (the templates with their generated parts)."""
    zero, one = st_literal(0.0, precision), st_literal(1.0, precision)
    two, half = st_literal(2.0, precision), st_literal(0.5, precision)
    law_outputs = [n for n, k in layouts.output if k == "real"]
    copy_initial = [f"s_{n} := initial.{n};" for n in CONTROLLER_STATE_NAMES]
    # the law reads the readings of the sample being evaluated (m_*: the
    # bridged half sample or this one) and the reference acted on
    sources = {"input": "m_{}", "flags": "{}", "state": "s_{}", "params": "p_{}"}
    reference = dict(zip(STEP_INPUTS["ref"][1], ("ref_x", "ref_v", "ref_a"), strict=True))
    call = [f"{n} := {reference.get(n, sources[source].format(n))}"
            for source, names in STEP_INPUTS.values() for n in names]
    finite = [f"(law.{n} >= -MAX_FINITE AND law.{n} <= MAX_FINITE)"
              for n in (*law_outputs, *(f"{s}_next" for s in CONTROLLER_STATE_NAMES))]
    clamps = []
    for name in CONTROLLER_STATE_NAMES:
        low, high = _bounds(name)
        clamps += [f"IF law.{name}_next < {low} THEN", f"  s_{name} := {low};",
                   "  limited := TRUE;", f"ELSIF law.{name}_next > {high} THEN",
                   f"  s_{name} := {high};", "  limited := TRUE;", "ELSE",
                   f"  s_{name} := law.{name}_next;", "END_IF;"]
    evaluate = [f"law({', '.join(call)});",
                "IF NOT (" + "\n    AND ".join(finite) + ") THEN",
                "  faults := faults OR STATUS_NUMERIC;", "ELSE",
                *("  " + line for line in clamps), "END_IF;"]
    safe = [f"{n} := {'SAFE_U' if n == 'u' else zero};" for n in law_outputs]
    # hydrosmc_fault: latch, restart the recovery, the safe output with enable
    # dropped, RECOVERING unless latched (``status`` holds the bits)
    fault = ["latched := latched OR (status AND STATUS_LATCHED_MASK);", "recovering := TRUE;",
             "valid_samples := 0;", f"last_u := {zero};", *safe, "enable := FALSE;",
             "IF latched = 0 THEN", "  status := status OR STATUS_RECOVERING;", "END_IF;",
             "code := ERR_FAULT;", "RETURN;"]
    monitor = Template(MONITOR_TEMPLATE.read_text(encoding="utf-8")).substitute(
        zero=zero, half=half, reset_monitor=_reset_monitor("m_x_p", "m_p_A", "m_p_B", zero, 2),
        reset_monitor_drift=_reset_monitor("last_x_p", "last_p_A", "last_p_B", zero, 4))
    text = Template(TEMPLATE.read_text(encoding="utf-8")).substitute(
        zero=zero, one=one, two=two, half=half, params_bad=_params_bad("", precision),
        copy_params=_indent([f"p_{n} := {n};" for n in GAIN_NAMES], 4),
        copy_initial_init=_indent(copy_initial, 4), copy_initial=_indent(copy_initial, 2),
        reset_monitor_init=_reset_monitor("NO_READING", zero, zero, zero, 4),
        reset_monitor=_reset_monitor("NO_READING", zero, zero, zero, 2),
        reset_monitor_restart=_reset_monitor("m_x_p", "m_p_A", "m_p_B", zero, 4),
        monitor_bridge=_block(monitor, 4), monitor=_block(monitor, 2),
        safe_outputs=_indent(safe, 2), fault=_indent(fault, 2),
        evaluate=_indent(evaluate, 2),
        state_valid="\n      AND ".join(
            f"(s_{n} >= {_bounds(n)[0]} AND s_{n} <= {_bounds(n)[1]})"
            for n in CONTROLLER_STATE_NAMES),
        law_outputs="\n".join(f"{n} := law.{n};" for n in law_outputs))
    return tuple(text.rstrip("\n").split("\n"))


def wrapper_block(layouts: StructLayouts, params: Params, precision: str, source: str) -> Pou:
    """``FB_Hydrosmc`` for ``params`` (``source`` names them in the header comment)."""
    return Pou(WRAPPER_BLOCK,
               comment=(f"The PLC wrapper of hydrosmc ({source}) in Structured Text: guards, "
                        "status word, safe output, drive enable, recovery and latching of "
                        "hydrosmc.c around "
                        "FB_HydrosmcLaw (docs/safety.md). Set init on the first call; then "
                        "one call per sample time with cycle one more each call; the valve "
                        "gets u, the load-holding shut-off valve enable. Rendered by codegen.st."
                        "wrapper; do not edit."),
               sections=declarations(layouts, params, precision),
               body=body(layouts, precision))
