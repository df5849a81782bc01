"""Model-based HOSM observer (34)-(39) on the design model: accuracy, gains, errata.

The main run: the loaded cylinder extends smoothly 0.1 -> 0.4 m in 3 s (no
velocity reversal, so the friction model's sign is never in doubt) in the
closed loop of Fig. 5 ("proposed"), with the designed observer gains, under a
load 500 + 300 sin(2 pi t) N faded in over 0.5 s -- peak 800 N, below the
1.2 kN the piston can push at 60 bar. Printed variants of (35), (38), (39)
are replayed open-loop on the recorded measurements of that run.
"""
from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

from design import controller as controller_module
from design.analysis.design_loop import simulate_closed_loop
from design.controller import VARIANT_MODES, controller_step_function, initial_state, paper_gains
from design.differentiator import (
    differentiator_rhs_expr,
    differentiator_step_expr,
    levant_gains,
    paper_preset_gains,
    signed_power,
)
from design.friction import friction_force
from design.hosm_observer import (
    default_observer_gains,
    hosm_observer_function,
    load_amplitude_bound,
    load_lipschitz_bound,
)

MOVE = (0.1, 0.4, 3.0)                 # start [m], end [m], duration [s]
LOAD_MEAN, LOAD_AMPLITUDE, LOAD_FREQUENCY = 500.0, 300.0, 1.0   # [N], [N], [Hz]
LOAD_FADE = 0.5                        # [s]
CONVERGED = 0.8                        # [s]: observer and load fade-in settled
MIN_REFERENCE_SPEED = 0.05             # [m/s]: evaluation window, well away from v = 0
# Band constant of (33) as in tests/test_differentiator.py: |sigma_i| <= 20 L tau^(n+1-i)
BAND = 20.0


def quintic(time, duration):
    """Rest-to-rest 0 -> 1 profile and its two derivatives."""
    s = np.clip(time / duration, 0.0, 1.0)
    return (10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5,
            (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4) / duration,
            (60 * s - 180 * s ** 2 + 120 * s ** 3) / duration ** 2)


def at_rest(params, position):
    """Plant state at rest at ``position`` with the chambers at half supply, force-free."""
    p_b = 0.5 * params.supply_pressure
    return [position, 0.0, params.area_ratio * p_b, p_b]


def extension_reference(time):
    start, end, duration = MOVE
    value, rate, accel = quintic(time, duration)
    return np.stack([start + (end - start) * value, (end - start) * rate,
                     (end - start) * accel], axis=1)


def sine_load(time):
    fade = quintic(time, LOAD_FADE)[0]
    return fade * (LOAD_MEAN + LOAD_AMPLITUDE * np.sin(2 * np.pi * LOAD_FREQUENCY * time))


@pytest.fixture(scope="module")
def loaded_run(design):
    p = design.params
    time = np.arange(int(round(MOVE[2] / p.sample_time))) * p.sample_time
    reference, load = extension_reference(time), sine_load(time)
    states, log = simulate_closed_loop(design, at_rest(p, MOVE[0]), initial_state(p, MOVE[0]),
                                       reference, load, paper_gains(p),
                                       VARIANT_MODES["proposed"])
    plant = states[:-1, :4]
    window = (time >= CONVERGED) & (reference[:, 1] >= MIN_REFERENCE_SPEED)
    force = p.piston_area * (plant[:, 2] - p.area_ratio * plant[:, 3])
    return dict(time=time, reference=reference, load=load, plant=plant, log=log,
                window=window, force=force)


def replay(params, run, update, mu):
    """Run an observer update ``update(z, x_p, a_known, mu)`` open-loop on the run's data.

    The friction compensation inside is the model at the observer's own z_1,
    as in the controller. Returns z at t_0 .. t_(N-1) (estimates of step k).
    """
    z, x_p, f_l = ca.SX.sym("z", 4), ca.SX.sym("x_p"), ca.SX.sym("F_L")
    known = (f_l - friction_force(z[1], params.friction_viscous, params.friction_coulomb)
             ) / params.moving_mass
    step = ca.Function("replay", [z, x_p, f_l], [update(z, x_p, known, mu)])
    n = run["time"].size
    z0 = [run["plant"][0, 0], 0, 0, 0]
    states = np.array(step.mapaccum(n)(z0, run["plant"][None, :, 0], run["force"][None, :]))
    return np.vstack([z0, states.T[:-1]])


