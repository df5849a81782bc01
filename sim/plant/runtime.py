"""The truth plant's parameters as run-time inputs of its step: one build for any truth.

A campaign runs hundreds of truth plants (mass, bulk modulus, friction, valve,
supply pressure, leakage, dead volumes, ...). Compiled in as constants, each
would cost seconds of code generation and compilation against milliseconds
for its run; as an input vector ``theta`` of the step, one build serves them
all.

How, without changing a single double. :func:`parametric_truth` gives a copy
of a :class:`TruthParams` whose run-time fields are :class:`Parameter`
objects: numbers that remember how they were computed. The equations of
:mod:`sim.plant.equations` run unchanged on it. Arithmetic between parameters
and numbers stays Python float arithmetic (exactly what built the constants
before: ``1 / m_k``, ``2 zeta omega``, ``omega ** 2``); only where a value
meets a CasADi expression does it become a symbol, an entry of theta, whose
value :meth:`Registry.values` recomputes for any truth by replaying the same
float operations. The generated code therefore multiplies by the same
doubles it multiplied by as constants; CasADi cannot rewrite a product with
an opaque symbol (with symbolic leaves it turns ``x * (1 / y)`` into
``x / y``, a different rounding). The one remaining difference: CasADi drops
``x + 0`` and ``x * 1`` for constants, which at run time are exact
operations on a number (tests/test_runtime_truth.py checks the
trajectories bit for bit).

The run-time leaves (:data:`PLANT_FIELDS`, :data:`TRUTH_FIELDS`) are the
truth's values *with* the mismatch applied (``truth.plant``): the mismatch
factors are 1 in the parametric copy. Geometry (areas, stroke), the sample
time, the sensors and the structure (an ideal or a lagged load source, the
substeps, the scheme) stay compiled in.
"""
from __future__ import annotations

import operator
from dataclasses import replace
from typing import Any, Callable

import casadi as ca
import numpy as np

from .parameters import TruthParams

#: Fields of the truth plant's ``plant`` (design x mismatch) that are run-time inputs.
PLANT_FIELDS = (
    "leakage_coefficient", "bulk_modulus", "moving_mass", "dead_volume_a", "dead_volume_b",
    "flow_coefficient", "supply_pressure", "tank_pressure", "friction_viscous",
    "friction_coulomb", "valve_natural_frequency", "valve_damping_ratio",
)
#: Fields of :class:`TruthParams` itself that are run-time inputs.
TRUTH_FIELDS = (
    "spool_travel_limit", "flow_smoothing_pressure", "air_release_pressure",
    "min_bulk_modulus_fraction", "relief_cracking_offset", "relief_flow_gain",
    "stop_stiffness", "stop_damping", "static_to_coulomb_ratio", "stribeck_velocity",
    "smoothing_velocity",
)
#: Mismatch factors: folded into the plant's values, 1 in the parametric copy.
FACTOR_FIELDS = (
    "bulk_modulus_factor", "moving_mass_factor", "friction_factor", "supply_pressure_factor",
    "valve_frequency_factor", "valve_damping_factor",
)

Environment = dict[str, float]


def environment(truth: TruthParams) -> Environment:
    """The run-time leaves of a numeric ``truth``: ``{"plant.<f>"|"truth.<f>": value}`` (SI)."""
    plant = truth.plant
    return {**{f"plant.{f}": float(getattr(plant, f)) for f in PLANT_FIELDS},
            **{f"truth.{f}": float(getattr(truth, f)) for f in TRUTH_FIELDS}}


class Registry:
    """The entries of theta of one build: a symbol and how to compute its value, each."""

    def __init__(self):
        self._symbols: list[ca.SX] = []
        self._computes: list[Callable[[Environment], float]] = []
        self.names: list[str] = []
        self._index: dict[str, int] = {}

    def add(self, name: str, compute: Callable[[Environment], float]) -> ca.SX:
        """The entry ``name`` whose value is ``compute(environment)``; its symbol.

        ``name`` is the recipe (leaves, operations, numbers): the same recipe
        gives the same entry.
        """
        if name in self._index:
            return self._symbols[self._index[name]]
        symbol = ca.SX.sym(f"theta_{len(self._symbols)}")
        self._index[name] = len(self._symbols)
        self._symbols.append(symbol)
        self._computes.append(compute)
        self.names.append(name)
        return symbol

    @property
    def size(self) -> int:
        return len(self._symbols)

    def theta(self) -> ca.SX:
        """theta as a column of the symbols so far (a Function input)."""
        return ca.vertcat(*self._symbols) if self._symbols else ca.SX(0, 1)

    def values(self, truth: TruthParams) -> np.ndarray:
        """theta of a numeric ``truth`` (:attr:`size` entries)."""
        env = environment(truth)
        return np.array([compute(env) for compute in self._computes], dtype=float)


