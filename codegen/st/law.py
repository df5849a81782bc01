"""A design function as an IEC 61131-3 function block, printed from its CasADi instruction list.

The C of a design function is CasADi's print of its instruction list
(``codegen.emit``); :func:`function_block` prints the same list
(:func:`design.instructions.instructions`) as Structured Text, one statement
per instruction, on the same work slots (``w<slot>``, ``c<slot>`` for a slot
holding a condition)::

    C (generated_c/double)          ST (hydrosmc export st)
    a3=(a1*a2);                     w3 := w1 * w2;
    a5=casadi_fmax(a3,a4);          w5 := MAX(w3, w4);
    a6=((a5<a2) ? 1.0 : 0.0);       c6 := w5 < w2;
    a7=casadi_if_else_zero(a6,a3);  w7 := SEL(c6, 0.0, w3);

The operations are IEEE operations in the same order, so on an IEEE runtime
the ST computes the C's bits; the only standard functions used are ``SQRT``,
``ABS``, ``MIN``, ``MAX`` and ``SEL``. An instruction outside that set
(``pow``, ``exp`` ...) is refused with its name rather than approximated.
"""
from __future__ import annotations

import math
import struct
from typing import Mapping, Sequence

import casadi as ca

from design.instructions import Algorithm, Instruction

from .pou import Pou, Variable

#: ST type of ``casadi_real`` per precision.
REAL_TYPES = {"double": "LREAL", "float": "REAL"}

_INFIX = {ca.OP_ADD: "+", ca.OP_SUB: "-", ca.OP_MUL: "*", ca.OP_DIV: "/"}
_COMPARE = {ca.OP_LT: "<", ca.OP_LE: "<=", ca.OP_EQ: "=", ca.OP_NE: "<>"}
_FUNCTIONS = {ca.OP_SQRT: "SQRT", ca.OP_FABS: "ABS"}
_MIN_MAX = {ca.OP_FMIN: "MIN", ca.OP_FMAX: "MAX"}


def st_literal(value: float, precision: str) -> str:
    """A real literal that reads back as exactly ``value`` (rounded to float for REAL).

    Shortest round-trip digits for LREAL, the float's 9 significant digits for
    REAL; always a digit on both sides of the point and an upper-case exponent
    (``1.0E-05``): blark and several PLC compilers refuse ``.5`` and ``5.``.
    A 9-digit decimal of a float lies within 2^-30 (relative) of it, far inside
    the half-ulp distance 2^-24 to the next rounding boundary, so a compiler
    that reads it through LREAL first still lands on the same REAL.
    """
    if not math.isfinite(value):
        raise ValueError(f"the non-finite constant {value!r} has no Structured Text literal")
    if precision == "float":
        value = struct.unpack("<f", struct.pack("<f", float(value)))[0]
        text = f"{value:.9g}"
    else:
        text = repr(float(value))
    mantissa, _, exponent = text.partition("e")
    if "." not in mantissa:
        mantissa += ".0"
    return mantissa + (f"E{exponent}" if exponent else "")


def element_names(algorithm: Algorithm, names: Mapping[str, Sequence[str]]) -> dict:
    """Input or output name -> one ST name per nonzero (given, or ``name``/``name_k``)."""
    result = {}
    for name, nnz in (*algorithm.inputs, *algorithm.outputs):
        given = names.get(name)
        chosen = list(given) if given is not None else (
            [name] if nnz == 1 else [f"{name}_{k}" for k in range(nnz)])
        if len(chosen) != nnz:
            raise ValueError(f"{algorithm.name}.{name} has {nnz} nonzeros, "
                             f"got {len(chosen)} names")
        result[name] = chosen
    return result


