"""Shared helpers of the code-generation tests: input envelopes, rounding bounds.

The committed libraries themselves are the session fixture ``c_libraries`` of
``tests/conftest.py``.
"""
from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np

from cbuild.binding import GeneratedLibrary
from codegen.project import default_out_dir, project_functions
from design import build_design, load_params
from design.controller import default_gains

PRECISIONS = ("double", "float")


def object_dir(library: GeneratedLibrary) -> Path:
    """Folder holding the library's objects and ``.su`` files."""
    return library.path.parent


def design_functions() -> dict[str, ca.Function]:
    """The casadi.Functions the project generates, by (unprefixed) name."""
    return {f.name(): f for f in project_functions(build_design(load_params()))}


# ---------------------------------------------------------------- envelopes
class Envelope:
    """Random inputs over the physical envelope of the paper's bench (SI).

    Every bound is derived from the parameter file: strokes, pressures between
    tank and supply, the largest velocity the valve can give
    (c_v sqrt(p_s - p_t) / A_k), the largest piston force A_k p_s, gains
    within a factor of 10 around their defaults.
    """

    def __init__(self, rng: np.random.Generator):
        p = self.params = load_params()
        self.rng = rng
        self.v_max = (p.flow_coefficient * np.sqrt(p.supply_pressure - p.tank_pressure)
                      / p.piston_area)
        self.f_max = p.max_piston_force
        self.a_max = self.f_max / p.moving_mass
        self.gains = default_gains(p)

    def uniform(self, low, high, n):
        return self.rng.uniform(low, high, n)

    def log_scaled(self, nominal, n, decades=1.0):
        return nominal * 10.0 ** self.rng.uniform(-decades, decades, n)

    def pressure(self, n):
        p = self.params
        return self.uniform(p.tank_pressure, p.supply_pressure, n)

    def position(self, n):
        return self.uniform(0.0, self.params.stroke, n)

    def scalar(self, name: str, n: int) -> np.ndarray:
        """Samples of a scalar input called ``name``."""
        p = self.params
        rules = {
            "x_p": lambda: self.position(n), "x_d": lambda: self.position(n),
            "p_A": lambda: self.pressure(n), "p_B": lambda: self.pressure(n),
            "x_prev": lambda: self.position(n), "x_p0": lambda: self.position(n),
            "v_p": lambda: self.uniform(-self.v_max, self.v_max, n),
            "dx_d": lambda: self.uniform(-self.v_max, self.v_max, n),
            "v_prev": lambda: self.uniform(-self.v_max, self.v_max, n),
            "ddx_d": lambda: self.uniform(-self.a_max, self.a_max, n),
            "u": lambda: self.uniform(-1.0, 1.0, n),
            "F_ext": lambda: self.uniform(-self.f_max, self.f_max, n),
            "F_r": lambda: self.uniform(-self.f_max, self.f_max, n),
            "F_L": lambda: self.uniform(-self.f_max, self.f_max, n),
            "F_Ld": lambda: self.uniform(-self.f_max, self.f_max, n),
            "v": lambda: self.uniform(-2 * p.force_gain * self.f_max,
                                      2 * p.force_gain * self.f_max, n),
            "k0": lambda: self.log_scaled(p.force_gain, n),
            "kp": lambda: self.log_scaled(p.position_gain, n),
            "kv": lambda: self.log_scaled(p.velocity_gain, n),
            "nu": lambda: self.log_scaled(p.friction_viscous, n),
            "F_c0": lambda: self.log_scaled(p.friction_coulomb, n),
        }
        if name not in rules:
            raise KeyError(f"no envelope for input {name!r}: add one to tests/support.codegen.py")
        return rules[name]()

    def vector(self, name: str, size: int, n: int) -> np.ndarray:
        """Samples (n, size) of a vector input called ``name``."""
        columns = {
            # the design plant's state; behind the valve (size 6) also the spool's
            # position [-1, 1] and velocity (up to omega_v: a full stroke in 1/omega_v)
            "x": lambda: [self.position(n), self.scalar("v_p", n), self.pressure(n),
                          self.pressure(n)] + ([] if size == 4 else [
                self.uniform(-1.0, 1.0, n),
                self.uniform(-1.0, 1.0, n) * self.params.valve_natural_frequency]),
            "z": lambda: self.observer_state(n),
            "mu": lambda: [self.log_scaled(g, n, 2.0) for g in self.gains[5:9]],
            "meas": lambda: [self.position(n), self.pressure(n), self.pressure(n)],
            "ref": lambda: [self.position(n), self.scalar("dx_d", n), self.scalar("ddx_d", n)],
            "state": lambda: [*self.observer_state(n), self.position(n), self.scalar("v_prev", n)],
            "gains": lambda: [self.log_scaled(g, n, 2.0 if i >= 5 else 1.0)
                              for i, g in enumerate(self.gains)],
            "modes": lambda: [self.rng.integers(0, 2, n).astype(float) for _ in range(size)],
        }
        if name not in columns:
            raise KeyError(f"no envelope for input {name!r}: add one to tests/support.codegen.py")
        result = np.column_stack(columns[name]())
        assert result.shape == (n, size), (name, result.shape, size)
        return result

    def observer_state(self, n):
        return [self.position(n), self.scalar("v_p", n),
                self.uniform(-self.a_max, self.a_max, n),
                self.uniform(-1e3 * self.a_max, 1e3 * self.a_max, n)]

    def friction_id_input(self, name: str, n: int):
        """Inputs of ``friction_id_step``, whose names mean other things elsewhere."""
        p = self.params
        if name == "state":
            return np.column_stack([self.scalar("v_p", n),
                                    self.uniform(0.0, 10 * p.friction_viscous, n),
                                    self.uniform(0.0, 10 * p.friction_coulomb, n)])
        if name == "v":                                   # a velocity here [m/s]
            return self.scalar("v_p", n)[:, None]
        if name == "gains":
            from design.friction_id import friction_id_gains
            # nominal: identification motion ~0.1 m/s, velocity error ~1 mm/s
            nominal = friction_id_gains(p, 0.1, 1e-3)
            return np.column_stack([self.log_scaled(g, n) for g in nominal])
        return None

    def inputs(self, function: ca.Function, n: int) -> list[np.ndarray]:
        """Random inputs (one (n, numel) array per input) for ``function``."""
        arrays = []
        for i, name in enumerate(function.name_in()):
            size = function.numel_in(i)
            special = (self.friction_id_input(name, n) if function.name() == "friction_id_step"
                       else None)
            if special is not None:
                arrays.append(special)
            else:
                arrays.append(self.scalar(name, n)[:, None] if size == 1
                              else self.vector(name, size, n))
            assert arrays[-1].shape == (n, size), (function.name(), name, arrays[-1].shape)
        return arrays