class Parameter:
    """A number computed from the run-time leaves, that becomes a symbol in an expression.

    Python arithmetic with numbers and other parameters gives parameters
    (the value computed as Python computes it, the recipe kept); CasADi
    converts it (``__SX__``) into one entry of theta the first time it meets
    an expression.
    """

    __slots__ = ("value", "_compute", "_registry", "_name", "_symbol")

    def __init__(self, value: float, compute: Callable[[Environment], float],
                 registry: Registry, name: str):
        self.value, self._compute, self._registry, self._name = value, compute, registry, name
        self._symbol: ca.SX | None = None

    def compute(self, env: Environment) -> float:
        return self._compute(env)

    def __SX__(self) -> ca.SX:                                  # noqa: N802 (CasADi's name)
        if self._symbol is None:
            self._symbol = self._registry.add(self._name, self._compute)
        return self._symbol

    def _binary(self, other, op, reflected: bool):
        if isinstance(other, Parameter):
            a, b = (other, self) if reflected else (self, other)
            return Parameter(op(a.value, b.value),
                             lambda env: op(a.compute(env), b.compute(env)),
                             self._registry, f"({a._name} {op.__name__} {b._name})")
        if isinstance(other, (int, float)) and not isinstance(other, bool):
            number = float(other) if isinstance(other, float) else other
            compute = self._compute
            if reflected:
                return Parameter(op(number, self.value), lambda env: op(number, compute(env)),
                                 self._registry, f"({number!r} {op.__name__} {self._name})")
            return Parameter(op(self.value, number), lambda env: op(compute(env), number),
                             self._registry, f"({self._name} {op.__name__} {number!r})")
        symbol = self.__SX__()
        return op(other, symbol) if reflected else op(symbol, other)

    def __add__(self, other):
        return self._binary(other, operator.add, False)

    def __radd__(self, other):
        return self._binary(other, operator.add, True)

    def __sub__(self, other):
        return self._binary(other, operator.sub, False)

    def __rsub__(self, other):
        return self._binary(other, operator.sub, True)

    def __mul__(self, other):
        return self._binary(other, operator.mul, False)

    def __rmul__(self, other):
        return self._binary(other, operator.mul, True)

    def __truediv__(self, other):
        return self._binary(other, operator.truediv, False)

    def __rtruediv__(self, other):
        return self._binary(other, operator.truediv, True)

    def __pow__(self, other):
        return self._binary(other, operator.pow, False)

    def __neg__(self):
        compute = self._compute
        return Parameter(-self.value, lambda env: -compute(env), self._registry,
                         f"(-{self._name})")

    def __float__(self) -> float:
        return float(self.value)

    # comparisons decide structure: they use the build's value (kept fixed by CLoop)
    def __lt__(self, other):
        return self.value < float(other)

    def __le__(self, other):
        return self.value <= float(other)

    def __gt__(self, other):
        return self.value > float(other)

    def __ge__(self, other):
        return self.value >= float(other)

    def __repr__(self) -> str:
        return f"Parameter({self._name} = {self.value!r})"


def parametric_truth(truth: TruthParams, registry: Registry) -> TruthParams:
    """A copy of ``truth`` whose run-time fields are :class:`Parameter` leaves of ``registry``.

    Only for building expressions; validation and numeric uses (stiffness,
    substeps) need the numeric ``truth``.
    """
    env = environment(truth)

    def leaf(name: str) -> Parameter:
        return Parameter(env[name], lambda values: values[name], registry, name)

    # Parameter stands in for the float fields on purpose (it behaves as one)
    leaves: dict[str, Any] = {f: leaf(f"plant.{f}") for f in PLANT_FIELDS}
    design = replace(truth.design, **leaves)
    fields: dict[str, Any] = {f: leaf(f"truth.{f}") for f in TRUTH_FIELDS}
    factors: dict[str, Any] = {f: 1.0 for f in FACTOR_FIELDS}
    return replace(truth, design=design, **fields, **factors)
