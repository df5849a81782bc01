"""CasADi's C output rebuilt for an embedded target: one function, re-entrant, MISRA-minded.

CasADi 3.8 writes a unit for a shared library that CasADi itself loads: an
export block, token-pasting prefix macros (``_CASADI_NAMESPACE_CONCAT``, a
reserved identifier), metadata functions (``_n_in``, ``_sparsity_in``,
``_work``, ... dead code on a controller), ``fmin``/``fmax`` as library calls
(newlib's go through ``__fpclassifyf``; the result for signed zeros differs
between libraries), a NULL check on every argument and result pointer, and
reals used as booleans (``a = (x < y);``, ``c ? x : 0``, ``!c``).

:func:`plc_unit` takes the ``.c``/``.h`` pair CasADi wrote for one function
(options :data:`codegen.emit.CODEGEN_OPTIONS`: intermediates in locals, no
work array) and writes the pair again from a fixed skeleton: CasADi's notice,
the includes, the floating-point pragma :data:`FP_PRAGMA`, our definitions of
the helpers the body uses, and the function itself, exported under its own
name, with the body's statements checked one by one:

* ``arg[i]? arg[i][j] : 0`` and ``if (res[i]!=0)`` lose their NULL checks:
  every pointer must be passed (the wrapper, the simulator and the ctypes
  binding always do; docs/codegen.md states the contract);
* a comparison assigned to a real becomes ``(x < y) ? 1.0 : 0.0``, ``c ? x : 0``
  and ``!c`` become tests of ``c`` against zero written without ``==``
  (exactly ``c != 0`` for every ``c``, NaN included), so the code is warning
  free under ``-Wfloat-equal`` and has no boolean-as-real (MISRA 10.3, 14.4);
* ``fmax``/``fmin`` are defined inline with one rule on every target; every
  helper is ``static`` and named after the unit (``<name>_fmax``);
* one declaration per line, the unused work parameters cast to ``void``;
* ``int`` in the interface is ``int32_t`` and ``casadi_int`` is ``int32_t``.

Any statement of another shape raises ``ValueError`` naming it, so a CasADi
upgrade that changes its output cannot slip through half-rewritten.
:func:`plc_problems` is the static check of a finished unit.
"""
from __future__ import annotations

import re

#: Pins floating-point contraction (fused multiply-add) off inside the unit,
#: whatever the build flags: GCC ignores the standard pragma (and warns under
#: -Wall) but honours its optimize pragma; every other C99 compiler is asked
#: by the standard pragma. tests/test_target.py compiles with the flags that
#: would contract (-std=gnu11 -ffp-contract=fast) and compares the results.
FP_PRAGMA = """/* Floating-point semantics pinned by the source, not by the build flags:
 * no contraction into fused multiply-add (-ffp-contract=fast, the default of
 * GCC's GNU modes such as -std=gnu11, would change the rounding). */
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC optimize ("fp-contract=off")
#else
#pragma STDC FP_CONTRACT OFF
#endif"""

#: Fixed-width type of ``casadi_int`` and of every integer of the interface.
INT_TYPE = "int32_t"

#: Our definition of each CasADi helper a body may call (``casadi_<name>``).
HELPERS = {
    "sign": """/* sign: -1, 1, or x itself for +-0 and NaN (as CasADi's own evaluation). */
static casadi_real casadi_sign(casadi_real x) {
  return (x < 0.0) ? -1.0 : ((x > 0.0) ? 1.0 : x);
}""",
    "fabs": """static casadi_real casadi_fabs(casadi_real x) {
  return fabs(x);
}""",
    "sq": """static casadi_real casadi_sq(casadi_real x) {
  return x * x;
}""",
    "fmax": """/* fmax with one rule on every target: the larger of x and y, x when they
 * compare equal (signed zeros: as CasADi's own evaluation), the other
 * argument when one is NaN. Inline: no library call. */
static casadi_real casadi_fmax(casadi_real x, casadi_real y) {
  return ((x >= y) || isnan(y)) ? x : y;
}""",
    "fmin": """/* fmin, the same rule as fmax above. */
static casadi_real casadi_fmin(casadi_real x, casadi_real y) {
  return ((x <= y) || isnan(y)) ? x : y;
}""",
}

#: ``c ? x : 0`` and ``!c`` without comparing a real for equality: true
#: exactly when ``c != 0`` (NaN is nonzero), one rule for every target.
ZERO_TESTS = {
    "if_else_zero": """/* c ? x : 0 of CasADi, c tested against zero without ==. */
static casadi_real casadi_if_else_zero(casadi_real c, casadi_real x) {
  return ((c >= 0.0) && (c <= 0.0)) ? 0.0 : x;
}""",
    "not": """/* !c of CasADi: 1 if c is zero, else 0 (NaN is nonzero). */
static casadi_real casadi_not(casadi_real c) {
  return ((c >= 0.0) && (c <= 0.0)) ? 1.0 : 0.0;
}""",
    "and": """/* x && y of CasADi: 1 if both are nonzero, else 0 (NaN is nonzero). */
static casadi_real casadi_and(casadi_real x, casadi_real y) {
  return (((x >= 0.0) && (x <= 0.0)) || ((y >= 0.0) && (y <= 0.0))) ? 0.0 : 1.0;
}""",
    "or": """/* x || y of CasADi: 1 if either is nonzero, else 0 (NaN is nonzero). */
static casadi_real casadi_or(casadi_real x, casadi_real y) {
  return (((x >= 0.0) && (x <= 0.0)) && ((y >= 0.0) && (y <= 0.0))) ? 0.0 : 1.0;
}""",
}

