"""Friction identification (21)-(26): Moreno-Guzman estimator on the unloaded design plant.

The identification run: the unloaded cylinder follows the paper's reference
(design.friction_id.identification_reference) about mid-stroke in the closed loop of
Fig. 5 whose friction compensation uses the current estimates (certainty
equivalence, starting from zero); the estimator is fed by the load observer's
v_hat = z_1 and F_L from the measured pressures. The plant's friction is the
parameter file's nu and F_c0.
"""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from design.analysis.design_loop import simulate_identification
from design.analysis.observer_study import SENSOR_NOISE_RMS
from design.controller import paper_gains
from design.friction_id import (
    IDENTIFICATION_VELOCITY_NOISE,
    friction_id_function,
    friction_id_gains,
    identification_reference,
    injection_phi1,
    injection_phi2,
    regressor,
)

DURATION = 25.0           # [s]: the claim is about t >= 20 s
SETTLED = 20.0            # [s]
# Sensor noise of the noisy run: the design studies' white Gaussian
# SENSOR_NOISE_RMS (x_p [m], p_A, p_B [Pa]), drawn with this test's own seed.
NOISE_SEED = 2011


def run_identification(design, noisy: bool, velocity_source: str = "observer"):
    """One 25 s identification run; returns time, reference, states, log, estimator gains."""
    p = design.params
    time = np.arange(int(round(DURATION / p.sample_time))) * p.sample_time
    reference = np.stack(identification_reference(time, p.stroke / 2), axis=1)   # (N, 3)
    id_gains = friction_id_gains(p, reference[:, 1], IDENTIFICATION_VELOCITY_NOISE)
    x0 = [p.stroke / 2, 0.0, 0.5 * p.area_ratio * p.supply_pressure, 0.5 * p.supply_pressure]
    noise = None
    if noisy:
        rng = np.random.default_rng(NOISE_SEED)
        noise = rng.standard_normal((time.size, 3)) * np.asarray(SENSOR_NOISE_RMS)
    states, log = simulate_identification(design, x0, reference, paper_gains(p), id_gains,
                                          noise=noise, velocity_source=velocity_source)
    return dict(time=time, reference=reference, states=states[:-1], log=log, gains=id_gains)


@pytest.fixture(scope="module")
def runs(design):
    return {"noise-free": run_identification(design, False),
            "noisy": run_identification(design, True)}


def _worst_relative_error(params, run):
    settled = run["time"] >= SETTLED
    nu_err = np.abs(run["log"][settled, 2] / params.friction_viscous - 1).max()
    fc_err = np.abs(run["log"][settled, 3] / params.friction_coulomb - 1).max()
    return nu_err, fc_err


def test_the_unloaded_cylinder_follows_the_reference(runs):
    for name, run in runs.items():
        settled = run["time"] >= 1.0
        error = run["states"][settled, 0] - run["reference"][settled, 0]
        # 2 mm RMS: 2.5 % of the 80 mm span, with the friction still being learnt
        assert np.sqrt(np.mean(error ** 2)) < 2e-3, name


def test_noise_free_identification_within_5_percent_after_20_s(params, runs):
    nu_err, fc_err = _worst_relative_error(params, runs["noise-free"])
    # 5 %: the identification is promised within 5 % noise-free, for every sample in [20 s, 25 s]
    assert nu_err < 0.05 and fc_err < 0.05, (nu_err, fc_err)


def test_noisy_identification_within_10_percent_after_20_s(params, runs):
    nu_err, fc_err = _worst_relative_error(params, runs["noisy"])
    # 10 %: the promise with the stated sensor noise
    assert nu_err < 0.10 and fc_err < 0.10, (nu_err, fc_err)


def test_velocity_estimate_feeding_the_estimator(runs):
    # z_1 of the load observer against ~0.17 m/s RMS of motion; the RMS is
    # dominated by the reversals, where the Coulomb jump of the plant and that
    # of the model are up to a sample apart (one sample of 2 F_c0 on m_k is
    # 67 mm/s) -- which is what the estimator's dead zone is for.
    for name, bound in (("noise-free", 0.10), ("noisy", 0.15)):
        run = runs[name]
        settled = run["time"] >= 1.0
        error = run["log"][settled, 0] - run["log"][settled, 1]
        velocity_rms = np.sqrt(np.mean(run["reference"][settled, 1] ** 2))
        # bound: 10 % (15 % with noise) of the RMS velocity; measured 6.7 % and 10.4 %
        assert np.sqrt(np.mean(error ** 2)) < bound * velocity_rms, name


