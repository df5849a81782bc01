"""Lie derivatives of h_F and the linearizing law (11).

* L_f h_F and L_g h_F (both flow directions) against central differences of
  h_F along f and g, the fields taken from ``plant_rhs`` (what the simulator
  integrates), not from the model's internals.
* The law (11) makes dh_F/dt = v exactly wherever L_g h_F is above its floor;
  the floor branch is checked on its own.
* Errata E-12a / E-12b: the machine's Lie derivatives equal the derived closed
  forms and differ from the printed ones. The printed formulas appear ONLY
  here, as what the machine disagrees with.
"""
from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from sympy.physics import units

from design.model import chamber_volume_a, chamber_volume_b

SEED = 1203
N_STATES = 1000


def many(function, *columns):
    """Evaluate a casadi.Function at n columns; scalars broadcast. Returns (rows, n)."""
    n = max(np.shape(c)[-1] for c in columns if np.ndim(c))
    args = [np.broadcast_to(np.asarray(c, float), (np.shape(c)[0] if np.ndim(c) == 2 else 1, n))
            for c in columns]
    return np.array(function.map(n)(*args))


def hydraulic_force_many(params, x):
    """h_F = A_k (p_A - alpha p_B) [N], (9), at the columns of x."""
    return params.piston_area * (x[2] - params.area_ratio * x[3])


def plant_fields(design, x):
    """Drift f and input fields g(+), g(-) at the columns of x, from plant_rhs."""
    drift = many(design.plant_rhs, x, 0.0, 0.0, 0.0)
    g_extend = many(design.plant_rhs, x, 1.0, 0.0, 0.0) - drift
    g_retract = drift - many(design.plant_rhs, x, -1.0, 0.0, 0.0)
    return drift, g_extend, g_retract


def central_difference(params, x, field):
    """(h_F(x + e F) - h_F(x - e F)) / 2e for each column, with e per column.

    h_F is linear in x, so the central difference has no truncation error for
    any step: the only error is round-off of h_F(x +- e F), ~1e-16 |h_F| / e.
    The step is therefore taken large, e |F_p| ~ p_s (the pressure scale).
    """
    pressure_rate = np.abs(field[2:]).max(axis=0)
    step = np.where(pressure_rate > 0, params.supply_pressure / np.maximum(pressure_rate, 1e-300),
                    1.0)
    return (hydraulic_force_many(params, x + step * field)
            - hydraulic_force_many(params, x - step * field)) / (2 * step)


def force_scale(params, field):
    """A_k (|F_3| + alpha |F_4|): magnitude of the terms summed in L_F h_F [N/s]."""
    return params.piston_area * (np.abs(field[2]) + params.area_ratio * np.abs(field[3]))


# --- Lie derivatives vs finite differences ---------------------------------------------

def test_lie_f_matches_central_difference(params, design, envelope_states):
    x = envelope_states(N_STATES, SEED)
    drift, _, _ = plant_fields(design, x)
    lie_f = many(design.lie_f_h, x)[0]
    fd = central_difference(params, x, drift)
    # Round-off only (see central_difference): ~1e-15 of the term scale; 1e-12 = margin.
    assert np.all(np.abs(fd - lie_f) <= 1e-12 * force_scale(params, drift))
    assert np.abs(lie_f).max() > 0                      # not a trivially zero field


@pytest.mark.parametrize("u_sign", [1.0, -1.0], ids=["extend", "retract"])
def test_lie_g_matches_central_difference(params, design, envelope_states, u_sign):
    x = envelope_states(N_STATES, SEED + 1)
    drift, g_extend, g_retract = plant_fields(design, x)
    g = g_extend if u_sign > 0 else g_retract
    # Any u of the same sign selects the branch; |u| does not matter.
    lie_g = many(design.lie_g_h, x, 0.5 * u_sign)[0]
    fd = central_difference(params, x, g)
    # g is isolated as rhs(u) - rhs(0): its round-off is ~1e-16 of |f|, so the
    # drift's term scale enters the bound as well.
    bound = 1e-12 * (force_scale(params, g) + force_scale(params, drift))
    assert np.all(np.abs(fd - lie_g) <= bound)
    assert np.all(lie_g >= 0)                           # both branches are non-negative


