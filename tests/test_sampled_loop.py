"""The linearized sampled loop (design.analysis.sampled_loop) against physics and simulation.

* its parts: the describing function against a Monte Carlo expectation, the
  plant's oil column against sqrt(K_h / m_k), the ZOH against the matrix
  exponential's definition;
* what it predicts: the paper's loop loses its damping as the friction goes
  to zero (and in stick), the default loop stays stable over the stroke,
  both flow directions and every friction slope;
* that the prediction is right: the damping and noise of the standstill
  oscillation on the truth plant (generated C in the loop, friction replaced
  by a viscous slope b) against the predicted ones (slow).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from design.analysis import sampled_loop as sl
from design.controller import DEFAULT_LAW, PAPER_LAW, law_gains
from design.valve import hydraulic_stiffness_function, stiffness_at

POSITION, LOAD = 0.14, 200.0          # [m], [N]: the standstill point of the comparisons
#: Friction slopes b [N s/m]: the file's nu, and a stuck seal's F_s / v_eps.
SLIDING, STUCK = 83.3, 6250.0
#: sign(v_hat) as its describing function at the loop's own noise level (the default).
NOISE_LEVEL = sl.Hooks()


def no_compensation(params, law):
    """The law's gains with the friction compensation off (nu = F_c0 = 0)."""
    gains = np.array(law_gains(params, law))
    gains[3] = gains[4] = 0.0
    return gains


@pytest.fixture(scope="module")
def controllers(params):
    return {law: sl.LinearController(params, law) for law in (DEFAULT_LAW, PAPER_LAW)}


@pytest.mark.parametrize("exponent", [0.75, 0.5, 0.25, 0.0])
def test_describing_gain_is_the_gaussian_expectation(exponent):
    """N = E[e f(e)] / sigma^2 for Gaussian e; 1e6 samples (fixed seed): 1 % is
    several standard errors of the Monte Carlo mean."""
    sigma = 2e-5
    e = np.random.default_rng(17).normal(0.0, sigma, 1_000_000)
    expected = np.mean(e * np.abs(e) ** exponent * np.sign(e)) / sigma ** 2
    assert sl.describing_gain(exponent, sigma) == pytest.approx(expected, rel=0.01)


@pytest.mark.parametrize("position", [0.005, 0.235, 0.465])
def test_plant_oil_column_is_the_hydraulic_stiffness_mode(params, position):
    """Without friction the linear plant's fast pair is +-j sqrt(K_h / m_k) (design/valve.py
    (V2)); 1e-6 relative leaves the leakage's tiny damping."""
    a, _ = sl.linear_plant(params, sl.OperatingPoint(position, LOAD, 1, 0.0))
    fastest = max(abs(v) for v in np.linalg.eigvals(a[:4, :4]))
    k_h = stiffness_at(params, hydraulic_stiffness_function(params), position)
    assert fastest == pytest.approx(math.sqrt(k_h / params.moving_mass), rel=1e-6)


def test_zero_order_hold_integrates_a_held_input(params):
    """Ad = exp(A tau), Bd = integral of exp(A s) B: for a double integrator exactly
    [[1, tau], [0, 1]] and [tau^2/2, tau] (to rounding)."""
    tau = params.sample_time
    ad, bd = sl.zero_order_hold(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]),
                                tau)
    np.testing.assert_allclose(ad, [[1.0, tau], [0.0, 1.0]], atol=1e-15)
    np.testing.assert_allclose(bd.ravel(), [tau ** 2 / 2, tau], rtol=1e-12)


def test_paper_loop_collapses_without_friction_and_in_stick(params, controllers):
    """The paper's law with its printed gains: the oil column (> 150 Hz) is
    unstable at zero friction once sign(v_hat)'s describing gain is gone
    (large amplitude), marginal even at the sliding friction of the file, and
    a 20-40 Hz mode is unstable on a stuck seal; there is no friction slope at
    which its least-damped mode reaches zeta 0.1."""
    gains = law_gains(params, PAPER_LAW)
    large = sl.Hooks(coulomb="large")

    def least(slope, hooks=NOISE_LEVEL):
        return sl.analyse(params, PAPER_LAW, gains, sl.OperatingPoint(POSITION, LOAD, 0, slope),
                          hooks=hooks, controller=controllers[PAPER_LAW]).least_damped

    frictionless = least(0.0, large)
    assert frictionless.damping < -0.03 and frictionless.frequency_hz > 150.0
    assert least(SLIDING, large).damping < 0.0
    stuck = least(STUCK)
    assert stuck.damping < -0.1 and 15.0 < stuck.frequency_hz < 45.0
    assert max(least(b).damping for b in (0.0, 20.0, SLIDING, 300.0, 1000.0, STUCK)) < 0.1


@pytest.mark.parametrize("position", [0.005, 0.14, 0.235, 0.465])
def test_default_loop_is_stable_over_stroke_direction_and_friction(params, controllers,
                                                                   position):
    """The default law and gains: every mode stable from zero friction to a
    stuck seal, both flow directions, with the least damping at zero friction
    (the oil column, damped by the loop alone) and more with every N s/m."""
    gains = law_gains(params, DEFAULT_LAW)
    damping = {}
    for direction in (1, -1):
        for slope in (0.0, SLIDING, 1000.0, STUCK):
            result = sl.analyse(params, DEFAULT_LAW, gains,
                                sl.OperatingPoint(position, LOAD, direction, slope),
                                controller=controllers[DEFAULT_LAW])
            assert result.stable and result.converged
            damping[direction, slope] = result.least_damped.damping
    for direction in (1, -1):
        assert 0.0 < damping[direction, 0.0] < damping[direction, SLIDING]
        assert min(damping[direction, b] for b in (1000.0, STUCK)) > 0.1


