"""The instruction list of an SX ``casadi.Function``, walked once for every printer.

CasADi's C code generator prints an SX function's algorithm one instruction
at a time, on CasADi's own work slots. Everything else here that must show
or execute *that same algorithm* walks the same list through
:func:`instructions`: the sympy/LaTeX view of the notebooks
(``design.analysis.symbolic_latex``) and the IEC 61131-3 Structured Text
emitter (``codegen.st``). A printer only maps each :class:`Instruction` to
its own notation; nothing is reordered or simplified, so a printer that
maps each operation to the same IEEE operation computes the C's bits.

Each record also carries the *kind* of every slot it reads and writes:
CasADi stores comparison and logic results as reals (1.0 or 0.0) in slots
it reuses for arithmetic, while a typed language (ST) needs a ``BOOL`` for a
condition and a real for a number. ``"bool"`` marks a slot written by a
comparison, a logic operation or ``not``; every other slot is ``"real"``.

casadi 3.8 API used: ``n_instructions``, ``instruction_id``,
``instruction_input``, ``instruction_output``, ``instruction_constant``,
``sz_w``.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

#: CasADi opcode -> its name without ``OP_`` (``ca.OP_ADD`` -> ``"ADD"``).
OPCODE_NAMES = {getattr(ca, n): n[3:] for n in dir(ca) if n.startswith("OP_")}
#: Opcodes whose result is a condition (kind ``"bool"``).
CONDITION_OPCODES = frozenset({ca.OP_LT, ca.OP_LE, ca.OP_EQ, ca.OP_NE, ca.OP_NOT, ca.OP_AND,
                               ca.OP_OR})
#: Opcodes that read two slots (the rest of the operations read one).
BINARY_OPCODES = frozenset({ca.OP_ADD, ca.OP_SUB, ca.OP_MUL, ca.OP_DIV, ca.OP_POW,
                            ca.OP_CONSTPOW, ca.OP_FMIN, ca.OP_FMAX, ca.OP_ATAN2, ca.OP_HYPOT,
                            ca.OP_FMOD, ca.OP_COPYSIGN, ca.OP_LT, ca.OP_LE, ca.OP_EQ, ca.OP_NE,
                            ca.OP_AND, ca.OP_OR, ca.OP_IF_ELSE_ZERO})
#: Opcodes that read one slot.
UNARY_OPCODES = frozenset({
    ca.OP_ASSIGN, ca.OP_NEG, ca.OP_NOT, ca.OP_EXP, ca.OP_LOG, ca.OP_SQRT, ca.OP_SQ, ca.OP_TWICE,
    ca.OP_INV, ca.OP_SIN, ca.OP_COS, ca.OP_TAN, ca.OP_ASIN, ca.OP_ACOS, ca.OP_ATAN, ca.OP_SINH,
    ca.OP_COSH, ca.OP_TANH, ca.OP_ASINH, ca.OP_ACOSH, ca.OP_ATANH, ca.OP_FLOOR, ca.OP_CEIL,
    ca.OP_FABS, ca.OP_SIGN, ca.OP_ERF, ca.OP_ERFINV, ca.OP_LOG1P, ca.OP_EXPM1})


@dataclass(frozen=True)
class Instruction:
    """One instruction of the algorithm.

    Attributes
    ----------
    opcode : int
        CasADi's opcode (``casadi.OP_*``).
    name : str
        Its name without ``OP_`` (``"ADD"``, ``"CONST"``, ``"INPUT"`` ...).
    result : int or None
        Work slot written; None for ``OUTPUT``.
    args : tuple of int
        Work slots read, in operand order (none for ``CONST`` and ``INPUT``).
    arg_kinds : tuple of str
        ``"real"`` or ``"bool"``: what each read slot holds at this point.
    result_kind : str or None
        What the written slot holds afterwards.
    constant : float or None
        The value of a ``CONST``.
    io : tuple of int or None
        ``(input index, nonzero)`` of an ``INPUT``, ``(output index,
        nonzero)`` of an ``OUTPUT``.
    """

    opcode: int
    name: str
    result: int | None
    args: tuple[int, ...]
    arg_kinds: tuple[str, ...]
    result_kind: str | None
    constant: float | None = None
    io: tuple[int, int] | None = None


@dataclass(frozen=True)
class Algorithm:
    """The walked function: its signature, work size and instructions.

    Attributes
    ----------
    name : str
    inputs, outputs : tuple of (str, int)
        Name and number of structural nonzeros of each input / output.
    work_size : int
        Number of work slots (``sz_w``).
    body : tuple of Instruction
    slot_kinds : dict
        Slot -> the kinds it ever holds (a slot CasADi reuses may hold both).
    """

    name: str
    inputs: tuple[tuple[str, int], ...]
    outputs: tuple[tuple[str, int], ...]
    work_size: int
    body: tuple[Instruction, ...]
    slot_kinds: dict[int, frozenset[str]]

    def opcode_names(self) -> set[str]:
        """Names of the opcodes the algorithm uses."""
        return {instruction.name for instruction in self.body}


def instructions(function: ca.Function) -> Algorithm:
    """Walk ``function``'s instruction list (an MX function is expanded to SX first).

    Raises
    ------
    NotImplementedError
        For an instruction that is not an elementary operation (a call of a
        never-inlined function, ``OP_CALL``); the message names the opcode.
    ValueError
        If an instruction reads a slot nothing wrote before (not an SX
        algorithm of this shape; names the instruction).
    """
    if not function.is_a("SXFunction"):
        function = function.expand()
    kinds: dict[int, str] = {}
    seen: dict[int, set[str]] = {}
    body = []
    reads: tuple[int, ...]
    result: int | None
    for k in range(function.n_instructions()):
        opcode = function.instruction_id(k)
        arg = tuple(int(a) for a in function.instruction_input(k))
        res = tuple(int(r) for r in function.instruction_output(k))
        name = OPCODE_NAMES.get(opcode, str(opcode))
        constant = io = None
        if opcode == ca.OP_CONST:
            reads, result, constant = (), res[0], float(function.instruction_constant(k))
        elif opcode == ca.OP_INPUT:
            reads, result, io = (), res[0], (arg[0], arg[1])
        elif opcode == ca.OP_OUTPUT:
            reads, result, io = arg[:1], None, (res[0], res[1])
        elif opcode in BINARY_OPCODES or opcode in UNARY_OPCODES:
            reads, result = arg[:2] if opcode in BINARY_OPCODES else arg[:1], res[0]
        else:
            raise NotImplementedError(f"{function.name()}: instruction {k} is OP_{name}, "
                                      "not an elementary operation")
        missing = [s for s in reads if s not in kinds]
        if missing:
            raise ValueError(f"{function.name()}: instruction {k} ({name}) reads slot(s) "
                             f"{missing} before anything wrote them")
        arg_kinds = tuple(kinds[s] for s in reads)
        result_kind = None
        if result is not None:
            result_kind = "bool" if opcode in CONDITION_OPCODES else "real"
            kinds[result] = result_kind
            seen.setdefault(result, set()).add(result_kind)
        body.append(Instruction(opcode, name, result, reads, arg_kinds, result_kind,
                                constant, io))
    return Algorithm(
        name=function.name(),
        inputs=tuple((function.name_in(i), int(function.nnz_in(i)))
                     for i in range(function.n_in())),
        outputs=tuple((function.name_out(i), int(function.nnz_out(i)))
                      for i in range(function.n_out())),
        work_size=int(function.sz_w()), body=tuple(body),
        slot_kinds={slot: frozenset(held) for slot, held in sorted(seen.items())})
