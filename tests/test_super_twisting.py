"""Approach 1 (design/super_twisting.py): its gain rule, its C, its closed loop, its
memory, and sample time as a campaign axis."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from codegen.wrapper import check_step_signature
from design import build_design, load_params
from design.controller import (
    DEFAULT_LAW,
    SUPER_TWISTING_LAW,
    VARIANT_MODES,
    initial_state,
    law_gains,
    variant_law,
)
from design.differentiator import levant_gains
from design.gain_rules import super_twisting_design, valve_aware_design
from design.hosm_observer import OBSERVER_ORDER
from design.super_twisting import INTEGRATOR_SLOT, TUNED_LAW
from sim.campaign import CampaignError, parse_campaign, run_campaign
from sim.campaign.runs import Job, context
from sim.controllers import CController
from sim.experiments import make_setup, run_load_experiment


@pytest.fixture(scope="module")
def params():
    return load_params()


@pytest.mark.parametrize("change", [{}, {"observer_load_amplitude": 300.0},
                                    {"observer_velocity_budget": 10.0}])
def test_both_variants_get_their_gains_from_the_same_rule(params, change):
    """Rule (R7): the same gain vector; the STA's C is the observer's own L one
    derivative down (L / omega_b) and both use Levant's sequence; lambda is the
    position loop's K_v. Also with the load bound (not the noise cap) active,
    and with another load amplitude: a variant with a differently derived
    number fails one of the equalities."""
    p = dataclasses.replace(params, **change)
    d, sta = valve_aware_design(p), super_twisting_design(p)
    assert np.array_equal(law_gains(p, SUPER_TWISTING_LAW), law_gains(p, DEFAULT_LAW))
    assert np.array_equal(law_gains(p, TUNED_LAW), law_gains(p, DEFAULT_LAW))
    observer_mu = law_gains(p, SUPER_TWISTING_LAW)[5:]
    lipschitz = sta.rate_bound * p.observer_load_bandwidth
    assert np.allclose(levant_gains(OBSERVER_ORDER, lipschitz), observer_mu,
                       rtol=1e-12)               # rounding of one product and quotient
    assert (sta.gain_1, sta.gain_2) == tuple(levant_gains(1, sta.rate_bound))
    assert sta.surface_gain == d.position_loop_gain
    if "observer_velocity_budget" in change:     # noise cap inactive: the load bound (37)
        assert lipschitz == pytest.approx(d.load_lipschitz, rel=1e-12)


def test_variants_run_the_super_twisting_laws_without_load_compensation():
    assert variant_law("super-twisting") == SUPER_TWISTING_LAW
    assert variant_law("super-twisting-tuned") == TUNED_LAW
    for variant in ("super-twisting", "super-twisting-tuned"):
        assert VARIANT_MODES[variant][0] == 0.0       # never the observer's estimate


def test_the_wrapper_signature_check_accepts_the_law(params):
    """Same inputs, outputs and memory size as the wrapped default law: the
    wrapper's guards and monitors could wrap it unchanged (raises otherwise)."""
    check_step_signature(build_design(params).controller_step_sta)


def test_the_integrator_lives_in_the_memory_passed_in(params):
    """Two controllers stepped alternately through the generated C equal each one
    stepped alone, bit for bit: no state outside the memory argument."""
    controller = CController.load("double", SUPER_TWISTING_LAW)
    gains, modes = law_gains(params, SUPER_TWISTING_LAW), np.array(VARIANT_MODES["super-twisting"])
    rng = np.random.default_rng(14)
    steps = 50

    def inputs(offset):
        meas = np.column_stack([0.1 + offset + 1e-4 * rng.standard_normal(steps),
                                np.full(steps, 60e5), np.full(steps, 40e5)])
        ref = np.column_stack([np.full(steps, 0.1), np.zeros(steps), np.zeros(steps)])
        return meas, ref

    a, b = inputs(0.0), inputs(0.002)

    def run(sequences):
        states = [initial_state(params, 0.1) for _ in sequences]
        outs = [[] for _ in sequences]
        for k in range(steps):
            for i, (meas, ref) in enumerate(sequences):
                out = controller(meas[k], ref[k], states[i], gains, modes)
                states[i] = out[1]
                outs[i].append((out[0], *out[1]))
        return [np.array(o) for o in outs]

    together = run([a, b])
    assert np.array_equal(together[0], run([a])[0])
    assert np.array_equal(together[1], run([b])[0])
    # the integrator moved (so the comparison covers it)
    assert np.all(together[1][-1, 1 + INTEGRATOR_SLOT] != 0.0)


def test_the_super_twisting_loop_converges_on_the_paper_bench():
    """Experiment 1 on the truth plant, generated C: the STA rejects the load
    (bound 0.3 mm, measured 0.14 mm: 4x below the same law without any load
    handling, 0.52 mm) and its integrator m w follows the load (RMS error below
    100 N against a 500 N peak; measured 63 N)."""
    setup = make_setup()
    result = run_load_experiment(setup, "sine-squared",
                                 variants=("super-twisting", "no-compensation"))
    sta, none = result.metrics["super-twisting"], result.metrics["no-compensation"]
    assert sta["finite"] and sta["saturation_fraction"] == 0.0
    assert sta["rms_error_m"] < 0.3e-3
    assert sta["rms_error_m"] < 0.5 * none["rms_error_m"]
    assert sta["force_est_rms_N"] < 100.0


