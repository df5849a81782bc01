"""hydrosmc campaign: file checks, a 20-run campaign locally, on a Dask LocalCluster,
and resumed after an interruption, all with the same doubles."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from hydrosmc import cli
from sim.campaign import CampaignError, parse_campaign, run_campaign
from sim.campaign.runs import Job, context, run_index, sample_parameters
from sim.campaign.summary import columns, spearman, summarize

pytest.importorskip("pyarrow", reason="campaigns need pyarrow: pip install -e '.[campaign]'")

CAMPAIGN = {
    "experiment": "sine-squared", "runs": 20, "seed": 1, "batch": 5,
    "vary": {"mass_factor": [0.8, 1.3], "friction_factor": [0.5, 2.0],
             "bulk_modulus_factor": [0.7, 1.1], "valve_bandwidth_hz": [40.0, 150.0]},
    "success": {"rms_error_m": 0.003, "saturation_fraction": 0.10},
}
#: what a run's result depends on: everything but its wall time
TIMING = ("run_seconds",)


def _table(store):
    table = store.read()
    return {name: table.column(name).to_pylist() for name in table.column_names
            if name not in TIMING}


@pytest.fixture(scope="module")
def spec():
    return parse_campaign(CAMPAIGN, "test.toml")


@pytest.fixture(scope="module")
def local(spec, tmp_path_factory):
    out = tmp_path_factory.mktemp("local")
    result = run_campaign(spec, out, workers=1)
    return result, _table(result.store)


def test_campaign_file_problems_are_one_line_naming_file_and_key():
    for change, key in (({"vary": {"mass": [1, 2]}}, "vary.mass"),
                        ({"vary": {"mass_factor": [2.0, 1.0]}}, "vary.mass_factor"),
                        ({"runs": 0}, "runs"), ({"colour": 1}, "colour"),
                        ({"success": {"end_stop_contact": True}}, "success.end_stop_contact"),
                        ({"variants": ["nope"]}, "variants")):
        with pytest.raises(CampaignError, match=f"^f.toml: {key}"):
            parse_campaign({**CAMPAIGN, **change}, "f.toml")


def test_cli_refuses_a_bad_file_with_one_line(tmp_path, caplog):
    bad = tmp_path / "bad.toml"
    bad.write_text('experiment = "sine-squared"\n[vary]\nmass = [1, 2]\n')
    assert cli.main(["campaign", str(bad), "--out", str(tmp_path / "out")]) == 1
    assert f"{bad}: vary.mass: unknown parameter" in caplog.text
    assert not (tmp_path / "out").exists()          # nothing half-written
    bad.write_text('experiment = "no-such-run"\n')
    caplog.clear()
    assert cli.main(["campaign", str(bad), "--out", str(tmp_path / "out")]) == 1
    assert f"{bad}: experiment: unknown experiment 'no-such-run'" in caplog.text
    assert not (tmp_path / "out").exists()


def test_runs_are_indexed_and_seeded_independently_of_order(spec):
    assert [run_index(spec, r) for r in (0, 7, 19)] == [(0, 0, 0), (7, 0, 0), (19, 0, 0)]
    first, _ = sample_parameters(spec, 3, 0)
    again, _ = sample_parameters(spec, 3, 0)
    other, _ = sample_parameters(spec, 4, 0)
    assert first == again and first != other
    for name, (low, high) in spec.vary.items():
        assert low <= first[name] <= high


def test_twenty_runs_locally_give_the_report(local, spec, tmp_path):
    result, table = local
    assert result.computed_batches == 4 and len(table["run_id"]) == 20
    assert table["run_id"] == list(range(20))
    assert all(e == "" for e in table["error"])
    # the truth plant really changes per run (run-time values, one library)
    assert len(set(table["rms_error_m"])) == 20
    summary = summarize(spec, columns(result.store.read()))
    assert summary["runs"] == 20 and summary["failed_runs"] == 0
    proposed = summary["variants"]["proposed"]
    assert proposed["rms_error_m"]["p50"] <= proposed["rms_error_m"]["p95"] \
        <= proposed["rms_error_m"]["max"]
    assert set(proposed["sensitivity_rms"]) == set(spec.vary)
    # a finished campaign is never recomputed
    again = run_campaign(spec, result.store.out, workers=2)
    assert again.computed_batches == 0 and again.skipped_batches == 4
    assert _table(again.store) == table


def test_a_run_equals_the_same_truth_plant_run_directly(local, spec):
    """The campaign's row = the loop on ``truth.with_overrides(...)`` with its noise."""
    from dataclasses import replace

    from sim.experiments import loop_inputs
    from sim.metrics import run_metrics

    _, table = local
    ctx = context(Job(spec))
    values, rng = sample_parameters(spec, 5, 0)
    truth = ctx.setup.truth.with_overrides(
        moving_mass_factor=values["mass_factor"], friction_factor=values["friction_factor"],
        bulk_modulus_factor=values["bulk_modulus_factor"],
        valve_frequency_factor=2 * math.pi * values["valve_bandwidth_hz"]
        / ctx.setup.truth.design.valve_natural_frequency)
    inputs = loop_inputs(ctx.setup, ctx.experiment, ctx.setup.gains, (1.0, 1.0, 0.0))
    noise = rng.standard_normal((len(inputs.time), 3)) * np.array(
        [truth.position_noise_volt, truth.pressure_noise_volt, truth.pressure_noise_volt])
    log = ctx.loop("controller_step").run(replace(inputs, truth=truth, noise=noise))
    metrics = run_metrics(log, ctx.experiment.evaluation_start, ctx.setup.params.stroke)
    assert table["rms_error_m"][5] == metrics["rms_error_m"]