def test_default_loop_noise_is_within_the_budget(params, controllers):
    """Predicted RMS of v_hat - v at standstill within the parameter file's
    velocity-noise budget (the observer's L is designed for it, (R5)), and u
    a few parts per thousand (no chattering valve)."""
    result = sl.analyse(params, DEFAULT_LAW, law_gains(params, DEFAULT_LAW),
                        sl.OperatingPoint(POSITION, LOAD, 0, SLIDING),
                        controller=controllers[DEFAULT_LAW])
    assert result.velocity_error_rms < params.observer_velocity_budget
    assert result.u_rms < 0.01
    assert result.modulus_margin > 0.5


@pytest.fixture(scope="module")
def standstill_runs(params):
    """20 s at rest on the viscous truth plant, generated C, both laws (slow)."""
    from sim.experiments import make_setup
    from sim.plant import load_truth_params
    from sim.standstill import standstill_inputs, viscous_truth

    truth = load_truth_params(design=params)
    runs = {}
    for law, slope in [(DEFAULT_LAW, 0.0), (DEFAULT_LAW, SLIDING), (DEFAULT_LAW, 1000.0),
                       (PAPER_LAW, 0.0)]:
        setup = make_setup("c", truth=viscous_truth(truth, slope))
        inputs = standstill_inputs(setup.truth, no_compensation(params, law), 20.0, POSITION,
                                   LOAD)
        runs[law, slope] = setup.run(inputs, law=law)
    return runs


@pytest.mark.slow   # four 20 s runs on four truth plants (C builds)
@pytest.mark.parametrize("slope", [0.0, SLIDING, 1000.0])
def test_predicted_damping_and_noise_match_the_truth_plant(params, controllers, standstill_runs,
                                                           slope):
    """Default law, compensation off, truth friction = b v only, at rest: the
    velocity spectrum the linear analysis predicts against the simulated one.

    Both spectra get the same estimator (a second-order resonance fitted
    around the least-damped mode, sim.standstill.fit_resonance_psd), so the
    damping compared is the same quantity. Bounds: |delta zeta| <= 0.01 and
    3 % in frequency (measured 0.001-0.004 and <= 1.3 %); the spectra's level
    within 10 % (median ratio 0.97-0.98), the noise of v_hat - v and of u
    within 30 % (measured 13-15 % and 1 %). What the bounds allow is the
    difference between the design model the analysis linearizes and the truth
    plant (flow smoothing, cavitation guard, 16-bit ADC, nonlinear flows).
    """
    from sim.standstill import fit_resonance_psd, velocity_psd

    gains = no_compensation(params, DEFAULT_LAW)
    predicted = sl.analyse(params, DEFAULT_LAW, gains, sl.OperatingPoint(POSITION, LOAD, 0, slope),
                           controller=controllers[DEFAULT_LAW])
    mode = predicted.least_damped
    log = standstill_runs[DEFAULT_LAW, slope]
    after = log.time > 1.0
    assert np.all(np.abs(log.u[after]) < 1.0)                       # linear: no saturation
    freq, simulated = velocity_psd(log.velocity[after], params.sample_time)
    velocity_row = np.zeros(predicted.matrices["A"].shape[0])
    velocity_row[1] = 1.0
    freq = freq[1:]
    expected = predicted.psd(freq, velocity_row)
    fit_sim = fit_resonance_psd(freq, simulated[1:], mode.frequency_hz)
    fit_pred = fit_resonance_psd(freq, expected, mode.frequency_hz)
    assert abs(fit_sim.damping - fit_pred.damping) <= 0.01
    assert fit_sim.frequency_hz == pytest.approx(fit_pred.frequency_hz, rel=0.03)
    band = (freq > 50.0) & (freq < 300.0)
    assert np.median(simulated[1:][band] / expected[band]) == pytest.approx(1.0, abs=0.10)
    simulated_v = np.std(log.v_hat[after] - log.velocity[after])
    assert predicted.velocity_error_rms == pytest.approx(simulated_v, rel=0.30)
    assert predicted.u_rms == pytest.approx(np.std(log.u[after]), rel=0.30)


@pytest.mark.slow   # shares the standstill runs
def test_predicted_collapse_of_the_paper_loop_happens(params, controllers, standstill_runs):
    """The paper's law without friction: predicted unstable (large amplitude),
    simulated a full-authority limit cycle (most samples saturated, mm p-p)."""
    predicted = sl.analyse(params, PAPER_LAW, no_compensation(params, PAPER_LAW),
                           sl.OperatingPoint(POSITION, LOAD, 0, 0.0),
                           hooks=sl.Hooks(coulomb="large"), controller=controllers[PAPER_LAW])
    assert not predicted.stable
    log = standstill_runs[PAPER_LAW, 0.0]
    after = log.time > 1.0
    assert np.mean(np.abs(log.u[after]) >= 1.0) > 0.5
    assert np.ptp(log.position[after]) > 1e-3


def test_docs_cascade_md_contains_the_current_loop_report(params):
    """docs/cascade.md quotes `python -m design.analysis.loop_report` verbatim; if the
    gains, the law or the model change, regenerate the block."""
    from pathlib import Path

    from design.analysis.loop_report import loop_report

    docs = Path(__file__).resolve().parents[1] / "docs" / "cascade.md"
    assert loop_report(params).strip() in docs.read_text(encoding="utf-8")
