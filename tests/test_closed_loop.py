"""The loop machinery: references, metrics, the sampled loop, the CLI, the demo's failure path."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from design import load_params
from design.controller import VARIANT_MODES, default_gains
from hydrosmc.cli import build_parser
from hydrosmc.commands import sim as experiment_cli
from reports import demo as demo_module
from reports.experiment_report import json_safe
from sim import experiments as experiments_module
from sim.closed_loop import run_closed_loop
from sim.experiments import VARIANTS, experiment_spec, loop_inputs
from sim.friction_id import FrictionIdentifier
from sim.metrics import load_stiffness, rms
from sim.plant import build_truth_plant, equilibrium_state, load_truth_params
from sim.references import LoadProfile, SineSquared, SumOfSines


def _finite_difference(values, step):
    return np.gradient(values, step, edge_order=2)


@pytest.mark.parametrize("reference", [
    SineSquared(0.10, 0.18, start_time=0.5, move_duration=2.0),
    SumOfSines(load_params().stroke / 2, (0.06, 0.02), (0.25, 1.75), start_time=0.5, fade=1.0),
    SumOfSines(0.1, (0.02,), (1.0,), start_time=0.0, fade=0.0),
], ids=["sine-squared", "identification", "sinusoid"])
def test_reference_derivatives_are_the_analytic_ones(reference):
    step = 1e-5
    t = np.arange(0.0, 4.0, step)
    x, dx, ddx = reference(t)
    inner = slice(10, -10)     # one-sided edges and the kinks at the move's ends excluded below
    kinks = np.zeros_like(t, dtype=bool)
    for edge in (0.5, 1.5, 2.5):
        kinks |= np.abs(t - edge) < 20 * step
    mask = ~kinks[inner]
    # central differences at h = 1e-5 s: O(h^2 x''') ~ 1e-8 m/s on these signals
    np.testing.assert_allclose(_finite_difference(x, step)[inner][mask], dx[inner][mask],
                               atol=1e-6)
    # h^2 x''''/6 ~ 5e-9 m/s^2 (the 1.75 Hz part) plus rounding eps |dx|/h ~ 1e-11; 1e-4 is
    # 4e-5 of the 2.6 m/s^2 peak, far below any wrong term of the analytic ddx
    np.testing.assert_allclose(_finite_difference(dx, step)[inner][mask], ddx[inner][mask],
                               atol=1e-4)


def test_sine_squared_goes_from_rest_to_rest():
    move = SineSquared(0.10, 0.18, start_time=1.0, move_duration=2.0)
    x, dx, ddx = move(np.array([0.0, 1.0, 2.0, 3.0, 5.0]))
    np.testing.assert_allclose(x, [0.10, 0.10, 0.14, 0.18, 0.18], atol=1e-15)
    np.testing.assert_allclose(dx[[0, 1, 3, 4]], 0.0, atol=1e-15)
    # peak velocity at mid-move: pi (x_1 - x_0) / (2 T)
    assert dx[2] == pytest.approx(math.pi * 0.08 / 4.0, rel=1e-12)


def test_load_profile_fades_in_and_reports_its_peak():
    load = LoadProfile(mean=200.0, amplitude=300.0, frequency_hz=0.5, start_time=0.0, fade=1.0)
    t = np.linspace(0.0, 10.0, 100001)
    force = load(t)
    assert force[0] == 0.0
    assert load.peak == 500.0
    assert force.max() <= load.peak + 1e-9
    assert force.max() > 0.999 * load.peak


def test_metrics_on_known_signals():
    assert rms([3.0, -3.0, 3.0]) == pytest.approx(3.0, rel=1e-15)
    rng = np.random.default_rng(3)
    force = 400.0 + 100.0 * np.sin(np.linspace(0, 20, 2000))
    error = -force / 2.5e4 + 1e-7 * rng.standard_normal(force.size)
    # noise 1e-7 m on a 1.6e-2 m deviation: the fit is within 0.1 %
    assert load_stiffness(force, error) == pytest.approx(2.5e4, rel=1e-3)
    assert load_stiffness(force, np.zeros_like(force)) == math.inf
    assert json_safe({"k": math.inf, "n": np.float64(1.5), "b": np.bool_(True)}) == {
        "k": None, "n": 1.5, "b": True}


def test_loop_logs_every_sample_and_applies_the_delay(symbolic_setup):
    spec = experiment_spec("sinusoidal", symbolic_setup.params.stroke)
    inputs = loop_inputs(symbolic_setup, spec, symbolic_setup.gains, VARIANT_MODES["proposed"])
    inputs.time, inputs.reference = inputs.time[:300], inputs.reference[:300]
    inputs.load_reference = inputs.load_reference[:300]
    inputs.computation_delay = True
    log = run_closed_loop(symbolic_setup.plant, symbolic_setup.controller, inputs)
    assert log.x_truth.shape == (300, 7) and log.controller_state.shape == (300, 6)
    np.testing.assert_array_equal(log.u_applied[1:], log.u[:-1])
    assert log.u_applied[0] == 0.0
    np.testing.assert_array_equal(log.x_truth[0], inputs.x0)
    # the measured position is the truth within half an ADC step plus 5 sigma of the noise
    truth = symbolic_setup.truth
    params = symbolic_setup.params
    low, high = params.position_sensor_span
    lsb = (high - low) / (2 ** truth.adc_bits - 1)
    noise_m = truth.position_noise_volt * (high - low) / params.full_scale_voltage
    assert np.max(np.abs(log.meas[:, 0] - log.position)) < lsb / 2 + 5 * noise_m


def test_friction_identifier_feeds_clipped_estimates_to_the_controller(symbolic_setup):
    calls = []

    def fake_step(state, v, force, gains):
        calls.append((v, force))
        return np.array([0.0, -5.0, 12.0])       # a negative viscous estimate

    identifier = FrictionIdentifier(symbolic_setup.params, np.zeros(7), fake_step)
    identifier.reset()
    base = default_gains(symbolic_setup.params)
    np.testing.assert_array_equal(identifier.gains(base)[3:5], [0.0, 0.0])
    meas = [0.1, 40e5, 10e5]
    logged = identifier.update(meas, (0.0, None, 0.25, 0.0, 0.0, 0.0))
    np.testing.assert_array_equal(logged, [-5.0, 12.0])
    gains = identifier.gains(base)
    np.testing.assert_array_equal(gains[3:5], [0.0, 12.0])       # clipped at zero
    np.testing.assert_array_equal(np.delete(gains, [3, 4]), np.delete(base, [3, 4]))
    p = symbolic_setup.params
    assert calls == [(0.25, pytest.approx(p.piston_area * (40e5 - p.area_ratio * 10e5),
                                          rel=1e-15))]


def test_equilibrium_state_is_at_rest(params):
    truth = load_truth_params(design=params)
    plant = build_truth_plant(truth)
    x0 = equilibrium_state(truth, 0.2, 300.0)
    dx = np.asarray(plant.rhs(x0, 0.0, 300.0)).ravel()
    # closed valve, forces balanced: no acceleration; only the internal
    # leakage K_li (p_A - p_B) moves the pressures
    # 1e-9 m/s^2: A_k p_A ~ 6e2 N cancel to rounding (~1e-13 N) over m_k = 0.6 kg
    assert abs(dx[1]) < 1e-9
    assert dx[0] == 0.0
    from design.model import chamber_volume_a, chamber_volume_b
    leak = params.leakage_coefficient * (x0[2] - x0[3])
    expected = [-params.bulk_modulus / chamber_volume_a(params, 0.2) * leak,
                params.bulk_modulus / chamber_volume_b(params, 0.2) * leak]
    # Both chambers sit above the air-release pressure, where the truth's modulus is
    # exactly E' (the cubic's fraction is 1 there), and below the relief valves' cracking:
    assert min(x0[2], x0[3]) > truth.air_release_pressure
    assert max(x0[2], x0[3]) < truth.relief_cracking_pressure
    # 1e-12: only rounding of the same products in another order is left
    np.testing.assert_allclose(dx[2:4], expected, rtol=1e-12)


@pytest.mark.slow   # friction identification and three load runs
def test_cli_prints_the_documented_json(tmp_path, capsys, monkeypatch, params):
    # Not the file's friction, so the run can only have it from --friction.
    viscous, coulomb = 1.1 * params.friction_viscous, 1.1 * params.friction_coulomb
    used_gains = []
    real_loop_inputs = experiments_module.loop_inputs

    def recording_loop_inputs(setup, spec, gains, *args, **kwargs):
        used_gains.append(np.array(gains, dtype=float))
        return real_loop_inputs(setup, spec, gains, *args, **kwargs)

    monkeypatch.setattr(experiments_module, "loop_inputs", recording_loop_inputs)
    parser = build_parser()
    args = parser.parse_args(["sim", "sinusoidal", "--json", "--controller", "symbolic",
                              "--friction", repr(viscous), repr(coulomb), "--out", str(tmp_path)])
    assert experiment_cli.run(args) == 0
    # every variant of the default set (the paper's comparisons) ran with the override
    # as its friction compensation (nu, F_c0)
    assert len(used_gains) == len(VARIANTS)
    for gains in used_gains:
        np.testing.assert_array_equal(gains[3:5], [viscous, coulomb])
    data = json.loads(capsys.readouterr().out)
    assert data["experiment"] == "sinusoidal"
    assert set(data["runs"]) == set(VARIANTS)
    assert (tmp_path / "sinusoidal.png").is_file()
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved["controller"] == "symbolic"
    assert saved["friction_used"] == {"viscous_Ns_per_m": viscous, "coulomb_N": coulomb}


def test_cli_reports_a_failure_without_traceback(tmp_path, caplog):
    args = build_parser().parse_args(["sim", "friction-id", "--truth",
                                      str(tmp_path / "missing.toml"), "--out", str(tmp_path)])
    assert experiment_cli.run(args) == 1
    assert "cannot read" in caplog.text
    assert not any(tmp_path.iterdir())


def test_failed_demo_step_leaves_no_report(tmp_path, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    previous = demo_module.REPORT_TITLE + "\n\nprevious report\n"   # an earlier demo's
    (out / "report.md").write_text(previous)

    def broken(*_args, **_kwargs):
        raise RuntimeError("simulated failure")

    monkeypatch.setattr(demo_module, "run_friction_id", broken)
    with pytest.raises(demo_module.DemoError, match="step 3 .friction-id. failed: simulated"):
        demo_module.run_demo(out, c_dir=tmp_path / "generated" / "double")
    assert (out / "report.md").read_text() == previous
    assert sorted(p.name for p in out.iterdir()) == ["report.md"]     # no staging left