def test_a_sample_time_in_vary_is_refused_with_one_line():
    with pytest.raises(CampaignError, match=r"^f.toml: vary.sample_time_s: each value is its "
                                            r"own C build"):
        parse_campaign({"experiment": "sine-squared", "runs": 1, "seed": 1,
                        "vary": {"sample_time_s": [0.001, 0.002]}}, "f.toml")


def test_a_sample_time_the_design_refuses_fails_the_campaign_with_one_line():
    """0.2 s puts the observer's load bandwidth (5 Hz) above Nyquist
    (codegen.safety.check_codegen_inputs): refused before any run."""
    spec = parse_campaign({"experiment": "sine-squared", "runs": 1, "seed": 1,
                           "grid": {"sample_time_s": [0.2]}}, "f.toml")
    with pytest.raises(CampaignError, match=r"^f.toml: sample_time_s = 0.2: .*Nyquist") as info:
        context(Job(spec))
    assert "\n" not in str(info.value)


def test_two_sample_times_build_two_controllers_and_give_their_own_results(tmp_path):
    """A 2-point sample-time grid: two parameter files, two generated C folders,
    two loop libraries (one per tau), and different results per tau; each tau's
    design has its own gains (k_0 = 1/(2T), T = spool lag + tau/2)."""
    spec = parse_campaign({"experiment": "sine-squared", "runs": 1, "seed": 3,
                           "variants": ["super-twisting"],
                           "grid": {"sample_time_s": [0.0005, 0.002]}}, "tau.toml")
    result = run_campaign(spec, tmp_path / "out", workers=1)
    table = result.store.read()
    rows = {row["sample_time_s"]: row for row in table.to_pylist()}
    assert set(rows) == {0.0005, 0.002} and all(not r["error"] for r in rows.values())
    assert rows[0.0005]["rms_error_m"] != rows[0.002]["rms_error_m"]
    ctx = context(Job(spec))
    setups = [ctx.setups[tau] for tau in (0.0005, 0.002)]
    assert [s.params.sample_time for s in setups] == [0.0005, 0.002]
    assert setups[0].c_dir != setups[1].c_dir
    assert setups[0].gains[0] != setups[1].gains[0]
    libraries = {ctx.loop(SUPER_TWISTING_LAW, setup=s).build_info.library for s in setups}
    assert len(libraries) == 2


def test_hydrosmc_sim_runs_the_variant(tmp_path, capsys):
    """``hydrosmc sim --variants``: the STA law in the simulator's command, alone."""
    import json

    from hydrosmc import cli
    assert cli.main(["sim", "sinusoidal", "--friction", "82.3", "20.25", "--variants",
                     "super-twisting", "--json", "--out", str(tmp_path / "sim")]) == 0
    runs = json.loads(capsys.readouterr().out)["runs"]
    assert list(runs) == ["super-twisting"]
    assert 0.0 < runs["super-twisting"]["rms_error_m"] < 0.3e-3     # converges (0.03 mm)


def test_the_ratio_map_pairs_the_runs_of_one_sample_and_grid_point(tmp_path):
    """variant_ratios: median over samples of RMS(other) / RMS(first) of the same
    sample and grid point (synthetic rows, each pair's ratio known), and the figure."""
    from reports.campaign_report import plot_variant_ratio, variant_ratios
    spec = parse_campaign({"experiment": "sine-squared", "runs": 3, "seed": 1,
                           "variants": ["proposed", "super-twisting"],
                           "grid": {"sample_time_s": [0.001, 0.002],
                                    "position_noise_factor": [1.0, 4.0]}}, "r.toml")
    rows = {"variant": [], "sample": [], "grid_point": [], "rms_error_m": []}
    for point in range(4):
        for sample in range(3):
            # proposed 1, 2, 4 mm; the other (point + 1) x that, except one outlier pair
            for variant, factor in (("proposed", 1.0), ("super-twisting", point + 1.0)):
                scale = 10.0 if (variant == "super-twisting" and sample == 2) else 1.0
                rows["variant"].append(variant)
                rows["sample"].append(sample)
                rows["grid_point"].append(point)
                rows["rms_error_m"].append(1e-3 * 2 ** sample * factor * scale)
    data = {k: np.array(v) for k, v in rows.items()}
    ratios = variant_ratios(spec, data)
    assert [r["ratio"] for r in ratios] == [1.0, 2.0, 3.0, 4.0]     # the median drops the outlier
    assert all(r["pairs"] == 3 and r["variant"] == "super-twisting" for r in ratios)
    assert plot_variant_ratio(spec, data, tmp_path / "ratio.png").is_file()


def test_a_float_variant_runs_at_another_sample_time_on_its_own_float_build(tmp_path):
    """``proposed@float`` on a 2 ms grid point: the tau's parameter file is
    generated in float too (its own folder), the loop runs that build, and the
    row is not the double one's."""
    spec = parse_campaign({"experiment": "sine-squared", "runs": 1, "seed": 3,
                           "variants": ["proposed", "proposed@float"],
                           "grid": {"sample_time_s": [0.002]}}, "tauf.toml")
    table = run_campaign(spec, tmp_path / "out", workers=1).store.read().to_pylist()
    assert [r["variant"] for r in table] == ["proposed", "proposed@float"]
    assert all(not r["error"] for r in table)
    assert table[0]["rms_error_m"] != table[1]["rms_error_m"]
    ctx = context(Job(spec))
    loop = ctx.loop("controller_step", precision="float", setup=ctx.setups[0.002])
    assert loop.build_info.precision == "float"
    assert loop.build_info.controller_dir.name == "float"