def test_an_interrupted_campaign_resumes_to_the_same_results(local, spec, tmp_path):
    _, table = local
    first = run_campaign(spec, tmp_path, workers=1, stop_after=1)
    assert first.computed_batches == 1 and len(first.store.done()) == 1
    rest = run_campaign(spec, tmp_path, workers=2)
    assert rest.computed_batches == 3 and rest.skipped_batches == 1
    assert _table(rest.store) == table


def test_a_folder_of_another_campaign_is_refused(local, spec):
    result, _ = local
    other = parse_campaign({**CAMPAIGN, "seed": 2}, "other.toml")
    with pytest.raises(CampaignError, match="another campaign"):
        run_campaign(other, result.store.out, workers=1)


def test_a_dask_local_cluster_gives_the_local_results_bit_for_bit(local, spec, tmp_path):
    distributed = pytest.importorskip(
        "distributed", reason="the Dask backend needs dask[distributed]: "
                              "pip install -e '.[campaign]'")
    _, table = local
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            result = run_campaign(spec, tmp_path, scheduler=client)
    assert result.backend == "dask" and result.workers == 2
    assert _table(result.store) == table


def test_cli_json_has_the_issue_keys(local, spec, tmp_path, capsys):
    path = tmp_path / "c.toml"
    path.write_text('experiment = "sine-squared"\nruns = 2\nseed = 1\n'
                    '[vary]\nfriction_factor = [0.5, 2.0]\n[success]\nrms_error_m = 0.003\n')
    assert cli.main(["campaign", str(path), "--workers", "1", "--out",
                     str(tmp_path / "out"), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert {"runs", "failed_runs", "wall_seconds", "workers", "variants"} <= set(summary)
    proposed = summary["variants"]["proposed"]
    assert set(proposed["rms_error_m"]) == {"p50", "p95", "max"}
    assert "p95" in proposed["saturation_fraction"] and 0 <= proposed["success_rate"] <= 1
    assert (tmp_path / "out" / "report.md").is_file()
    assert (tmp_path / "out" / "rms_cdf.png").is_file()


def test_spearman_ranks():
    x = np.arange(10.0)
    assert spearman(x, x ** 3) == pytest.approx(1.0)      # monotone: exactly 1 up to rounding
    assert spearman(x, -x) == pytest.approx(-1.0)
    assert math.isnan(spearman(x, np.ones(10)))


def test_a_load_bandwidth_grid_builds_its_own_loop_once(tmp_path):
    """T_L is part of the plant's structure: another value runs on its own library."""
    spec = parse_campaign({"experiment": "sine-squared", "runs": 1, "seed": 4,
                           "grid": {"load_time_constant_s": [0.02]},
                           "success": {"rms_error_m": 0.003}}, "lag.toml")
    result = run_campaign(spec, tmp_path, workers=1)
    table = _table(result.store)
    assert table["error"] == [""] and table["load_time_constant_s"] == [0.02]
    ctx = context(Job(spec))
    lags = {key[1] for key in ctx.loops}
    assert {ctx.setup.truth.load_time_constant, 0.02} <= lags


def test_every_campaign_file_of_the_docs_parses():
    """campaigns/*.toml (docs/robustness.md runs them), the minimal file included."""
    from pathlib import Path

    from sim.campaign import load_campaign

    folder = Path(__file__).resolve().parents[1] / "campaigns"
    files = sorted(folder.glob("*.toml"))
    assert {p.name for p in files} >= {"minimal.toml", "paper_spread.toml"}
    for path in files:
        assert load_campaign(path).total_runs >= 1
    minimal = load_campaign(folder / "minimal.toml")
    assert minimal.runs == 40 and minimal.total_runs == 40 and minimal.variants == ("proposed",)
    assert minimal.success == {"rms_error_m": 0.003, "saturation_fraction": 0.10}
    paper = load_campaign(folder / "paper_spread.toml")
    assert paper.runs >= 1000            # the acceptance campaign: 1000 plants


def test_a_float_variant_runs_the_float_build_paired_with_the_double_one(tmp_path):
    """``"proposed@float"``: the same plants and noise as ``"proposed"`` (paired),
    on the float build's own library; the float row equals that library's loop
    run directly, and it is not the double row."""
    from dataclasses import replace

    from sim.experiments import loop_inputs
    from sim.metrics import run_metrics

    spec = parse_campaign({"experiment": "sine-squared", "runs": 2, "seed": 3, "batch": 4,
                           "variants": ["proposed", "proposed@float"],
                           "vary": {"friction_factor": [0.8, 1.2]},
                           "success": {"rms_error_m": 0.003}}, "float.toml")
    table = _table(run_campaign(spec, tmp_path, workers=1).store)
    assert table["variant"] == ["proposed", "proposed@float"] * 2 and set(table["error"]) == {""}
    assert table["friction_factor"][0] == table["friction_factor"][1]        # paired
    assert table["rms_error_m"][0] != table["rms_error_m"][1]
    ctx = context(Job(spec))
    float_loop = ctx.loop("controller_step", precision="float")
    assert float_loop.build_info.precision == "float"
    values, rng = sample_parameters(spec, 0, 0)
    truth = ctx.setup.truth.with_overrides(friction_factor=values["friction_factor"])
    inputs = loop_inputs(ctx.setup, ctx.experiment, ctx.setup.gains, (1.0, 1.0, 0.0))
    noise = rng.standard_normal((len(inputs.time), 3)) * np.array(
        [truth.position_noise_volt, truth.pressure_noise_volt, truth.pressure_noise_volt])
    log = float_loop.run(replace(inputs, truth=float_loop.check_structure(truth), noise=noise))
    metrics = run_metrics(log, ctx.experiment.evaluation_start, ctx.setup.params.stroke)
    assert table["rms_error_m"][1] == metrics["rms_error_m"]


def test_an_unknown_precision_is_one_line():
    with pytest.raises(CampaignError, match=r"^f.toml: variants: unknown precision 'half'"):
        parse_campaign({**CAMPAIGN, "variants": ["proposed@half"]}, "f.toml")