#: libm functions a body may call (all correctly rounded in IEEE 754 except pow
#: and the transcendental ones, which plc_problems reports).
MATH_CALLS = ("sqrt", "pow", "exp", "log", "tanh", "sin", "cos", "floor", "ceil", "erf",
              "atan2", "atan", "asin", "acos", "sinh", "cosh", "log1p", "expm1")

_NOTICE = re.compile(r"\A/\*.*?\*/\n", re.DOTALL)
_FUNCTION = re.compile(
    r"^(/\* (\w+):\(.*\)->\(.*\) \*/)\n"
    r"static int casadi_f0\(const casadi_real\*\* arg, casadi_real\*\* res, casadi_int\* iw, "
    r"casadi_real\* w, int mem\) \{\n(.*?)^\}\n", re.DOTALL | re.MULTILINE)
_EXPORTED = ("int {name}(const casadi_real** arg, casadi_real** res, casadi_int* iw, "
             "casadi_real* w, int mem){{\n  return casadi_f0(arg, res, iw, w, mem);\n}}")
_SIZE = re.compile(r"^#define (\w+)_SZ_(ARG|RES|IW|W) (\d+)$", re.MULTILINE)

_VAR = r"a\d+"
_LITERAL = r"-?(?:\d+\.\d*|\.\d+)(?:e[+-]?\d+)?|-?\d+e[+-]?\d+"
_X = rf"(?:{_VAR}|{_LITERAL})"      # an operand: a local or a floating literal
_STATEMENTS = (
    # (pattern of one body line, replacement)
    (re.compile(rf"^  ({_VAR})=arg\[(\d+)\]\? arg\[\2\]\[(\d+)\] : 0;$"),
     r"  \1=arg[\2][\3];"),
    (re.compile(rf"^  ({_VAR})=({_LITERAL});$"), r"  \1=\2;"),
    (re.compile(rf"^  ({_VAR})=\(({_X})([-+*/])({_X})\);$"), r"  \1=(\2\3\4);"),
    (re.compile(rf"^  ({_VAR})=\(-({_VAR})\);$"), r"  \1=(-\2);"),
    (re.compile(rf"^  ({_VAR})=\(({_X})(<=|<)({_X})\);$"), r"  \1=((\2\3\4) ? 1.0 : 0.0);"),
    (re.compile(rf"^  ({_VAR})=\(({_X})&&({_X})\);$"), r"  \1=casadi_and(\2,\3);"),
    (re.compile(rf"^  ({_VAR})=\(({_X})\|\|({_X})\);$"), r"  \1=casadi_or(\2,\3);"),
    (re.compile(rf"^  ({_VAR})=\(({_VAR})\?({_X}):0\);$"), r"  \1=casadi_if_else_zero(\2,\3);"),
    (re.compile(rf"^  ({_VAR})=\(!({_VAR})\);$"), r"  \1=casadi_not(\2);"),
    (re.compile(rf"^  ({_VAR})=casadi_(sign|fabs|sq)\(({_X})\);$"), r"  \1=casadi_\2(\3);"),
    (re.compile(rf"^  ({_VAR})=casadi_(fmax|fmin)\(({_X}),({_X})\);$"),
     r"  \1=casadi_\2(\3,\4);"),
    (re.compile(rf"^  ({_VAR})=({'|'.join(MATH_CALLS)})\(({_X})\);$"), r"  \1=\2(\3);"),
    (re.compile(rf"^  ({_VAR})=(pow|atan2)\(({_X}),({_X})\);$"), r"  \1=\2(\3,\4);"),
    (re.compile(rf"^  if \(res\[(\d+)\]!=0\) res\[\1\]\[(\d+)\]=({_X});$"),
     r"  res[\1][\2]=\3;"),
)
_DECLARATION = re.compile(rf"^  casadi_real ((?:{_VAR}, )*{_VAR});$")


def _statement(line: str, name: str) -> str:
    for pattern, replacement in _STATEMENTS:
        if pattern.match(line):
            return pattern.sub(replacement, line)
    raise ValueError(f"{name}.c: CasADi statement of an unknown shape: {line.strip()!r}")


def _body(body: str, name: str) -> tuple[list[str], list[str], set[str]]:
    """(declarations, statements, helpers used) of casadi_f0's body."""
    lines = body.rstrip("\n").split("\n")
    if not lines or lines[-1] != "  return 0;":
        raise ValueError(f"{name}.c: the function does not end with `return 0;`")
    declarations: list[str] = []
    statements: list[str] = []
    for line in lines[:-1]:
        match = _DECLARATION.match(line)
        if match:
            if statements:
                raise ValueError(f"{name}.c: declaration after a statement: {line.strip()!r}")
            declarations += [f"  casadi_real {v};" for v in match.group(1).split(", ")]
        else:
            statements.append(_statement(line, name))
    text = "\n".join(statements)
    used = set(re.findall(r"\bcasadi_(\w+)\(", text))
    unknown = used - set(HELPERS) - set(ZERO_TESTS)
    if unknown:
        raise ValueError(f"{name}.c: calls CasADi helpers without a definition: {sorted(unknown)}")
    return declarations, statements, used


