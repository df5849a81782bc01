"""The paper's experiments on the truth plant, as the simulator promises them.

One demo run (codegen into a temporary folder, build, friction-id, both load
experiments in all six variants with the identified friction, report) is
shared by the module; the generated C controller is in the loop. Extra runs:
one load experiment with the symbolic controller (C vs CasADi) and one
identification against a truth plant whose friction differs from the
parameter file (the identification is not circular).
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from codegen.manifest import sha256_file
from reports.demo import REPORT_NAME, run_demo
from reports.experiment_report import stdout_json
from sim.experiments import (
    LOAD_EXPERIMENTS,
    VARIANTS,
    make_setup,
    run_friction_id,
    run_load_experiment,
)
from sim.metrics import all_finite

#: every test here reads one demo run (codegen, build, all experiments): minutes on 2 cores
pytestmark = pytest.mark.slow

#: The proposed RMS tracking error is at least this many times smaller than each comparison's.
RATIO = 5.0


@pytest.fixture(scope="module")
def c_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("generated") / "double"


@pytest.fixture(scope="module")
def demo(tmp_path_factory, c_dir):
    """``hydrosmc demo`` end to end, output into a temporary folder."""
    return run_demo(tmp_path_factory.mktemp("out"), c_dir=c_dir)


@pytest.mark.parametrize("name", LOAD_EXPERIMENTS)
@pytest.mark.parametrize("proposed, other", [("proposed", "no-compensation"),
                                             ("proposed", "linear-filter"),
                                             ("paper", "paper-no-compensation"),
                                             ("paper", "paper-linear-filter")])
def test_proposed_tracks_at_least_5x_better(demo, name, proposed, other):
    """The paper's claim, with the default law and with the paper's law and gains."""
    metrics = demo.results[name].metrics
    assert metrics[other]["rms_error_m"] >= RATIO * metrics[proposed]["rms_error_m"]


@pytest.mark.parametrize("name", LOAD_EXPERIMENTS)
def test_default_law_tracks_far_better_than_the_papers(demo, name):
    """The default (valve-aware) law against the paper's on the truth plant: at
    least 20x smaller RMS error (measured about 160x and 490x), no saturation."""
    metrics = demo.results[name].metrics
    assert metrics["paper"]["rms_error_m"] >= 20 * metrics["proposed"]["rms_error_m"]
    assert metrics["proposed"]["u_saturated_fraction"] == 0.0


@pytest.mark.parametrize("name", LOAD_EXPERIMENTS)
def test_load_force_estimate_within_5_percent_of_peak(demo, name):
    """RMS of F_ext_hat - F_load from the evaluation start (load faded in, observer converged)."""
    result = demo.results[name]
    # 5 %: the promised bound (docs/simulator.md: force estimate within 5 % of the load peak)
    assert result.metrics["proposed"]["force_est_rms_N"] <= 0.05 * result.load_peak


def test_friction_identification_within_10_percent(demo):
    nu, f_c = demo.identification.identified
    nu_true, f_c_true = demo.identification.truth
    # 10 %: the promised bound on the identified friction (README, docs/simulator.md)
    assert abs(nu / nu_true - 1) <= 0.10
    assert abs(f_c / f_c_true - 1) <= 0.10


def test_no_nan_or_inf_and_u_within_bounds(demo):
    logs = [demo.identification.log]
    logs += [log for result in demo.results.values() for log in result.logs.values()]
    # the demo runs the default set, the paper's comparisons (sim.experiments.VARIANTS)
    assert len(logs) == 1 + len(LOAD_EXPERIMENTS) * len(VARIANTS)
    for log in logs:
        assert all_finite(log)
        assert np.all(np.abs(log.u) <= 1.0)
        assert np.all(np.abs(log.u_applied) <= 1.0)
    assert np.all(np.isfinite(demo.identification.history))


def test_loads_are_what_the_bench_can_apply(demo, params):
    """Peaks below the push capacity A_k p_s and the load cell; pulls below alpha A_k p_s."""
    for result in demo.results.values():
        load = result.logs["proposed"].load_reference
        assert load.max() < params.max_piston_force
        assert -load.min() < params.area_ratio * params.piston_area * params.supply_pressure
        assert result.load_peak < params.load_cell_capacity
        assert result.load_peak > 0.3 * params.max_piston_force     # a real load, not a token


def test_c_and_symbolic_controllers_give_the_same_trajectory(demo):
    """Experiment 2, proposed variant: C loop vs CasADi Functions called from Python.

    Bound 1e-9 m (the C controller is the symbolic one, to rounding).
    Measured: 0.0 -- the generated C and CasADi's virtual machine evaluate
    the same instruction list in the same order (no -ffast-math, no FMA at
    -std=c99), and the plant is the same emitted C vs the same CasADi
    function, so the runs are bit-identical.
    """
    symbolic = make_setup("symbolic")
    name = "sinusoidal"
    friction = demo.results[name].friction
    expected = run_load_experiment(symbolic, name, friction=friction, variants=["proposed"])
    c_log, py_log = demo.results[name].logs["proposed"], expected.logs["proposed"]
    assert c_log.controller == "c" and py_log.controller == "symbolic"
    assert np.max(np.abs(c_log.position - py_log.position)) <= 1e-9


def test_identification_finds_a_truth_that_differs_from_the_parameter_file(demo, c_dir):
    """The truth plant's friction 30 % above the file's: identified within 10 % of the truth."""
    # 30 % more friction steepens the stick slope: the plant picks more substeps itself
    mismatched = demo.setup.truth.with_overrides(friction_factor=1.3)
    setup = make_setup("c", truth=mismatched, c_source=c_dir)
    result = run_friction_id(setup)
    nu, f_c = result.identified
    nu_true, f_c_true = result.truth
    assert nu_true == pytest.approx(1.3 * demo.identification.truth[0], rel=1e-12)
    # 10 %: the same bound as for the nominal truth
    assert abs(nu / nu_true - 1) <= 0.10
    assert abs(f_c / f_c_true - 1) <= 0.10


def test_json_has_the_documented_schema(demo):
    context = {"machine", "params_sha256", "c_sha256", "move_m", "reference_peak_speed_m_s",
               "valve_limited_speed_m_s"}
    friction = stdout_json(demo.identification)
    assert set(friction) == {"experiment", "identified", "truth", "gains"} | context
    assert set(friction["identified"]) == set(friction["truth"]) == {"viscous_Ns_per_m",
                                                                     "coulomb_N"}
    for name, result in demo.results.items():
        data = json.loads(json.dumps(stdout_json(result), allow_nan=False))
        assert set(data) == {"experiment", "load_peak_N", "runs"} | context
        assert data["experiment"] == name and data["machine"] == "paper-bench"
        assert data["c_sha256"] == sha256_file(demo.setup.c_dir / "manifest.json")
        assert set(data["runs"]) == set(VARIANTS)
        for run in data["runs"].values():
            assert {"rms_error_m", "max_error_m", "load_stiffness_N_per_m",
                    "velocity_est_rms_m_s", "force_est_rms_N", "saturation_fraction",
                    "end_stop_contact", "gains"} <= set(run)
        assert data["runs"]["proposed"]["end_stop_contact"] is False
    # the paper's linear-filter loop (its law, its gains) reaches the stop at 0 in experiment 2
    # (docs/simulator.md, "What the runs show")
    runs = stdout_json(demo.results["sinusoidal"])["runs"]
    assert runs["paper-linear-filter"]["end_stop_contact"]


def test_report_has_figures_and_one_table_per_experiment(demo):
    text = demo.report.read_text(encoding="utf-8")
    assert demo.report.name == REPORT_NAME
    for name, result in demo.results.items():
        for figure in (f"{name}.png", f"{name}_paper.png"):
            assert f"({name}/{figure})" in text
            assert (demo.report.parent / name / figure).stat().st_size > 10_000
        assert result.spec.title in text
    assert text.count("| variant |") == len(LOAD_EXPERIMENTS)
    for figure in ("parameter_convergence.png", "friction_curve.png"):
        assert (demo.report.parent / "friction-id" / figure).is_file()
    # nothing staged is left behind
    assert not [p for p in demo.report.parent.iterdir() if p.name.startswith(".demo-")]
