"""Every generated C function against its casadi.Function, through ctypes.

Double: 10 000 random inputs over the bench's envelope plus edge cases
(sigma = 0, u at its sign change, xi at and around 0, saturation active).
Float: the same random inputs rounded to float, against a first-order
rounding-error bound derived from float epsilon (see ``rounding_condition``).
"""
from __future__ import annotations

import numpy as np
import pytest

from support.codegen import (
    Envelope,
    design_functions,
    evaluate_symbolic,
    replayed_function,
    rounding_condition,
)

N_RANDOM = 10_000
FUNCTIONS = design_functions()
FLOAT_EPS = float(np.finfo(np.float32).eps)   # 2^-23: one float ulp at 1


def _tiny_steps(value, count=2):
    """value and its `count` neighbouring doubles on each side."""
    above, below = [value], [value]
    for _ in range(count):
        above.append(np.nextafter(above[-1], np.inf))
        below.append(np.nextafter(below[-1], -np.inf))
    return sorted(set(below + above))


def _pressure_edges(params):
    """Pressures at and around tank and supply: xi = 0, just positive, just negative."""
    values = []
    for rail in (params.tank_pressure, params.supply_pressure):
        values += _tiny_steps(rail) + [rail - 1.0, rail + 1.0, rail - 1e3, rail + 1e3]
    return values


def _with_pressure_edges(inputs, function, params, rng):
    """Rows whose chamber pressures sit at the metering edges' xi = 0."""
    edges = _pressure_edges(params)
    rows = []
    for p_a in edges:
        for p_b in edges:
            row = [a[rng.integers(len(a))].copy() for a in inputs]
            for index, name in enumerate(function.name_in()):
                if name == "x":
                    row[index][2:4] = (p_a, p_b)
                elif name == "meas":
                    row[index][1:3] = (p_a, p_b)
            rows.append(row)
    return rows


def _with_sign_change(inputs, function, rng, signed_inputs):
    """Rows with an input at 0, -0, and the smallest doubles either side."""
    rows = []
    for value in (0.0, -0.0, 5e-324, -5e-324, 1e-300, -1e-300):
        for _ in range(8):
            row = [a[rng.integers(len(a))].copy() for a in inputs]
            for index, name in enumerate(function.name_in()):
                if name in signed_inputs:
                    row[index][0] = value
            rows.append(row)
    return rows


def _controller_sign_change(inputs, function, count=40):
    """Pairs of adjacent doubles of x_d between which u_unsat changes sign (bisection)."""
    meas, ref, state, gains, modes = (a[:count].copy() for a in inputs)
    u_index = function.name_out().index("u_unsat")
    mapped = function.map(count)

    def u_unsat(x_d):
        r = ref.copy()
        r[:, 0] = x_d
        return np.array(mapped(meas.T, r.T, state.T, gains.T, modes.T)[u_index]).ravel()
    # u_unsat grows with x_d (through kp); far enough out it has either sign
    low, high = np.full(count, -1e6), np.full(count, 1e6)
    assert np.all(u_unsat(low) < 0) and np.all(u_unsat(high) > 0)
    for _ in range(120):
        middle = 0.5 * (low + high)
        positive = u_unsat(middle) > 0
        high, low = np.where(positive, middle, high), np.where(positive, low, middle)
    rows = []
    for x_d in (low, high):
        r = ref.copy()
        r[:, 0] = x_d
        rows += [[meas[k], r[k], state[k], gains[k], modes[k]] for k in range(count)]
    return rows


def _edge_rows(name, function, inputs, params, rng):
    """Edge-case rows for ``name`` (list of per-input rows)."""
    names = function.name_in()
    rows = []
    if "x" in names or "meas" in names:
        rows += _with_pressure_edges(inputs, function, params, rng)
    rows += _with_sign_change(inputs, function, rng,
                              signed_inputs={"u", "v_p", "F_Ld"} & set(names) | (
                                  {"v"} if name in ("friction_model", "friction_id_step")
                                  else set()))
    if name == "linearizing_input":        # v exactly at L_f h_F: u at its sign change
        x = inputs[0][:200]
        lie_f = np.array(FUNCTIONS["lie_f_h"].map(len(x))(x.T)).ravel()
        for offset in (-1, 0, 1):
            v = lie_f.copy()
            if offset:
                v = np.nextafter(v, offset * np.inf)
            rows += [[x[k], np.array([v[k]])] for k in range(len(x))]
    if name == "hosm_observer":            # sigma = z_0 - x_p = 0
        rows += [[z.copy(), np.array([z[0]]), *rest]
                 for z, _, *rest in zip(*[a[:200] for a in inputs], strict=True)]
    if name in ("controller_step", "controller_step_paper", "controller_step_sta",
                "controller_step_sta_tuned"):
        sigma_zero = [[m, r, np.concatenate([[m[0]], s[1:]]), g, o]
                      for m, r, s, g, o in zip(*[a[:500] for a in inputs], strict=True)]
        rows += sigma_zero + _controller_sign_change(inputs, function)
    if name == "friction_id_step":         # e = x2_hat - v = 0, and v = 0
        columns = zip(*[a[:200] for a in inputs], strict=True)
        rows += [[s.copy(), np.array([s[0]]), *rest] for s, _, *rest in columns]
    return rows


def _cases(name, seed):
    function = FUNCTIONS[name]
    env = Envelope(np.random.default_rng(seed))
    inputs = env.inputs(function, N_RANDOM)
    edges = _edge_rows(name, function, inputs, env.params, np.random.default_rng(seed + 1))
    if edges:
        inputs = [np.vstack([a, np.array([np.ravel(row[i]) for row in edges])])
                  for i, a in enumerate(inputs)]
    return function, inputs