def derived_update(params):
    return lambda z, x_p, a, mu: differentiator_step_expr(z, x_p, params.sample_time, mu,
                                                          known_input=[0, a, 0])


# --- gains from the bench ------------------------------------------------------------

def test_lipschitz_constant_from_the_bench_limits(params):
    push = params.piston_area * (params.supply_pressure - params.area_ratio * params.tank_pressure)
    pull = params.piston_area * (params.area_ratio * params.supply_pressure - params.tank_pressure)
    amplitude = load_amplitude_bound(params)
    # the bench's value of the file's key is the half-range of balanceable loads, to the last
    # bit (the L, and so the generated C, derived before the key existed)
    assert amplitude == 0.5 * (push + pull)
    assert amplitude == params.observer_load_amplitude
    assert amplitude < params.load_cell_capacity
    lipschitz = load_lipschitz_bound(params)
    # a full-amplitude sine at the load bandwidth reaches the bound exactly (Bernstein is tight)
    omega = params.observer_load_bandwidth
    assert lipschitz == pytest.approx(amplitude * omega ** 2 / params.moving_mass, rel=1e-12)
    np.testing.assert_allclose(default_observer_gains(params), levant_gains(3, lipschitz))
    np.testing.assert_allclose(paper_gains(params)[5:], default_observer_gains(params))


def test_the_test_load_varies_within_the_stated_lipschitz_constant(params, loaded_run):
    tau = params.sample_time
    second_derivative = np.gradient(np.gradient(loaded_run["load"], tau), tau)
    # the observer's assumption (37) holds for the test load, with margin
    assert np.abs(second_derivative).max() / params.moving_mass < 0.5 * load_lipschitz_bound(params)


# --- accuracy on the design model -----------------------------------------------------

def test_force_estimate_within_2_percent_of_the_load_peak(params, loaded_run):
    w = loaded_run["window"]
    assert w.sum() > 1000                                  # over 1 s of evidence
    assert loaded_run["plant"][w, 1].min() > 0             # no reversal in the window
    error = loaded_run["log"][w, 1] - loaded_run["load"][w]
    peak = np.abs(loaded_run["load"]).max()
    # 2 %: the load estimate is promised within 2 % of the load on the design model (measured 0.9 %)
    assert np.abs(error).max() < 0.02 * peak, np.abs(error).max() / peak


def test_velocity_estimate_within_the_sampled_accuracy_bound(params, loaded_run):
    w = loaded_run["window"]
    error = loaded_run["log"][w, 0] - loaded_run["plant"][w, 1]
    # stated bound: (33) for z_1, BAND L tau^3 = 32 mm/s for the default L
    # (measured 13 mm/s; the relative error is below 10 % of the ~0.15 m/s speed)
    bound = BAND * load_lipschitz_bound(params) * params.sample_time ** 3
    assert np.abs(error).max() < bound


def test_load_compensation_improves_tracking(design, loaded_run):
    # The same run without the load estimate in the control law: the observer
    # estimate is what makes the loop stiff against the load.
    p = design.params
    states, _ = simulate_closed_loop(design, at_rest(p, MOVE[0]), initial_state(p, MOVE[0]),
                                     loaded_run["reference"], loaded_run["load"],
                                     paper_gains(p), VARIANT_MODES["no-compensation"])
    w = loaded_run["window"]
    with_estimate = np.abs(loaded_run["plant"][w, 0] - loaded_run["reference"][w, 0]).max()
    without = np.abs(states[:-1][w, 0] - loaded_run["reference"][w, 0]).max()
    # factor 5: measured 2.3 mm against 72 mm
    assert with_estimate < without / 5, (with_estimate, without)


# --- the paper's preset in SI ---------------------------------------------------------

def _preset_run(design, load_ramp_time):
    """Sinusoidal reference 0.1 + 0.02 sin(2 pi t), load ramped to 300 N; preset gains."""
    p = design.params
    time = np.arange(int(round(10.0 / p.sample_time))) * p.sample_time
    w = 2 * np.pi
    reference = np.stack([0.1 + 0.02 * np.sin(w * time), 0.02 * w * np.cos(w * time),
                          -0.02 * w * w * np.sin(w * time)], axis=1)
    load = 300.0 * quintic(time, load_ramp_time)[0]
    with np.errstate(all="ignore"):
        states, log = simulate_closed_loop(design, at_rest(p, 0.1), initial_state(p, 0.1),
                                           reference, load,
                                           paper_gains(p, paper_preset_gains(p)),
                                           VARIANT_MODES["proposed"])
    return time, reference, load, states[:-1], log