def test_lie_g_branch_follows_sign_of_u(params, design, envelope_states):
    # u >= 0 is the extend branch (5)/(6), including u = 0 itself.
    x = envelope_states(200, SEED + 2)
    extend = many(design.lie_g_h, x, 1.0)[0]
    retract = many(design.lie_g_h, x, -1.0)[0]
    assert not np.allclose(extend, retract)
    np.testing.assert_array_equal(many(design.lie_g_h, x, 0.0)[0], extend)
    np.testing.assert_array_equal(many(design.lie_g_h, x, 1e-300)[0], extend)
    np.testing.assert_array_equal(many(design.lie_g_h, x, -1e-300)[0], retract)


# --- exact linearization -----------------------------------------------------------------

def _demands(params, n, seed):
    # Force rates the inner loop asks for: k_0 times forces up to A_k p_s.
    limit = params.force_gain * params.max_piston_force
    return np.random.default_rng(seed).uniform(-limit, limit, n)


def test_law_makes_force_rate_equal_v(params, design, envelope_states):
    x = envelope_states(N_STATES, SEED + 3)
    v = _demands(params, N_STATES, SEED + 3)
    u = many(design.linearizing_input, x, v[None, :])[0]
    lie_f = many(design.lie_f_h, x)[0]
    lie_g = many(design.lie_g_h, x, u[None, :])[0]
    above_floor = lie_g > design.lie.lie_g_floor
    assert above_floor.mean() > 0.8                     # the test covers most of the envelope
    # The law's branch is the branch of sign(u): sign(u) = sign(v - L_f h_F).
    np.testing.assert_array_equal(np.sign(u), np.sign(v - lie_f))
    scale = np.maximum(np.abs(v), np.abs(lie_f))
    # (11): one subtraction, one division, one product -> a few ulps of the scale.
    residual = lie_f + lie_g * u - v
    assert np.all(np.abs(residual[above_floor]) <= 1e-9 * scale[above_floor])
    # Same through the plant the simulator integrates: dh_F/dt = A_k (dp_A - alpha dp_B).
    dx = many(design.plant_rhs, x, u[None, :], 0.0, 0.0)
    force_rate = params.piston_area * (dx[2] - params.area_ratio * dx[3])
    assert np.all(np.abs(force_rate - v)[above_floor] <= 1e-9 * scale[above_floor])


def test_law_gives_zero_input_for_zero_demand(design, envelope_states):
    x = envelope_states(50, SEED + 4)
    lie_f = many(design.lie_f_h, x)[0]
    assert np.all(many(design.linearizing_input, x, lie_f[None, :])[0] == 0.0)


@pytest.mark.parametrize("direction", ["extend", "retract"])
def test_law_floor_branch(params, design, envelope_states, direction):
    # Both metering edges nearly without pressure drop in the chosen direction:
    # extend with p_A at/above supply and p_B near tank, retract the reverse.
    n = 400
    rng = np.random.default_rng(SEED + 5)
    x = envelope_states(n, SEED + 5)
    high = rng.uniform(params.supply_pressure, params.pressure_sensor_max, n)
    low = params.tank_pressure + rng.uniform(0.0, params.min_valve_pressure_drop, n)
    x[2], x[3] = (high, low) if direction == "extend" else (low, high)
    lie_f = many(design.lie_f_h, x)[0]
    push = np.abs(_demands(params, n, SEED + 6))
    v = lie_f + (push if direction == "extend" else -push)
    u = many(design.linearizing_input, x, v[None, :])[0]
    lie_g = many(design.lie_g_h, x, u[None, :])[0]
    floored = lie_g < design.lie.lie_g_floor
    assert floored.mean() > 0.3                          # the branch is really exercised
    floor = design.lie.lie_g_floor
    # Below the floor the law divides by the floor instead of L_g h_F.
    np.testing.assert_allclose(u[floored], (v - lie_f)[floored] / floor, rtol=1e-14)
    # ... so it still pushes the right way, but never harder than asked for.
    achieved = lie_g * u
    demand = v - lie_f
    assert np.all(np.sign(achieved[floored]) * np.sign(demand[floored]) >= 0)
    assert np.all(np.abs(achieved[floored]) < np.abs(demand[floored]))