def _printed_24_step(params, plus_sign_24a: bool, plus_sign_24b: bool):
    """The estimator with the print's signs (True = as printed in (24a)/(24b))."""
    state, gains = ca.SX.sym("state", 3), ca.SX.sym("gains", 7)
    v, f_l = ca.SX.sym("v"), ca.SX.sym("F_L")
    k1, mu1, mu2, k2_nn, k2_nc, k2_cc, v_dead = (gains[i] for i in range(7))
    gamma, e = regressor(v), state[0] - v
    drift = ca.mtimes(gamma, state[1:3]) / params.moving_mass
    x2_rate = -k1 * injection_phi1(e, mu1, mu2) + (drift if plus_sign_24a else -drift) \
        + f_l / params.moving_mass
    gain_matrix = ca.vertcat(ca.horzcat(k2_nn, k2_nc), ca.horzcat(k2_nc, k2_cc))
    adaptation = ca.mtimes(gain_matrix, gamma.T) * injection_phi2(e, mu1, mu2)
    theta_rate = -adaptation if plus_sign_24b else adaptation
    theta_rate = ca.if_else(ca.fabs(v) >= v_dead, theta_rate, ca.DM.zeros(2))
    tau = params.sample_time
    return ca.Function("printed", [state, v, f_l, gains],
                       [ca.vertcat(state[0] + tau * x2_rate, state[1:3] + tau * theta_rate)])


def _run_estimator(step, velocity, force, gains):
    n = velocity.size
    out = step.mapaccum(n)(np.zeros(3), velocity[None, :], force[None, :],
                           np.repeat(np.asarray(gains)[:, None], n, axis=1))
    return np.array(out).T


def test_erratum_24a_printed_sign_diverges(params, runs):
    # (23) is x2' = -Gamma theta/m + F_L/m, (24a) prints +Gamma theta/m. The
    # estimators are replayed on the recorded noise-free run (the estimate does
    # not act on this replay), fed with the exact velocity so that only the
    # signs differ.
    run = runs["noise-free"]
    velocity = run["log"][:, 1]
    x = run["states"]
    force = params.piston_area * (x[:, 2] - params.area_ratio * x[:, 3])
    gains = run["gains"]
    truth = np.array([params.friction_viscous, params.friction_coulomb])
    settled = run["time"] >= SETTLED

    derived = _run_estimator(friction_id_function(params), velocity, force, gains)
    # 5 %: as required of the loop above
    assert np.abs(derived[settled, 1:] / truth - 1).max() < 0.05

    # printed (24a) sign with the adaptation sign that stabilizes (23): the
    # parameter error integrates with the wrong sign and runs away
    with np.errstate(all="ignore"):
        runaway = _run_estimator(_printed_24_step(params, True, False), velocity, force, gains)
    final = runaway[-1, 1:]
    # "diverges": non-finite or more than 10x the true values
    assert not np.all(np.isfinite(final)) or np.any(np.abs(final) > 10 * truth)

    # both signs as printed: stable, but theta_hat -> -theta (wrong sign)
    both = _run_estimator(_printed_24_step(params, True, True), velocity, force, gains)
    assert np.all(both[settled, 1:] < 0)
    # 5 %: it converges to the negated parameters as well as the derived one converges
    assert np.abs(both[settled, 1:] / -truth - 1).max() < 0.05


def test_erratum_25b_phi2_is_dphi1_times_phi1():
    # (25b) is printed with the label phi_1; it is phi_2 = phi_1' phi_1.
    e, mu1, mu2 = ca.SX.sym("e"), ca.SX.sym("mu1"), ca.SX.sym("mu2")
    phi1 = injection_phi1(e, mu1, mu2)
    chain = ca.Function("chain", [e, mu1, mu2], [ca.jacobian(phi1, e) * phi1])
    phi2 = ca.Function("phi2", [e, mu1, mu2], [injection_phi2(e, mu1, mu2)])
    phi1_f = ca.Function("phi1", [e, mu1, mu2], [phi1])
    rng = np.random.default_rng(25)
    for _ in range(50):
        sample = (rng.choice([-1, 1]) * 10 ** rng.uniform(-6, 1), *rng.uniform(0.1, 50, 2))
        # 1e-12 relative: the two expressions are algebraically identical
        assert float(phi2(*sample)) == pytest.approx(float(chain(*sample)), rel=1e-12)
        # the print's label would make (25b) equal to (25a): it is not
        assert float(phi2(*sample)) != pytest.approx(float(phi1_f(*sample)), rel=1e-3)


def test_friction_id_step_is_a_named_one_step_function(design):
    step = design.friction_id_step
    assert step.name() == "friction_id_step"
    assert step.name_in() == ["state", "v", "F_L", "gains"]
    assert step.name_out() == ["state_next"]
    # one Euler step at rest with zero error and zero force changes nothing
    gains = friction_id_gains(design.params, np.linspace(-0.2, 0.2, 101), 1e-3)
    out = np.array(step([0.0, 50.0, 10.0], 0.0, 0.0, gains)).ravel()
    np.testing.assert_array_equal(out, [0.0, 50.0, 10.0])
