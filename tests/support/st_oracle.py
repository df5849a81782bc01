"""Test oracle: execute Structured Text from blark's parse tree, on many inputs at once.

Not a PLC and not shipped: it runs the ``blark.transform`` dataclasses of the
emitted function blocks so a test can compare them with the generated C.
Every value is a numpy array with one element per input row, so the
straight-line law runs 10 000 inputs in one pass; ``IF`` needs a condition
that is the same on every row (the wrapper's harness runs one row at a time).

Semantics (the choices a real runtime might make differently are marked *):

* ``LREAL`` is float64, ``REAL`` float32, ``BOOL`` bool; ``DINT``/``UDINT``/
  ``DWORD`` are int64 arrays wrapped to their width on assignment. Every
  operation is one IEEE operation in the declared type, rounded per
  operation; an untyped literal takes the type of the other operand (numpy's
  weak Python scalars), and is rounded to the variable's type on assignment.
* ``SQRT`` is IEEE's correctly rounded square root, ``ABS`` exact.
* ``MIN``/``MAX``: the smaller / larger argument; *on a tie (``-0.0`` against
  ``0.0``) or an unordered pair (NaN) the first or the second argument,
  chosen by ``ties`` -- IEC 61131-3 leaves both open, so a test runs both.
* ``SEL(G, IN0, IN1)`` is ``IN1`` where ``G`` else ``IN0``.
* VAR_TEMP is zero at every call, VAR and outputs keep their values.
"""
from __future__ import annotations

import numpy as np
from blark import parse_source_code

REALS = {"LREAL": np.float64, "REAL": np.float32}
INTEGERS = {"DINT": (32, True), "UDINT": (32, False), "DWORD": (32, False), "INT": (16, True),
            "UINT": (16, False)}


class Return(Exception):
    """``RETURN`` inside a function block."""


def convert(value, type_name: str, rows: int):
    """``value`` as an array of ``rows`` elements of the IEC type ``type_name``."""
    value = np.broadcast_to(np.asarray(value), (rows,))
    if type_name in REALS:
        return value.astype(REALS[type_name])
    if type_name == "BOOL":
        return value.astype(bool)
    if type_name in INTEGERS:
        bits, signed = INTEGERS[type_name]
        wrapped = value.astype(np.int64) & ((1 << bits) - 1)
        return wrapped - ((wrapped >= (1 << (bits - 1))) << bits) if signed else wrapped
    raise TypeError(f"the oracle has no type {type_name}")


class BlockType:
    """One FUNCTION_BLOCK of the parsed sources: its variables and statements."""

    def __init__(self, node, program: "Program"):
        self.name, self.program = str(node.name), program
        self.variables: dict[str, tuple[str, str, object]] = {}   # name -> (section, type, init)
        for block in node.declarations:
            section = type(block).__name__
            if "CONSTANT" in str(getattr(block, "attrs", "") or ""):
                section = "Constants"
            for item in block.items:
                for declared in item.variables:
                    self.variables[str(declared.variable.name)] = (
                        section, str(item.init.spec), item.init.value)
        self.body = node.body.statements if node.body is not None else []


class Instance:
    """One instance of a function block over ``rows`` input rows."""

    def __init__(self, block: BlockType, rows: int):
        self.block, self.rows, self.values = block, rows, {}
        for name, (_, type_name, init) in block.variables.items():
            self.values[name] = self._initial(type_name, init)

    def _initial(self, type_name: str, init):
        if type_name in self.block.program.blocks:
            return Instance(self.block.program.blocks[type_name], self.rows)
        value = 0 if init is None else self.block.program.evaluate(init, self)
        return convert(value, type_name, self.rows)

    def __call__(self, **inputs) -> "Instance":
        """Set the inputs (arrays or scalars), run the body once, return self."""
        for name, value in inputs.items():
            section, type_name, _ = self.block.variables[name]
            if section != "InputDeclarations":
                raise KeyError(f"{name} is not an input of {self.block.name}")
            self.values[name] = convert(value, type_name, self.rows)
        for name, (section, type_name, init) in self.block.variables.items():
            if section == "TemporaryVariableDeclarations":
                self.values[name] = self._initial(type_name, init)
        try:
            self.block.program.execute(self.block.body, self)
        except Return:
            pass
        return self

    def __getitem__(self, name: str):
        return self.values[name]