def test_floor_is_a_chamber_term_at_smallest_kappa(params, design):
    # Documented definition of the floor: A_k c_v kappa_A(stroke) sqrt(dp_min).
    kappa_a_min = params.bulk_modulus / float(chamber_volume_a(params, params.stroke))
    expected = (params.piston_area * params.flow_coefficient * kappa_a_min
                * np.sqrt(params.min_valve_pressure_drop))
    assert design.lie.lie_g_floor == pytest.approx(expected, rel=1e-15)


# --- errata (12a), (12b): machine vs derived vs printed ----------------------------------

def _kappas(params, x_p):
    return (params.bulk_modulus / np.array(chamber_volume_a(params, x_p), float),
            params.bulk_modulus / np.array(chamber_volume_b(params, x_p), float))


def derived_lie_f(params, x):
    """Derived (12a): -A_k [A_k x2 (kA + a^2 kB) + K_li (x3 - x4)(kA + a kB)]."""
    a, k = params.area_ratio, params.leakage_coefficient
    kappa_a, kappa_b = _kappas(params, x[0])
    return -params.piston_area * (params.piston_area * x[1] * (kappa_a + a**2 * kappa_b)
                                  + k * (x[2] - x[3]) * (kappa_a + a * kappa_b))


def printed_lie_f(params, x):
    """(12a) as printed: A_k (K_li (x3 - x4) - A_k x2)(kA + a^2 kB). Wrong."""
    a, k = params.area_ratio, params.leakage_coefficient
    kappa_a, kappa_b = _kappas(params, x[0])
    return (params.piston_area * (k * (x[2] - x[3]) - params.piston_area * x[1])
            * (kappa_a + a**2 * kappa_b))


def test_erratum_12a_lie_f_closed_form(params, design, envelope_states):
    x = envelope_states(N_STATES, SEED + 7)
    machine = many(design.lie_f_h, x)[0]
    derived = derived_lie_f(params, x)
    kappa_a, kappa_b = _kappas(params, x[0])
    scale = params.piston_area**2 * np.abs(x[1]) * (kappa_a + kappa_b)
    # Same sum in two orders: a few ulps of the velocity term.
    assert np.all(np.abs(machine - derived) <= 1e-12 * scale)


def test_erratum_12a_leakage_term_sign_and_factor(params, design, envelope_states):
    # At rest only the leakage term is left, so it can be compared on its own.
    x = envelope_states(N_STATES, SEED + 8)
    x[1] = 0.0
    x = x[:, np.abs(x[2] - x[3]) > 1e5]                # at least 1 bar across the piston
    machine = many(design.lie_f_h, x)[0]
    # Products and one sum of positive terms: a few ulps.
    np.testing.assert_allclose(machine, derived_lie_f(params, x), rtol=1e-12)
    printed = printed_lie_f(params, x)
    # The printed leakage term has the opposite sign (and the factor a^2 for a).
    assert np.all(np.sign(printed) == -np.sign(machine))


def derived_lie_g(params, x, extend):
    """Derived (12b): A_k c_v (kA sqrt(xi3) + a kB sqrt(xi4))."""
    kappa_a, kappa_b = _kappas(params, x[0])
    xi_3, xi_4 = _drops(params, x, extend)
    return params.piston_area * params.flow_coefficient * (
        kappa_a * np.sqrt(xi_3) + params.area_ratio * kappa_b * np.sqrt(xi_4))