@pytest.mark.parametrize("name", sorted(FUNCTIONS))
def test_c_double_equals_casadi(name, c_libraries):
    """C (double) == casadi.Function to 1e-12 relative on >= 10 000 inputs + edge cases.

    The generated code executes CasADi's own instruction list in the same
    order with the same libm, so in practice the results are bit-identical;
    1e-12 relative (about 5000 ulp) is the documented bound, leaving room for a
    libm ``pow`` that differs by an ulp on another platform. An output that is
    exactly 0 in CasADi must be exactly 0 in C.
    """
    function, inputs = _cases(name, seed=sum(map(ord, name)))
    assert len(inputs[0]) >= N_RANDOM
    expected = evaluate_symbolic(function, inputs)
    got = c_libraries["double"].function(name).evaluate_many(*inputs)
    for output, c_value, reference in zip(function.name_out(), got, expected, strict=True):
        assert np.all(np.isfinite(reference)), f"{name}.{output}: reference not finite"
        error = np.abs(c_value - reference)
        worst = int(np.argmax(error / np.maximum(np.abs(reference), 1e-300)))
        assert np.all(error <= 1e-12 * np.abs(reference)), (
            f"{name}.{output}: C {c_value.flat[worst]!r} vs CasADi {reference.flat[worst]!r}")


@pytest.mark.parametrize("name", ["controller_step", "controller_step_paper",
                                  "controller_step_sta", "controller_step_sta_tuned"])
def test_edge_cases_are_reached(name):
    """Each controller's edge rows really contain sigma = 0, both signs of u around 0,
    saturated and unsaturated rows and xi = 0 (otherwise the cross-check would not
    cover them)."""
    function, inputs = _cases(name, seed=sum(map(ord, name)))
    outputs = dict(zip(function.name_out(), evaluate_symbolic(function, inputs), strict=True))
    u_unsat = outputs["u_unsat"].ravel()
    meas, state = inputs[0], inputs[2]
    params = Envelope(np.random.default_rng(0)).params
    assert np.sum(meas[:, 0] == state[:, 0]) >= 500                         # sigma = 0
    near_zero = np.abs(u_unsat) < 1e-12
    # both sides of the sign change (the lower side may hit u_unsat = 0 exactly)
    assert np.sum(near_zero & (u_unsat > 0)) >= 20 and np.sum(near_zero & (u_unsat <= 0)) >= 20
    # saturation active and inactive, each in a few hundred rows (the default law's
    # gains saturate most random envelope rows: 97 %, the paper's about half)
    assert np.sum(np.abs(u_unsat) > 1) >= 200 and np.sum(np.abs(u_unsat) <= 1) >= 200
    assert np.sum(meas[:, 1] == params.supply_pressure) >= 10               # xi_3 = 0 (u >= 0)
    assert np.sum(meas[:, 2] == params.tank_pressure) >= 10                 # xi_4 = 0 (u >= 0)


@pytest.mark.parametrize("name", sorted(FUNCTIONS))
def test_c_float_within_rounding_bound(name, c_libraries):
    """C (float) vs casadi.Function (double) at the same float inputs.

    Bound: first-order forward error analysis of the instruction list,
    ``|y_float - y| <= eps * C(x)`` with ``eps = 2^-23`` (one float ulp per
    rounding: IEEE + - * / and sqrtf are correctly rounded, i.e. half an ulp,
    glibc's powf is within one ulp) and ``C(x) = sum_k |dy/d delta_k|`` over
    every rounding operation and constant. Observed: at most about half the
    bound. The random envelope inputs are used (no rows at a discontinuity,
    where first-order analysis does not apply).
    """
    function = FUNCTIONS[name]
    env = Envelope(np.random.default_rng(sum(map(ord, name)) + 7))
    inputs = [a.astype(np.float32).astype(np.float64) for a in env.inputs(function, N_RANDOM)]
    expected = evaluate_symbolic(function, inputs)
    condition = evaluate_symbolic(rounding_condition(function), inputs)
    got = c_libraries["float"].function(name).evaluate_many(*inputs)
    columns = zip(function.name_out(), got, expected, condition, strict=True)
    for output, c_value, reference, c_x in columns:
        assert np.all(np.isfinite(c_x))
        error = np.abs(c_value - reference)
        ratio = error / np.maximum(FLOAT_EPS * c_x, np.finfo(float).tiny)
        worst = int(np.argmax(ratio))
        assert np.all(error <= FLOAT_EPS * c_x), (
            f"{name}.{output}: error {error.flat[worst]:.3g} > eps*C = "
            f"{FLOAT_EPS * c_x.flat[worst]:.3g}")


@pytest.mark.parametrize("name", ["controller_step", "plant_step", "controller_initial_state"])
def test_rounding_condition_replays_the_function(name):
    """The replayed instruction list at delta = 0 is the function itself, bit for
    bit, so C(x) is the condition of *this* computation; C(x) = 0 exactly where
    outputs are copies of inputs (no rounding), > 0 where they are computed."""
    function = FUNCTIONS[name]
    inputs = Envelope(np.random.default_rng(3)).inputs(function, 200)
    replayed = evaluate_symbolic(replayed_function(function), inputs)
    for a, b in zip(replayed, evaluate_symbolic(function, inputs), strict=True):
        assert np.array_equal(a, b)
    condition = evaluate_symbolic(rounding_condition(function), inputs)
    if name == "controller_step":
        assert np.all(condition[0] > 0)                 # u is computed
    if name == "controller_initial_state":              # [x_p0, 0, 0, 0, x_p0, 0]: copies
        assert np.all(condition[0] == 0)
