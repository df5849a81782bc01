"""CasADi SX graphs as sympy expressions and LaTeX, for the derivation notebooks.

A reviewer must see *the same expression the C code is generated from*, not a
second, hand-typed model. CasADi code generation walks the algorithm of an SX
function instruction by instruction; :func:`function_to_sympy` walks the very
same instruction list (:func:`design.instructions.instructions`, the walk the
Structured Text emitter ``codegen.st`` prints too) and builds one sympy
expression per output nonzero. Printing that with
:func:`to_latex` gives the equation shown in a notebook.

Constants are kept as exact doubles (``sympy.Float`` with 53-bit precision);
only the printing rounds them. With ``rationalize=True`` a constant that *is*
a short fraction in double precision (0.75, 0.5, 1/3 rounded) is shown as that
fraction; the value differs from the double by at most one rounding error.

For readable equations, :func:`symbolic_params` returns a copy of
:class:`~design.parameters.Params` whose physical fields are CasADi symbols,
so that the unchanged design builders (``build_cylinder_model``,
``lie_derivative``) produce expressions in ``A_k``, ``alpha``, ``E'`` ... The
notebooks check that substituting the numbers back gives the numeric design
function on random points.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

import casadi as ca
import sympy as sp

from design.instructions import instructions
from design.parameters import Params

# Params attribute -> LaTeX name of the paper's symbol.
PARAM_LATEX = {
    "piston_area": "A_k",
    "area_ratio": r"\alpha",
    "leakage_coefficient": "K_{li}",
    "bulk_modulus": "E'",
    "moving_mass": "m_k",
    "dead_volume_a": "V_{A0}",
    "dead_volume_b": "V_{B0}",
    "stroke": r"x_{p,\max}",
    "flow_coefficient": "c_v",
    "supply_pressure": "p_s",
    "tank_pressure": "p_t",
    "sample_time": r"\tau",
    "force_gain": "k_0",
    "position_gain": "k_p",
    "velocity_gain": "k_v",
    "friction_viscous": r"\nu",
    "friction_coulomb": "F_{c0}",
}

# State names of x = [x_p, v_p, p_A, p_B] as LaTeX symbols.
STATE_LATEX = ("x_p", "v_p", "p_A", "p_B")


# A sympy Symbol is also a logic Boolean, so "is a condition" means one of these.
_CONDITION_TYPES = (sp.core.relational.Relational, sp.logic.boolalg.BooleanFunction,
                    sp.logic.boolalg.BooleanAtom)


def _as_boolean(value):
    """A work entry used as a condition: CasADi treats nonzero as true."""
    if isinstance(value, _CONDITION_TYPES):
        return value
    return sp.Ne(value, 0)


def _as_number(value):
    """A work entry used in arithmetic: a condition counts as 1 or 0."""
    if isinstance(value, _CONDITION_TYPES):
        if value == sp.true:
            return sp.Integer(1)
        if value == sp.false:
            return sp.Integer(0)
        return sp.Piecewise((1, value), (0, True))
    return value


def _constant(value: float, rationalize: bool):
    if math.isinf(value):
        return sp.oo if value > 0 else -sp.oo
    if math.isnan(value):
        return sp.nan
    if float(value).is_integer() and abs(value) < 2 ** 53:
        return sp.Integer(int(value))
    if rationalize:
        fraction = Fraction(value).limit_denominator(64)
        if fraction.numerator / fraction.denominator == value:
            return sp.Rational(fraction.numerator, fraction.denominator)
    return sp.Float(value, precision=53)


# opcode -> function of the (already converted) operands.
_UNARY = {
    ca.OP_ASSIGN: lambda x: x,
    ca.OP_NEG: lambda x: -x,
    ca.OP_EXP: sp.exp,
    ca.OP_LOG: sp.log,
    ca.OP_SQRT: sp.sqrt,
    ca.OP_SQ: lambda x: x ** 2,
    ca.OP_TWICE: lambda x: 2 * x,
    ca.OP_INV: lambda x: 1 / x,
    ca.OP_SIN: sp.sin,
    ca.OP_COS: sp.cos,
    ca.OP_TAN: sp.tan,
    ca.OP_ASIN: sp.asin,
    ca.OP_ACOS: sp.acos,
    ca.OP_ATAN: sp.atan,
    ca.OP_SINH: sp.sinh,
    ca.OP_COSH: sp.cosh,
    ca.OP_TANH: sp.tanh,
    ca.OP_ASINH: sp.asinh,
    ca.OP_ACOSH: sp.acosh,
    ca.OP_ATANH: sp.atanh,
    ca.OP_FLOOR: sp.floor,
    ca.OP_CEIL: sp.ceiling,
    ca.OP_FABS: sp.Abs,
    ca.OP_SIGN: sp.sign,          # sign(0) = 0 in both CasADi and sympy
    ca.OP_ERF: sp.erf,
    ca.OP_ERFINV: sp.erfinv,
    ca.OP_LOG1P: lambda x: sp.log(1 + x),
    ca.OP_EXPM1: lambda x: sp.exp(x) - 1,
}
_BINARY = {
    ca.OP_ADD: lambda x, y: x + y,
    ca.OP_SUB: lambda x, y: x - y,
    ca.OP_MUL: lambda x, y: x * y,
    ca.OP_DIV: lambda x, y: x / y,
    ca.OP_POW: lambda x, y: x ** y,
    ca.OP_CONSTPOW: lambda x, y: x ** y,
    ca.OP_FMIN: sp.Min,
    ca.OP_FMAX: sp.Max,
    ca.OP_ATAN2: sp.atan2,
    ca.OP_HYPOT: lambda x, y: sp.sqrt(x ** 2 + y ** 2),
    # C fmod truncates towards zero: x - y trunc(x / y)
    ca.OP_FMOD: lambda x, y: x - y * sp.sign(x / y) * sp.floor(sp.Abs(x / y)),
    ca.OP_COPYSIGN: lambda x, y: sp.Abs(x) * sp.sign(y),
}
_COMPARISON = {
    ca.OP_LT: sp.Lt,
    ca.OP_LE: sp.Le,
    ca.OP_EQ: sp.Eq,
    ca.OP_NE: sp.Ne,
}


def default_input_symbols(function: ca.Function) -> dict[str, list[sp.Symbol]]:
    """One sympy symbol per input nonzero: ``name`` (scalar) or ``name_i``."""
    symbols = {}
    for i in range(function.n_in()):
        name = function.name_in(i)
        count = function.nnz_in(i)
        symbols[name] = [sp.Symbol(name)] if count == 1 and function.numel_in(i) == 1 \
            else [sp.Symbol(f"{name}_{k}") for k in range(count)]
    return symbols


def function_to_sympy(function: ca.Function, input_symbols: dict | None = None,
                      rationalize: bool = True) -> dict[str, sp.Matrix]:
    """Replay the algorithm of an SX function in sympy.

    Parameters
    ----------
    function : casadi.Function
        An SX function (an MX function is expanded to SX first).
    input_symbols : dict, optional
        Input name -> sequence of sympy expressions, one per structural
        nonzero of that input (column-major, as CasADi stores them). Inputs
        not given get :func:`default_input_symbols`.
    rationalize : bool
        Show constants that are exact short fractions (0.75) as fractions.

    Returns
    -------
    dict of str -> sympy.Matrix
        Output name -> matrix of the output's shape; structural zeros are 0.

    Raises
    ------
    NotImplementedError
        For an instruction without a sympy counterpart (e.g. a call to a
        never-inlined function); the message names the opcode.
    """
    if not function.is_a("SXFunction"):
        function = function.expand()
    algorithm = instructions(function)       # the walk the ST emitter prints, too
    symbols = default_input_symbols(function)
    for name, values in (input_symbols or {}).items():
        index = function.index_in(name)
        values = list(values)
        if len(values) != function.nnz_in(index):
            raise ValueError(f"input {name!r} has {function.nnz_in(index)} nonzeros, "
                             f"got {len(values)} symbols")
        symbols[name] = values
    inputs = [symbols[function.name_in(i)] for i in range(function.n_in())]
    outputs = []
    for o in range(function.n_out()):
        outputs.append(sp.zeros(function.size1_out(o), function.size2_out(o)))
    output_rows = [function.sparsity_out(o).row() for o in range(function.n_out())]
    output_cols = [function.sparsity_out(o).get_col() for o in range(function.n_out())]

    work: list = [None] * algorithm.work_size
    for k, instruction in enumerate(algorithm.body):
        op, arg = instruction.opcode, instruction.args
        res = -1 if instruction.result is None else instruction.result
        io = instruction.io or (0, 0)
        if op == ca.OP_CONST:
            work[res] = _constant(float(instruction.constant or 0.0), rationalize)
        elif op == ca.OP_INPUT:
            work[res] = inputs[io[0]][io[1]]
        elif op == ca.OP_OUTPUT:
            o, nz = io
            outputs[o][output_rows[o][nz], output_cols[o][nz]] = _as_number(work[arg[0]])
        elif op in _UNARY:
            work[res] = _UNARY[op](_as_number(work[arg[0]]))
        elif op in _BINARY:
            work[res] = _BINARY[op](_as_number(work[arg[0]]), _as_number(work[arg[1]]))
        elif op in _COMPARISON:
            work[res] = _COMPARISON[op](_as_number(work[arg[0]]), _as_number(work[arg[1]]))
        elif op == ca.OP_NOT:
            work[res] = sp.Not(_as_boolean(work[arg[0]]))
        elif op == ca.OP_AND:
            work[res] = sp.And(_as_boolean(work[arg[0]]), _as_boolean(work[arg[1]]))
        elif op == ca.OP_OR:
            work[res] = sp.Or(_as_boolean(work[arg[0]]), _as_boolean(work[arg[1]]))
        elif op == ca.OP_IF_ELSE_ZERO:
            # if_else(c, a, b) reaches the graph as if_else_zero(c, a) + if_else_zero(!c, b)
            work[res] = sp.Piecewise((_as_number(work[arg[1]]), _as_boolean(work[arg[0]])),
                                     (0, True))
        else:
            raise NotImplementedError(
                f"{function.name()}: instruction {k} is OP_{instruction.name}, "
                "which has no sympy counterpart here")
    return {function.name_out(o): outputs[o] for o in range(function.n_out())}


def expression_to_sympy(expression: ca.SX, inputs: Sequence[tuple[ca.SX, Sequence]],
                        rationalize: bool = True) -> sp.Matrix:
    """Convert an SX expression given its free symbols.

    Parameters
    ----------
    expression : casadi.SX
        Any SX matrix.
    inputs : list of (casadi.SX, sequence of sympy expressions)
        Each CasADi symbol (or symbolic vector) and the sympy expressions
        standing for its elements, in order.

    Returns
    -------
    sympy.Matrix
        Same shape as ``expression``.
    """
    names = [f"i{k}" for k in range(len(inputs))]
    function = ca.Function("expression", [sx for sx, _ in inputs], [expression],
                           names, ["value"])
    return function_to_sympy(function, {n: s for n, (_, s) in zip(names, inputs, strict=True)},
                             rationalize)["value"]


def state_symbols() -> list[sp.Symbol]:
    """sympy symbols x_p, v_p, p_A, p_B for the state vector (real)."""
    return [sp.Symbol(name, real=True) for name in STATE_LATEX]


def round_floats(expression, digits: int = 5):
    """Round every float constant of ``expression`` to ``digits`` significant digits."""
    if isinstance(expression, sp.MatrixBase):
        return expression.applyfunc(lambda e: round_floats(e, digits))
    return expression.xreplace({f: sp.Float(f, digits) for f in expression.atoms(sp.Float)})


def to_latex(expression, digits: int | None = 5, **settings) -> str:
    """LaTeX of a sympy expression; float constants rounded for reading only."""
    if digits is not None:
        expression = round_floats(expression, digits)
    settings.setdefault("full_prec", False)
    return sp.latex(expression, **settings)


def display_math(expression, lhs: str | None = None, digits: int | None = 5):
    """``IPython.display.Math`` showing ``lhs = expression`` (for notebooks)."""
    from IPython.display import Math  # notebook-only dependency, imported late

    body = expression if isinstance(expression, str) else to_latex(expression, digits)
    return Math(f"{lhs} = {body}" if lhs else body)


@dataclass(frozen=True)
class SymbolicParams:
    """Parameters with some fields replaced by CasADi symbols.

    Attributes
    ----------
    params : Params
        Copy of the numeric parameters; the chosen fields are ``casadi.SX``.
    names : tuple of str
        The replaced attribute names, in order.
    casadi_symbols : tuple of casadi.SX
        The scalar symbols standing for them.
    sympy_symbols : tuple of sympy.Symbol
        The same symbols for sympy (positive reals, LaTeX names of the paper).
    values : tuple of float
        Their numeric values (SI) in the original parameters.
    """

    params: Params
    names: tuple
    casadi_symbols: tuple
    sympy_symbols: tuple
    values: tuple

    @property
    def numeric_substitution(self) -> dict:
        """sympy symbol -> numeric value, for checking against the numeric design."""
        return dict(zip(self.sympy_symbols, self.values, strict=True))

    @property
    def casadi_vector(self) -> ca.SX:
        """All parameter symbols stacked into one column."""
        return ca.vertcat(*self.casadi_symbols)


def symbolic_params(params: Params, names=None) -> SymbolicParams:
    """Copy ``params`` with the physical quantities in ``names`` made symbolic.

    Parameters
    ----------
    params : Params
        Numeric parameters (SI).
    names : sequence of str, optional
        Attributes to replace; default every key of :data:`PARAM_LATEX`.
        A zero-valued parameter (the tank pressure at gauge zero) is a symbol
        like any other, so the equations keep their general form.
    """
    names = tuple(PARAM_LATEX if names is None else names)
    unknown = [n for n in names if n not in PARAM_LATEX]
    if unknown:
        raise ValueError(f"no LaTeX symbol for {unknown}")
    casadi_symbols = tuple(ca.SX.sym(n) for n in names)
    positive = {n: getattr(params, n) > 0 for n in names}
    sympy_symbols = tuple(sp.Symbol(PARAM_LATEX[n], real=True, positive=positive[n] or None)
                          for n in names)
    replaced = dataclasses.replace(params, **dict(zip(names, casadi_symbols, strict=True)))
    return SymbolicParams(params=replaced, names=names, casadi_symbols=casadi_symbols,
                          sympy_symbols=sympy_symbols,
                          values=tuple(float(getattr(params, n)) for n in names))


class SymbolicCylinder:
    """The design's cylinder model built on symbolic parameters, viewed in sympy.

    Attributes
    ----------
    symbolic : SymbolicParams
        The parameter symbols (CasADi and sympy).
    model : CylinderModel
        ``build_cylinder_model`` run unchanged on ``symbolic.params``.
    x : list of sympy.Symbol
        x_p, v_p, p_A, p_B.
    u, F_ext, F_r : sympy.Symbol
        Valve input, load force [N], friction force [N].
    p : dict
        Params attribute name -> sympy symbol (``p["piston_area"]`` is A_k).
    kappa_a, kappa_b : sympy.Symbol
        Abbreviations E'/V_A(x_p) and E'/V_B(x_p).
    """

    def __init__(self, params: Params):
        from design.model import build_cylinder_model, chamber_volume_a, chamber_volume_b

        self.symbolic = symbolic_params(params)
        self.model = build_cylinder_model(self.symbolic.params)
        self.x = state_symbols()
        self.u = sp.Symbol("u", real=True)
        self.F_ext, self.F_r = sp.symbols(r"F_{\mathrm{ext}} F_r", real=True)
        self.p = dict(zip(self.symbolic.names, self.symbolic.sympy_symbols, strict=True))
        self._inputs = [(self.model.x, self.x), (self.model.u, [self.u]),
                        (self.model.F_ext, [self.F_ext]), (self.model.F_r, [self.F_r]),
                        (self.symbolic.casadi_vector, self.symbolic.sympy_symbols)]
        self.kappa_a, self.kappa_b = sp.symbols(r"\kappa_A \kappa_B", positive=True)
        self.volume_a = self.to_sympy(chamber_volume_a(self.symbolic.params, self.model.x[0]))
        self.volume_b = self.to_sympy(chamber_volume_b(self.symbolic.params, self.model.x[0]))

    def to_sympy(self, expression: ca.SX):
        """A machine expression in x, u, F_ext, F_r and the parameters, as sympy.

        Scalars come back as a sympy expression, everything else as a Matrix.
        """
        out = expression_to_sympy(expression, self._inputs)
        return out[0] if out.shape == (1, 1) else out

    def with_kappa(self, expression):
        """Fold if_else branches and write E'/V_A, E'/V_B as kappa_A, kappa_B.

        A pure renaming: substituting the volumes back gives the input.
        """
        fold = sp.piecewise_fold
        folded = expression.applyfunc(fold) if isinstance(expression, sp.MatrixBase) \
            else fold(expression)
        bulk = self.p["bulk_modulus"]
        return folded.subs({self.volume_a: bulk / self.kappa_a,
                            self.volume_b: bulk / self.kappa_b})

    def without_kappa(self, expression):
        """Undo :meth:`with_kappa` (kappa -> E'/V)."""
        bulk = self.p["bulk_modulus"]
        return expression.subs({self.kappa_a: bulk / self.volume_a,
                                self.kappa_b: bulk / self.volume_b})