def printed_lie_g(params, x, extend):
    """(12b) as printed: A_k c_v (kA sqrt(xi3) + a A_k kB sqrt(xi4)). Wrong."""
    kappa_a, kappa_b = _kappas(params, x[0])
    xi_3, xi_4 = _drops(params, x, extend)
    return params.piston_area * params.flow_coefficient * (
        kappa_a * np.sqrt(xi_3) + params.area_ratio * params.piston_area * kappa_b * np.sqrt(xi_4))


def _drops(params, x, extend):
    p_s, p_t = params.supply_pressure, params.tank_pressure
    if extend:
        return np.maximum(p_s - x[2], 0), np.maximum(x[3] - p_t, 0)
    return np.maximum(x[2] - p_t, 0), np.maximum(p_s - x[3], 0)


@pytest.mark.parametrize("extend", [True, False], ids=["extend", "retract"])
def test_erratum_12b_lie_g_closed_form(params, design, envelope_states, extend):
    x = envelope_states(N_STATES, SEED + 9)
    machine = many(design.lie_g_h, x, 1.0 if extend else -1.0)[0]
    derived = derived_lie_g(params, x, extend)
    # Sum of two positive terms in two orders: a few ulps.
    np.testing.assert_allclose(machine, derived, rtol=1e-12, atol=0)
    printed = printed_lie_g(params, x, extend)
    kappa_a, kappa_b = _kappas(params, x[0])
    xi_3, xi_4 = _drops(params, x, extend)
    b_matters = params.area_ratio * kappa_b * np.sqrt(xi_4) > 0.1 * kappa_a * np.sqrt(xi_3)
    assert b_matters.mean() > 0.3
    # The printed extra A_k (~1e-4) all but deletes chamber B's term.
    assert np.all(np.abs(printed - machine)[b_matters] > 0.09 * machine[b_matters])


def test_erratum_12b_printed_term_has_wrong_unit():
    m, s, N, Pa, kg = units.meter, units.second, units.newton, units.pascal, units.kilogram
    A_k, c_v, kappa, xi = m**2, m**4 / (s * sp.sqrt(N)), Pa / m**3, Pa

    def unit_ratio(expr):
        return sp.simplify(units.convert_to(expr / (N / s), [kg, m, s]))

    assert unit_ratio(A_k * c_v * kappa * sp.sqrt(xi)) == 1            # L_g h_F in N/s
    assert unit_ratio(A_k * c_v * A_k * kappa * sp.sqrt(xi)) == m**2   # printed 2nd term


def test_linear_filter_loop_is_stable_with_the_stiffness_residual_kept():
    """The "+36.8 +- 123.6j" of the docs came from dropping K_h (v - v_hat)."""
    from design import load_params
    from design.analysis.linear_filter_loop import poles

    params = load_params()                  # the paper's gains: k0 125, k_p 1.1054e4, k_v 175
    dropped = poles(params, None)
    unstable = dropped[dropped.real > 0]
    np.testing.assert_allclose(sorted(unstable.imag), [-123.6, 123.6], atol=0.05)
    np.testing.assert_allclose(unstable.real, 36.8, atol=0.05)
    for x_p in np.linspace(0.02, params.stroke - 0.02, 12):   # every position of the stroke
        assert poles(params, x_p).real.max() < 0
    at_100mm = poles(params, 0.1)
    fast = at_100mm[np.argmax(np.abs(at_100mm.imag))]
    slow = at_100mm[np.argmin(np.abs(at_100mm))]
    assert abs(fast.real + 77.5) < 0.5 and abs(abs(fast.imag) - 1032) < 1    # oil column
    assert 1.2 < abs(slow) / (2 * np.pi) < 1.6                # the 1.2-1.6 Hz slow mode
    assert 0.15 < -slow.real / abs(slow) < 0.25               # lightly damped