class _Printer:
    """Maps one instruction to one ST statement (see the module docstring)."""

    def __init__(self, algorithm: Algorithm, precision: str, names: dict, flags: set[str]):
        self.algorithm, self.precision, self.names, self.flags = algorithm, precision, names, flags
        self.zero, self.one = st_literal(0.0, precision), st_literal(1.0, precision)
        self.input_names = [names[n] for n, _ in algorithm.inputs]
        self.output_names = [names[n] for n, _ in algorithm.outputs]

    def real(self, slot: int, kind: str) -> str:
        """A read slot as a number (a condition counts 1 or 0, as in CasADi)."""
        return f"w{slot}" if kind == "real" else f"SEL(c{slot}, {self.zero}, {self.one})"

    def condition(self, slot: int, kind: str) -> str:
        """A read slot as a condition (a real is true when nonzero; NaN is nonzero)."""
        return f"c{slot}" if kind == "bool" else f"(w{slot} <> {self.zero})"

    def statement(self, ins: Instruction) -> str:
        a = [self.real(s, k) for s, k in zip(ins.args, ins.arg_kinds, strict=True)]
        op = ins.opcode
        if op == ca.OP_OUTPUT:
            assert ins.io is not None
            return f"{self.output_names[ins.io[0]][ins.io[1]]} := {a[0]};"
        if op == ca.OP_CONST:
            assert ins.constant is not None
            expression = st_literal(ins.constant, self.precision)
        elif op == ca.OP_INPUT:
            assert ins.io is not None
            element = self.input_names[ins.io[0]][ins.io[1]]
            # the C wrapper's (flag != 0) ? 1 : 0 of an int32_t mode flag
            expression = (f"SEL({element}, {self.zero}, {self.one})" if element in self.flags
                          else element)
        elif op in _INFIX:
            expression = f"{a[0]} {_INFIX[op]} {a[1]}"
        elif op == ca.OP_NEG:
            expression = f"-{a[0]}"
        elif op == ca.OP_ASSIGN:
            expression = a[0]
        elif op == ca.OP_SQ:
            expression = f"{a[0]} * {a[0]}"
        elif op == ca.OP_TWICE:
            expression = f"{a[0]} + {a[0]}"
        elif op == ca.OP_INV:
            expression = f"{self.one} / {a[0]}"
        elif op in _FUNCTIONS:
            expression = f"{_FUNCTIONS[op]}({a[0]})"
        elif op in _MIN_MAX:
            expression = f"{_MIN_MAX[op]}({a[0]}, {a[1]})"
        elif op == ca.OP_SIGN:      # casadi_sign: -1, 1, or x itself (+-0, NaN)
            expression = (f"SEL({a[0]} < {self.zero}, SEL({a[0]} > {self.zero}, {a[0]}, "
                          f"{self.one}), -{self.one})")
        elif op in _COMPARE:
            expression = f"{a[0]} {_COMPARE[op]} {a[1]}"
        elif op in (ca.OP_AND, ca.OP_OR):
            b = [self.condition(s, k) for s, k in zip(ins.args, ins.arg_kinds, strict=True)]
            expression = f"{b[0]} {'AND' if op == ca.OP_AND else 'OR'} {b[1]}"
        elif op == ca.OP_NOT:
            expression = f"NOT {self.condition(ins.args[0], ins.arg_kinds[0])}"
        elif op == ca.OP_IF_ELSE_ZERO:      # c ? x : 0
            expression = (f"SEL({self.condition(ins.args[0], ins.arg_kinds[0])}, "
                          f"{self.zero}, {a[1]})")
        else:
            raise NotImplementedError(
                f"{self.algorithm.name}: OP_{ins.name} has no Structured Text form from "
                "SQRT, ABS, MIN, MAX and SEL; the emitter refuses it rather than approximate it")
        assert ins.result is not None
        target = f"w{ins.result}" if ins.result_kind == "real" else f"c{ins.result}"
        return f"{target} := {expression};"


def function_block(algorithm: Algorithm, fb_name: str, precision: str,
                   names: Mapping[str, Sequence[str]], docs: Mapping[str, str],
                   comment: str, flags: Sequence[str] = ()) -> Pou:
    """The function block computing ``algorithm`` (one call = one evaluation).

    Parameters
    ----------
    algorithm : Algorithm
        :func:`design.instructions.instructions` of the function.
    fb_name : str
        Name of the function block.
    precision : {"double", "float"}
        ``LREAL`` or ``REAL`` variables and literals.
    names : mapping
        Input/output name -> ST names of its nonzeros (:func:`element_names`).
    docs : mapping
        ST name -> comment of its declaration.
    comment : str
        What the block computes (its header comment).
    flags : sequence of str
        Inputs that are ``BOOL`` (mode flags; 1.0 / 0.0 inside the algorithm).
    """
    real = REAL_TYPES[precision]
    names = element_names(algorithm, names)
    flag_set = set(flags)
    printer = _Printer(algorithm, precision, names, flag_set)
    body = tuple(printer.statement(ins) for ins in algorithm.body)

    def declared(group, kind=None):
        return tuple(Variable(n, kind or ("BOOL" if n in flag_set else real), docs.get(n))
                     for name, _ in group for n in names[name])

    work = tuple(Variable(f"w{slot}", real) for slot, kinds in algorithm.slot_kinds.items()
                 if "real" in kinds)
    conditions = tuple(Variable(f"c{slot}", "BOOL") for slot, kinds in
                       algorithm.slot_kinds.items() if "bool" in kinds)
    counts = f"{len(algorithm.body)} instructions, {real}"
    return Pou(
        name=fb_name,
        comment=(f"{comment} Printed from the CasADi instruction list of {algorithm.name} "
                 f"({counts}) by hydrosmc export st; do not edit."),
        sections=(("VAR_INPUT", declared(algorithm.inputs)),
                  ("VAR_OUTPUT", declared(algorithm.outputs, real)),
                  ("VAR_TEMP", work + conditions)),
        body=body)