class Program:
    """Every FUNCTION_BLOCK of the given ST sources, parsed by blark.

    ``ties`` is ``"first"`` or ``"second"``: which argument ``MIN``/``MAX``
    return when neither is smaller (see the module docstring).
    """

    def __init__(self, *sources: str, ties: str = "first"):
        if ties not in ("first", "second"):
            raise ValueError("ties must be 'first' or 'second'")
        self.ties, self.blocks = ties, {}
        for text in sources:
            result = parse_source_code(text)
            if getattr(result, "exception", None) is not None:
                raise result.exception
            for item in result.transform().items:
                if type(item).__name__ == "FunctionBlock":
                    self.blocks[str(item.name)] = BlockType(item, self)

    def instance(self, name: str, rows: int = 1) -> Instance:
        return Instance(self.blocks[name], rows)

    def execute(self, statements, inst: Instance) -> None:
        for statement in statements:
            kind = type(statement).__name__
            if kind == "AssignmentStatement":
                value = self.evaluate(statement.expression, inst)
                for target in statement.variables:
                    self.assign(str(target.name), value, inst)
            elif kind == "IfStatement":
                self._if(statement, inst)
            elif kind == "ReturnStatement":
                raise Return()
            elif kind == "FunctionCallStatement":
                callee = inst.values[str(statement.name.name)]
                callee(**{str(p.name.name): self.evaluate(p.value, inst)
                          for p in statement.parameters})
            else:
                raise NotImplementedError(f"the oracle has no statement {kind}")

    def _if(self, statement, inst: Instance) -> None:
        clauses = [(statement.if_expression, statement.statements),
                   *((c.if_expression, c.statements) for c in statement.else_ifs)]
        for condition, body in clauses:
            if self._uniform(self.evaluate(condition, inst)):
                self.execute(body.statements if body else [], inst)
                return
        if statement.else_clause is not None and statement.else_clause.statements is not None:
            self.execute(statement.else_clause.statements.statements, inst)

    @staticmethod
    def _uniform(condition) -> bool:
        condition = np.asarray(condition, dtype=bool)
        if condition.size and condition.min() != condition.max():
            raise NotImplementedError("IF on a condition that differs between rows: "
                                      "run the block one row at a time")
        return bool(condition.reshape(-1)[0]) if condition.size else False

    def assign(self, name: str, value, inst: Instance) -> None:
        section, type_name, _ = inst.block.variables[name]
        if section == "Constants":
            raise TypeError(f"assignment to the constant {name}")
        inst.values[name] = convert(value, type_name, inst.rows)

    def evaluate(self, e, inst: Instance):
        kind = type(e).__name__
        if kind == "SimpleVariable":
            return inst.values[str(e.name)]
        if kind == "MultiElementVariable":
            value = inst.values[str(e.name.name)]
            for element in e.elements:
                value = value.values[str(element.field.name)]
            return value
        if kind == "Real":
            value = float(str(e.value))
            return REALS[str(e.type_name)](value) if e.type_name else value
        if kind == "Integer":
            return int(str(e.value))
        if kind == "HexInteger":
            return int(str(e.value).replace("_", ""), 16)
        if kind == "Boolean":
            return str(e.value).upper() in ("TRUE", "1")
        if kind == "ParenthesizedExpression":
            return self.evaluate(e.expr, inst)
        if kind == "UnaryOperation":
            return self._unary(str(e.op).upper(), self.evaluate(e.expr, inst))
        if kind == "BinaryOperation":
            return self._binary(str(e.op).upper(), self.evaluate(e.left, inst),
                                self.evaluate(e.right, inst))
        if kind == "FunctionCall":
            return self._call(str(e.name.name).upper(),
                              [self.evaluate(p.value, inst) for p in e.parameters])
        raise NotImplementedError(f"the oracle has no expression {kind}: {e}")

    @staticmethod
    def _unary(op: str, value):
        if op == "-":
            return -value
        if op == "NOT":
            array = np.asarray(value)
            return np.logical_not(array) if array.dtype == bool else ~array & 0xFFFFFFFF
        raise NotImplementedError(f"the oracle has no unary {op}")

    @staticmethod
    def _binary(op: str, a, b):
        with np.errstate(all="ignore"):
            arithmetic = {"+": np.add, "-": np.subtract, "*": np.multiply, "/": np.divide,
                          "<": np.less, "<=": np.less_equal, ">": np.greater,
                          ">=": np.greater_equal, "=": np.equal, "<>": np.not_equal}
            if op in arithmetic:
                return arithmetic[op](a, b)
        logic = {"AND": (np.logical_and, np.bitwise_and), "OR": (np.logical_or, np.bitwise_or),
                 "XOR": (np.logical_xor, np.bitwise_xor)}
        if op in logic:
            boolean = np.asarray(a).dtype == bool or np.asarray(b).dtype == bool
            return logic[op][0 if boolean else 1](a, b)
        raise NotImplementedError(f"the oracle has no operator {op}")

    def _call(self, name: str, args):
        with np.errstate(all="ignore"):
            if name == "SQRT":
                return np.sqrt(args[0])
            if name == "ABS":
                return np.abs(args[0])
            if name in ("MIN", "MAX"):
                a, b = args
                first, second = (a < b, b < a) if name == "MIN" else (a > b, b > a)
                tie = a if self.ties == "first" else b
                return np.where(first, a, np.where(second, b, tie))
            if name == "SEL":
                return np.where(args[0], args[2], args[1])
        raise NotImplementedError(f"the oracle has no function {name}")