def _signature(name: str, terminator: str) -> str:
    return (f"{INT_TYPE} {name}(const casadi_real** arg, casadi_real** res, casadi_int* iw, "
            f"casadi_real* w, {INT_TYPE} mem){terminator}")


def _type_macros(real: str) -> str:
    return (f"#ifndef casadi_real\n#define casadi_real {real}\n#endif\n\n"
            f"#ifndef casadi_int\n#define casadi_int {INT_TYPE}\n#endif")


def plc_unit(source: str, header: str, name: str) -> tuple[str, str]:
    """``(.c, .h)`` of the function ``name`` from CasADi's pair, in embedded shape.

    Raises ``ValueError`` if CasADi's output is not of the shape this module
    was written for (see the module docstring).
    """
    notice = _NOTICE.match(source)
    functions = list(_FUNCTION.finditer(source))
    if notice is None or len(functions) != 1:
        raise ValueError(f"{name}.c: expected CasADi's notice and one casadi_f0, "
                         f"found {len(functions)}")
    function = functions[0]
    if function.group(2) != name or _EXPORTED.format(name=name) not in source:
        raise ValueError(f"{name}.c: casadi_f0 is not exported as {name}")
    real = re.search(r"^#define casadi_real (\w+)$", source, re.MULTILINE)
    if real is None or not re.search(rf"^#define casadi_int {INT_TYPE}$", source, re.MULTILINE):
        raise ValueError(f"{name}.c: casadi_real/casadi_int definitions not found")
    sizes = {kind: value for symbol, kind, value in _SIZE.findall(header) if symbol == name}
    if set(sizes) != {"ARG", "RES", "IW", "W"}:
        raise ValueError(f"{name}.h: work-size macros not found")
    declarations, statements, used = _body(function.group(3), name)
    text = "\n".join(statements)
    unused = [p for p in ("iw", "w", "mem") if not re.search(rf"\b{p}\b", text)]
    helpers = [HELPERS[h] for h in HELPERS if h in used]
    helpers += [ZERO_TESTS[h] for h in ZERO_TESTS if h in used]
    guard = name.upper() + "_H"
    # internal helpers named after the unit: unique across units (MISRA 5.9),
    # every symbol of every object starts with the unit's prefix
    helper_name = re.compile(r"\bcasadi_(" + "|".join((*HELPERS, *ZERO_TESTS)) + r")\(")
    helpers = [helper_name.sub(rf"{name}_\1(", h) for h in helpers]
    statements = [helper_name.sub(rf"{name}_\1(", line) for line in statements]
    c_text = "\n".join([
        notice.group(0).rstrip("\n"),
        f"/* {name}.c: CasADi's output rebuilt by codegen/plcshape.py.",
        " * Re-entrant (no static storage); every argument and result pointer is",
        " * required (no NULL checks). */",
        "#include <math.h>", "#include <stdint.h>", "", f'#include "{name}.h"', "",
        FP_PRAGMA, "", *[h + "\n" for h in helpers],
        function.group(1), _signature(name, " {"), *declarations,
        *[f"  (void) {p};" for p in unused], *statements, "  return 0;", "}", ""])
    h_text = "\n".join([
        notice.group(0).rstrip("\n"),
        f"#ifndef {guard}", f"#define {guard}", "", "#include <stdint.h>", "",
        "#ifdef __cplusplus", 'extern "C" {', "#endif", "",
        _type_macros(real.group(1)), "",
        function.group(1), _signature(name, ";"),
        *[f"#define {name}_SZ_{kind} {sizes[kind]}" for kind in ("ARG", "RES", "IW", "W")], "",
        "#ifdef __cplusplus", '} /* extern "C" */', "#endif", "", f"#endif /* {guard} */", ""])
    return c_text, h_text


def plc_problems(text: str) -> list[str]:
    """What in a finished unit is not in embedded shape (empty list = fine)."""
    code = re.sub(r"/\*.*?\*/", "", text, flags=re.DOTALL)
    checks = ((r"##", "token pasting"), (r"#define _|\b_CASADI", "reserved identifier"),
              (r"CASADI_SYMBOL_EXPORT|CASADI_PREFIX", "CasADi's macros"),
              (r"\bfmaxf?\(|\bfminf?\(", "library fmin/fmax"),
              (r"\bpowf?\(", "pow (not correctly rounded)"),
              (r"^static (?!const\b)[^(\n]*[;=]", "writable static storage"),
              (r"\bif \(res\[|arg\[\d+\]\?", "NULL checks"),
              (r"\blong\b", "long (not fixed width)"))
    return [what for pattern, what in checks if re.search(pattern, code, re.MULTILINE)]
