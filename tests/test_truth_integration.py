"""The truth plant's integration pieces: Butcher's 6th-order method and the
working region's right-hand side (sim/plant/integration.py, equations.py)."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from sim.plant import N_TRUTH, load_truth_params
from sim.plant.equations import amplified_rhs_expr
from sim.plant.integration import COARSE_A, COARSE_B, COARSE_C


def test_butchers_coefficients_meet_the_order_conditions_they_can_be_checked_by():
    """Row sums give the nodes; the quadrature conditions sum b c^(k-1) = 1/k
    hold to k = 6 and fail at 7 (order 6, not 7); and the simplifying condition
    sum_j a_ij c_j = c_i^2 / 2 holds for the stages 2..7 it applies to."""
    b, c = np.array(COARSE_B), np.array(COARSE_C)
    a = np.zeros((7, 7))
    for i, row in enumerate(COARSE_A):
        a[i, :len(row)] = row
    np.testing.assert_allclose(a.sum(axis=1), c, atol=1e-15)
    for k in range(1, 7):
        assert np.dot(b, c ** (k - 1)) == pytest.approx(1 / k, abs=1e-15)
    assert np.dot(b, c ** 6) != pytest.approx(1 / 7, abs=1e-6)
    np.testing.assert_allclose((a @ c)[2:], c[2:] ** 2 / 2, atol=1e-15)


def _butcher_solve(f, y0, t_end, steps):
    h, y, t = t_end / steps, np.asarray(y0, dtype=float), 0.0
    a = [np.array(row) for row in COARSE_A]
    for _ in range(steps):
        k = []
        for i in range(7):
            stage = y + h * sum(a[i][j] * k[j] for j in range(i))
            k.append(f(t + COARSE_C[i] * h, stage))
        y = y + h * sum(bi * ki for bi, ki in zip(COARSE_B, k, strict=True))
        t += h
    return y


def test_the_method_converges_with_order_6_on_a_nonlinear_problem():
    """A damped nonlinear oscillator with a forcing term: halving the step
    divides the error by about 2^6 = 64 (between 48 and 80: the asymptote is
    approached from either side)."""
    def f(t, y):
        return np.array([y[1], -y[0] - 0.3 * y[1] * abs(y[1]) + 0.5 * np.sin(2 * t)])

    exact = _butcher_solve(f, [1.0, 0.0], 2.0, 4096)
    errors = [np.abs(_butcher_solve(f, [1.0, 0.0], 2.0, n) - exact).max() for n in (16, 32, 64)]
    for coarse, fine in zip(errors, errors[1:], strict=False):
        assert 48 < coarse / fine < 80, errors


def test_the_region_rhs_is_the_full_rhs_inside_the_region_at_fewer_operations(params):
    """Inside the working region (piston between the stops, both pressures
    between air release and relief cracking) the end-stop force and relief
    flows are exact zeros and the cavitation factor is 1: the region's
    right-hand side gives the same doubles, 200 random states (seeded), with
    at most 72 % of the full one's instructions (measured 115 / 167 = 69 %:
    the relief, stop and guard terms it drops)."""
    truth = load_truth_params(design=params)
    x, u, f = ca.SX.sym("x", N_TRUTH), ca.SX.sym("u"), ca.SX.sym("f")
    full = ca.Function("full", [x, u, f], [amplified_rhs_expr(truth, x, u, f)])
    region = ca.Function("region", [x, u, f], [amplified_rhs_expr(truth, x, u, f, region=True)])
    assert region.n_instructions() <= 0.72 * full.n_instructions()
    rng = np.random.default_rng(7)
    plant = truth.plant
    for _ in range(200):
        state = [rng.uniform(0.01, 0.99) * plant.stroke, rng.uniform(-0.3, 0.3),
                 rng.uniform(truth.air_release_pressure, truth.relief_cracking_pressure),
                 rng.uniform(truth.air_release_pressure, truth.relief_cracking_pressure),
                 rng.uniform(-1.0, 1.0), rng.uniform(-50.0, 50.0), rng.uniform(-500.0, 500.0)]
        command, load = rng.uniform(-1.0, 1.0), rng.uniform(-500.0, 500.0)
        assert np.array_equal(np.asarray(region(state, command, load)),
                              np.asarray(full(state, command, load)))
