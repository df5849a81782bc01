"""``FB_Hydrosmc``: today's PLC wrapper ``hydrosmc.c`` ported to Structured Text (not exported yet).

The C wrapper is being rewritten (to gain a cycle counter, ``enable``,
residuals, soft limits), so this port is the machinery its ST twin will
follow, held bit for bit against ``hydrosmc_step`` on a fault sequence by
``tests/test_st_wrapper.py``; ``hydrosmc export st`` does not write it yet.

What is derived, and what is a port:

* declarations: ``VAR_INPUT`` from ``hydrosmc_input`` (and the requests
  ``init`` / ``set_params`` with ``x_p0`` and the ``hydrosmc_params`` fields,
  start values the design's defaults), ``VAR_OUTPUT`` from
  ``hydrosmc_output`` plus the return codes, ``VAR`` from the
  ``hydrosmc_controller`` fields (``codegen.wrapper.CONTROLLER_FIELDS``),
  ``VAR CONSTANT`` from ``codegen.wrapper.guard_constants`` and
  ``codegen.safety`` (the same values as the C header's macros);
* the repetitive statements (parameter checks, state bounds, clamps,
  finiteness of the law's results, the law call) from the design's name
  lists;
* the guards themselves: ``codegen/templates/FB_Hydrosmc.st.in``, a
  statement-for-statement port of ``hydrosmc.c.in`` in its arithmetic order.

Differences that cannot change an output: ``params_check`` (the C's
checksum against writes behind ``hydrosmc_set_params``) has no port, since
an FB's ``VAR`` cannot be written from outside; finite means
``-MAX <= x <= MAX`` (ST has no ``isfinite``; false for NaN and Inf under
IEEE comparisons). The calling convention of a cyclic task: ``init`` and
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

from ..safety import PARAMETER_RULES, RETURN_CODES, SAFE_U, STATUS_BITS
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
TEMPLATE = Path(__file__).resolve().parent.parent / "templates" / "FB_Hydrosmc.st.in"
#: Largest finite value per precision: ``-MAX <= x <= MAX`` is false for NaN and +-Inf.
MAX_FINITE = {"double": float(np.finfo(np.float64).max), "float": float(np.finfo(np.float32).max)}
#: Controller fields whose ST type is not the C kind's (flags as BOOL, bit words as DWORD).
FIELD_TYPES = {"initialized": "BOOL", "recovering": "BOOL", "sticky": "DWORD"}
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
    position_max = _real_value(dict((n, v) for n, _, v, _ in guard_constants(params))[
        "POSITION_MAX"], precision)
    # HYDROSMC_NO_READING = POSITION_MAX + 1, evaluated in the C build's type
    no_reading = (float(np.float32(position_max) + np.float32(1.0)) if precision == "float"
                  else position_max + 1.0)
    out += [Variable("SAMPLE_TIME", real, "sample time [s]",
                     st_literal(params.sample_time, precision)),
            Variable("SAFE_U", real, "valve command on a fault", st_literal(SAFE_U, precision)),
            Variable("MAX_FINITE", real, "largest finite value",
                     st_literal(MAX_FINITE[precision], precision)),
            Variable("NO_READING", real, "last_x_p after init or an invalid reading [m]",
                     st_literal(no_reading, precision))]
    out += [Variable(f"STATUS_{name}", "DWORD", f"bit {bit}, {kind}: {text}",
                     f"16#{1 << bit:08X}") for name, (bit, kind, text) in STATUS_BITS.items()]
    out += [Variable(name, "DINT", text, str(value)) for name, (value, text) in
            RETURN_CODES.items()]
    return tuple(out)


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
    inputs += [Variable(n, typed(n, k), FIELD_DOCS[n]) for n, k in layouts.input]
    inputs += [Variable(n, real, FIELD_DOCS[n], st_literal(gains[n], precision))
               for n, _ in layouts.params]
    outputs = [Variable(n, "DWORD" if n == "status" else typed(n, k), FIELD_DOCS[n])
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
            memory.append(Variable(name, FIELD_TYPES.get(name, typed(name, kind)), text))
    memory += [Variable("law", "FB_HydrosmcLaw", "one controller sample"),
               Variable("initial", "FB_HydrosmcInitialState", "the start-up state")]
    temps = [Variable(n, t) for n, t in (
        ("faults", "DWORD"), ("sensor", "DWORD"), ("reference_ok", "BOOL"), ("limited", "BOOL"),
        ("armed", "BOOL"), ("stalled", "BOOL"), *((n, real) for n in (
            "force", "drop", "compressed", "unexplained", "residual", "volume", "ref_x", "ref_v",
            "ref_a", "z2")))]
    return (("VAR_INPUT", tuple(inputs)), ("VAR_OUTPUT", tuple(outputs)),
            ("VAR", tuple(memory)), ("VAR_TEMP", tuple(temps)),
            ("VAR CONSTANT", constants(params, precision)))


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


def body(layouts: StructLayouts, precision: str) -> tuple[str, ...]:
    """The statements of ``FB_Hydrosmc`` (the template with its generated parts)."""
    zero, one = st_literal(0.0, precision), st_literal(1.0, precision)
    law_outputs = [n for n, k in layouts.output if k == "real"]
    copy_initial = [f"s_{n} := initial.{n};" for n in CONTROLLER_STATE_NAMES]
    sources = {"input": "{}", "flags": "{}", "state": "s_{}", "params": "p_{}"}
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
    text = Template(TEMPLATE.read_text(encoding="utf-8")).substitute(
        zero=zero, one=one, params_bad=_params_bad("", precision),
        copy_params=_indent([f"p_{n} := {n};" for n in GAIN_NAMES], 4),
        copy_initial_init=_indent(copy_initial, 4), copy_initial=_indent(copy_initial, 2),
        safe_outputs=_indent([f"{n} := {'SAFE_U' if n == 'u' else zero};" for n in law_outputs],
                             2),
        state_valid="\n      AND ".join(
            f"(s_{n} >= {_bounds(n)[0]} AND s_{n} <= {_bounds(n)[1]})"
            for n in CONTROLLER_STATE_NAMES),
        law_call=", ".join(call), outputs_finite="\n      AND ".join(finite),
        law_outputs="\n".join(f"{n} := law.{n};" for n in law_outputs),
        clamps="\n".join(clamps))
    return tuple(text.rstrip("\n").split("\n"))


def wrapper_block(layouts: StructLayouts, params: Params, precision: str, source: str) -> Pou:
    """``FB_Hydrosmc`` for ``params`` (``source`` names them in the header comment)."""
    return Pou(WRAPPER_BLOCK,
               comment=(f"The PLC wrapper of hydrosmc ({source}) in Structured Text: guards, "
                        "status word, safe output and recovery of hydrosmc.c around "
                        "FB_HydrosmcLaw (docs/safety.md). Set init on the first call; then "
                        "one call per sample time, the valve gets u. Rendered by codegen.st."
                        "wrapper; do not edit."),
               sections=declarations(layouts, params, precision),
               body=body(layouts, precision))