def evaluate_symbolic(function: ca.Function, inputs: list[np.ndarray]) -> list[np.ndarray]:
    """``function`` on N inputs at once (CasADi's map), outputs (N, numel) each."""
    count = len(inputs[0])
    mapped = function.map(count)
    outputs = mapped(*[ca.DM(a.T) for a in inputs])
    outputs = outputs if isinstance(outputs, tuple) else (outputs,)
    return [np.array(o).T.reshape(count, -1) for o in outputs]


def committed_dir(precision: str) -> Path:
    return default_out_dir(precision)


# --------------------------------------------------- float rounding bound
#: Operations whose float result is exact (no rounding): sign changes,
#: comparisons, selections, min/max, absolute value.
EXACT_OPERATIONS = {getattr(ca, name) for name in (
    "OP_ASSIGN", "OP_NEG", "OP_FABS", "OP_SIGN", "OP_LT", "OP_LE", "OP_EQ", "OP_NE", "OP_NOT",
    "OP_AND", "OP_OR", "OP_IF_ELSE_ZERO", "OP_FMIN", "OP_FMAX", "OP_COPYSIGN", "OP_FLOOR",
    "OP_CEIL", "OP_TWICE")}


def _replay(function: ca.Function):
    """The instruction list of ``function`` rebuilt with a relative perturbation
    ``(1 + delta_k)`` on every rounding operation and constant.

    Returns (inputs, outputs, delta).
    """
    if not function.is_a("SXFunction"):
        raise TypeError(f"{function.name()} is not an SX function")
    inputs = function.sx_in()
    work: dict[int, ca.SX] = {}
    outputs = [ca.SX.zeros(function.sparsity_out(i)) for i in range(function.n_out())]
    deltas = []
    for k in range(function.n_instructions()):
        op, arg, res = (function.instruction_id(k), function.instruction_input(k),
                        function.instruction_output(k))
        if op == ca.OP_INPUT:
            work[res[0]] = inputs[arg[0]].nz[arg[1]]
            continue
        if op == ca.OP_OUTPUT:
            outputs[res[0]].nz[res[1]] = work[arg[0]]
            continue
        if op == ca.OP_CONST:
            value = ca.SX(function.instruction_constant(k))
        else:
            operands = [work[i] for i in arg]
            if op == ca.OP_SQRT:
                # sqrt of an exact zero (a clamped xi) has no rounding to amplify;
                # without the guard its infinite slope times 0 gives NaN.
                value = ca.if_else(operands[0] > 0, ca.sqrt(operands[0]), 0)
            elif len(operands) == 1:
                value = ca.SX.unary(op, operands[0])
            else:
                value = ca.SX.binary(op, operands[0], operands[1])
        if op not in EXACT_OPERATIONS:
            delta = ca.SX.sym(f"delta_{k}")
            deltas.append(delta)
            value = value * (1 + delta)
        work[res[0]] = value
    return inputs, outputs, ca.vertcat(*deltas)


def replayed_function(function: ca.Function) -> ca.Function:
    """The replay at delta = 0: must equal ``function`` (checked by a test)."""
    inputs, outputs, delta = _replay(function)
    zero = ca.DM.zeros(delta.shape)
    return ca.Function(function.name() + "_replayed", inputs,
                       [ca.substitute(o, delta, zero) for o in outputs],
                       function.name_in(), function.name_out())


def rounding_condition(function: ca.Function) -> ca.Function:
    """``C(x)`` per output element: sum_k |d y / d delta_k| at delta = 0.

    First-order forward error analysis of the function's own instruction list
    (the list the C code is generated from): every rounding operation and
    every constant k is replayed as ``t_k (1 + delta_k)``. If each relative
    rounding error is at most eps, the computed output differs from the exact
    one by at most ``eps * C(x)`` to first order in eps.
    """
    inputs, outputs, delta = _replay(function)
    zero = ca.DM.zeros(delta.shape)
    condition = [ca.sum2(ca.fabs(ca.substitute(ca.jacobian(ca.vec(o), delta), delta, zero)))
                 for o in outputs]
    return ca.Function(f"{function.name()}_rounding_condition", inputs, condition,
                       function.name_in(), function.name_out())