def test_paper_preset_diverges_with_a_load_of_a_few_hundred_newton(design):
    # mu_3 = 200 is Levant's 1.1 L with L = 182 m/s^4, i.e. |F_ext''| <= 110 N/s^2.
    # A load ramped to 300 N in 1 s (peak F'' = 1.7e3 N/s^2) breaks it: the
    # velocity estimate is lost and the loop, which feeds it back, runs away.
    time, reference, _, plant, _ = _preset_run(design, 1.0)
    error = plant[:, 0] - reference[:, 0]
    with np.errstate(invalid="ignore"):
        lost = ~np.isfinite(error) | (np.abs(error) > 0.1)    # 0.1 m: beyond any tracking
    assert lost.any()


def test_paper_preset_converges_only_for_slow_loads(design):
    # The same 300 N ramped in 5 s (peak F''/m_k = 115 m/s^4 < 182): the preset
    # converges -- the condition under which it works on this plant in SI.
    time, reference, load, plant, log = _preset_run(design, 5.0)
    late = time > 8.0
    assert np.all(np.isfinite(plant))
    # 10 %: converged (measured 2 %), bounded tracking (measured 31 mm at the
    # reversals, where the slow observer recovers late from the Coulomb jumps)
    assert np.abs(log[late, 1] - load[late]).max() < 0.1 * load.max()
    assert np.abs(plant[late, 0] - reference[late, 0]).max() < 0.05


# --- errata --------------------------------------------------------------------------

def test_erratum_35_exponents(params, loaded_run):
    # (35) prints |z_0 - x_1|^(1/4) in the z_0 row; (36) and the homogeneity of
    # (28) need 3/4. Continuous form: the code's rhs with known input is (36).
    z, x_1, a = ca.SX.sym("z", 4), ca.SX.sym("x_1"), ca.SX.sym("a")
    mu = default_observer_gains(params)
    rhs = differentiator_rhs_expr(z, x_1, mu, known_input=[0, a, 0])
    e0 = z[0] - x_1
    derived_row0 = -mu[0] * signed_power(e0, 3 / 4) + z[1]
    printed_row0 = -mu[0] * signed_power(e0, 1 / 4) + z[1]
    rows = ca.Function("rows", [z, x_1, a], [rhs[0] - derived_row0, rhs[0] - printed_row0])
    gap_derived, gap_printed = (float(v) for v in rows([0.1, 0.2, 0.3, 0.4], 0.09, 5.0))
    assert gap_derived == 0.0 and abs(gap_printed) > 1.0
    # Discrete behaviour on the recorded run.
    printed_exponents = [1 / 4, 2 / 4, 1 / 4, 0.0]
    printed = replay(params, loaded_run, lambda z_, x, a_, m: differentiator_step_expr(
        z_, x, params.sample_time, m, known_input=[0, a_, 0], exponents=printed_exponents), mu)
    derived = replay(params, loaded_run, derived_update(params), mu)
    w = loaded_run["window"]
    truth_v, truth_f = loaded_run["plant"][w, 1], loaded_run["load"][w]
    err = {name: (np.abs(zz[w, 1] - truth_v).max(),
                  np.abs(-params.moving_mass * zz[w, 2] - truth_f).max())
           for name, zz in (("derived", derived), ("printed", printed))}
    peak = np.abs(loaded_run["load"]).max()
    assert err["derived"][1] < 0.02 * peak                  # the claim above
    # printed: over 10x the derived velocity and force errors (measured 230x, 38x)
    assert err["printed"][0] > 10 * err["derived"][0] and err["printed"][1] > 10 * err["derived"][1]


def test_erratum_38_force_estimate_sign(params, design, loaded_run, monkeypatch):
    # e_2 = z_2 + F_ext/m_k -> 0 means F_ext_hat = -m_k z_2; (38) prints +m_k z_2.
    w = loaded_run["window"]
    load = loaded_run["load"][w]
    derived = loaded_run["log"][w, 1]                      # the controller's F_ext_hat
    peak = np.abs(loaded_run["load"]).max()
    assert np.abs(derived - load).max() < 0.02 * peak
    # The printed sign in the controller itself, same run: the loop compensates with it.
    monkeypatch.setattr(controller_module, "load_force_estimate",
                        lambda p, z: p.moving_mass * z[2])
    printed_design = dataclasses.replace(design, controller_step_paper=controller_step_function(
        params, design.linearizing_input))
    states, log = simulate_closed_loop(
        printed_design, at_rest(params, MOVE[0]), initial_state(params, MOVE[0]),
        loaded_run["reference"], loaded_run["load"], paper_gains(params),
        VARIANT_MODES["proposed"])
    printed = log[w, 1]
    assert np.all(np.isfinite(states))
    # z_2 still converges to -F_ext/m_k, so +m_k z_2 of a pushing 200..800 N load is
    # negative and off by ~2 F_ext (>= 2x the smallest load; 1.5x leaves the observer's error)
    assert np.all(printed < 0)
    assert np.abs(printed - load).min() > 1.5 * load.min()
    # and the compensation adds the load instead of cancelling it: k_p sees ~2 F_ext
    # (measured 0.15 m against 2.3 mm), so the printed loop tracks over 10x worse
    error = {name: np.abs(x_p[w] - loaded_run["reference"][w, 0]).max()
             for name, x_p in (("derived", loaded_run["plant"][:, 0]),
                               ("printed", states[:-1, 0]))}
    assert error["printed"] > 10 * error["derived"]
    # worse than no compensation (static error up to F_ext/k_p): ~2 F_ext/k_p, 1.5x for the dynamics
    assert error["printed"] > 1.5 * load.max() / params.position_gain
    # and the hosm_observer Function implements the derived sign
    observer = hosm_observer_function(params)
    _, _, f_hat = observer([0, 0, -100.0, 0], 0.0, 0.0, 0.0, default_observer_gains(params))
    assert float(f_hat) == pytest.approx(100.0 * params.moving_mass)


def test_erratum_39_taylor_known_input(params, loaded_run):
    # (39) advances z_0 by tau^2/2 z_2 although the second derivative of x_1 is
    # z_2 + a_known: each sample z_0 misses tau^2/2 a_known, which z_1 makes up
    # by a bias of +tau/2 a_known -- hundreds of mm/s under a few hundred N.
    tau, mu = params.sample_time, default_observer_gains(params)

    def printed_update(z, x_p, a, m):
        e0 = z[0] - x_p
        return ca.vertcat(
            z[0] - tau * m[0] * signed_power(e0, 3 / 4) + tau * z[1] + tau ** 2 / 2 * z[2]
            + tau ** 3 / 6 * z[3],
            z[1] - tau * m[1] * signed_power(e0, 2 / 4) + tau * z[2] + tau ** 2 / 2 * z[3]
            + tau * a,
            z[2] - tau * m[2] * signed_power(e0, 1 / 4) + tau * z[3],
            z[3] - tau * m[3] * ca.sign(e0))

    printed = replay(params, loaded_run, printed_update, mu)
    derived = replay(params, loaded_run, derived_update(params), mu)
    w = loaded_run["window"]
    truth_v = loaded_run["plant"][w, 1]
    bias_printed = np.mean(printed[w, 1] - truth_v)
    bias_derived = np.mean(derived[w, 1] - truth_v)
    known = (loaded_run["force"] - friction_force(printed[:, 1], params.friction_viscous,
                                                  params.friction_coulomb)) / params.moving_mass
    predicted = tau / 2 * np.mean(known[w])
    # 5 %: the bias is the predicted tau/2 a_known (measured 0.04 %)
    assert bias_printed == pytest.approx(predicted, rel=0.05)
    assert abs(bias_printed) > 100 * abs(bias_derived)
    # the derived discrete observer reproduces the controller's own estimate exactly
    np.testing.assert_allclose(-params.moving_mass * derived[:, 2], loaded_run["log"][:, 1],
                               rtol=0, atol=1e-9 * np.abs(loaded_run["load"]).max())


def test_hosm_observer_is_a_named_one_step_function(design):
    observer = design.hosm_observer
    assert observer.name() == "hosm_observer"
    assert observer.name_in() == ["z", "x_p", "F_L", "F_r", "mu"]
    assert observer.name_out() == ["z_next", "v_hat", "F_ext_hat"]
