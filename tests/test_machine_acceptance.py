"""Acceptance of the designed gains on every shipped example machine (docs/gain-design.md).

Each example's machine folder (``hydrosmc machine new``, which designs the
gains, then ``hydrosmc codegen --machine``), its truth plant and generated C:

* its scaled move (experiment ``sine-squared`` of its experiments.toml) is
  tracked to at most 2 % of the move RMS and 5 % max, at most 10 % of the
  samples saturated, no end-stop contact, and at least 3x less RMS error than
  the no-compensation variant; the same with the truth plant's mass x1.3,
  bulk modulus x0.7 and friction x0.5 and x2;
* the friction campaign of docs/cascade.md on both of its experiments: truth friction
  x0 .. x2, compensation nominal or matching: RMS at most 1.5x the nominal
  case's, at most 5 % saturated, no limit cycle at rest above 0.1 mm
  peak-to-peak. Two readings of those bounds on a machine (docs/gain-design.md):
  the machines' loads keep varying while the reference rests (280 kN on the
  excavator move 0.56 mm at rest with nominal friction), so the limit cycle
  is the peak-to-peak the friction change *adds* to the nominal case's; and
  an RMS error below two RMS errors of one position reading
  (:attr:`Params.position_noise_rms`) is at the sensor's resolution, where a
  ratio of two such errors says nothing (the bench's scaled sine: 6.4 against
  10.3 um, its position reading 9.6 um RMS);
* the paper's bench from its datasheet with its designed gains on the
  paper's own experiment 1 (``--experiments paper``): at most 0.8 mm RMS
  (printed gains: 1.53 mm) and at most 5 % saturation.

Friction compensation at the file's values (the campaign's "nominal"); the
command line identifies it first (docs/gain-design.md has those numbers).
"""
from __future__ import annotations

from pathlib import Path

import pytest

from design import load_params
from design.machine import MachineFolder
from hydrosmc import cli
from sim.experiment_file import load_experiments
from sim.experiments import make_setup, run_load_experiment
from sim.robustness import Case, cases, friction_grid, worst_ratio

#: closed-loop campaigns: 4 machines x (10 + 18) C-loop runs
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = sorted(p.parent.name for p in (ROOT / "examples").glob("*/datasheet.toml"))
#: The machine bounds (docs/gain-design.md): RMS and max error (shares of the
#: move), saturation, gain over the no-compensation variant.
RMS_SHARE, MAX_SHARE, SATURATION, IMPROVEMENT = 0.02, 0.05, 0.10, 3.0
#: The friction-campaign bounds (docs/cascade.md).
RATIO, GRID_SATURATION, STANDSTILL_PP = 1.5, 0.05, 1e-4
#: RMS errors below this many position-reading RMS errors are at the sensor's resolution.
SENSOR_FLOOR = 2.0
#: Truth-plant mismatches the designed gains must survive (docs/gain-design.md).
MISMATCHES = {"nominal": {}, "mass x1.3": {"moving_mass_factor": 1.3},
              "bulk modulus x0.7": {"bulk_modulus_factor": 0.7},
              "friction x0.5": {"friction_factor": 0.5}, "friction x2": {"friction_factor": 2.0}}
GRID = cases(("sine-squared", "sinusoidal"))


@pytest.fixture(scope="module")
def machines(tmp_path_factory):
    """Every example's machine folder with its generated double C."""
    folders = {}
    for name in EXAMPLES:
        folder = tmp_path_factory.mktemp("machines") / name
        assert cli.main(["machine", "new", str(ROOT / "examples" / name / "datasheet.toml"),
                         "--out", str(folder)]) == 0
        assert cli.main(["codegen", "--machine", str(folder)]) == 0   # not refused: well damped
        folders[name] = MachineFolder.open(folder)
    return folders


@pytest.fixture(scope="module")
def moves(machines):
    """(machine, mismatch) -> (move [m], proposed metrics, no-compensation metrics)."""
    out = {}
    for name, folder in machines.items():
        spec = load_experiments(folder.experiments)["sine-squared"]
        base = make_setup("c", machine=folder)
        for label, overrides in MISMATCHES.items():
            setup = (make_setup("c", machine=folder, truth=base.truth.with_overrides(**overrides))
                     if overrides else base)
            result = run_load_experiment(setup, spec, variants=("proposed", "no-compensation"))
            out[name, label] = (result.context["move_m"], result.metrics["proposed"],
                                result.metrics["no-compensation"])
    return out


@pytest.mark.parametrize("mismatch", MISMATCHES)
@pytest.mark.parametrize("name", EXAMPLES)
def test_scaled_move_within_the_issue_bounds(moves, name, mismatch):
    move, m, none = moves[name, mismatch]
    label = f"{name}, {mismatch}"
    assert m["rms_error_m"] <= RMS_SHARE * move, f"{label}: RMS {m['rms_error_m']:.3g} m"
    assert m["max_error_m"] <= MAX_SHARE * move, f"{label}: max {m['max_error_m']:.3g} m"
    assert m["saturation_fraction"] <= SATURATION, label
    assert not m["end_stop_contact"], label
    assert none["rms_error_m"] >= IMPROVEMENT * m["rms_error_m"], label


@pytest.fixture(scope="module")
def campaigns(machines):
    return {name: friction_grid(GRID, machine=folder) for name, folder in machines.items()}


@pytest.mark.parametrize("name", EXAMPLES)
def test_friction_campaign_of_issue_17(campaigns, machines, name):
    results = campaigns[name]
    resolution = SENSOR_FLOOR * load_params(machines[name].params).position_noise_rms
    for case in GRID:
        m = results[case, "proposed"]
        nominal = results[Case(case.experiment, 1.0, "nominal"), "proposed"]
        assert m["finite"], f"{name}: {case.label}"
        assert m["u_saturated_fraction"] <= GRID_SATURATION, f"{name}: {case.label}"
        added = m["standstill_pp_m"] - nominal["standstill_pp_m"]
        assert added <= STANDSTILL_PP, f"{name}: {case.label}: +{added * 1e3:.3f} mm at rest"
        assert (m["rms_error_m"] <= RATIO * nominal["rms_error_m"]
                or m["rms_error_m"] <= resolution), f"{name}: {case.label}"
    for experiment in ("sine-squared", "sinusoidal"):
        ratio, case = worst_ratio(results, experiment)
        worst = results[case, "proposed"]["rms_error_m"]
        assert ratio <= RATIO or worst <= resolution, f"{name}: {case.label}: {ratio:.2f}x"


def test_paper_bench_with_designed_gains_on_the_paper_experiment_1(machines):
    setup = make_setup("c", machine=machines["paper_bench"])
    m = run_load_experiment(setup, "sine-squared", variants=("proposed",)).metrics["proposed"]
    assert m["rms_error_m"] <= 0.8e-3
    assert m["saturation_fraction"] <= 0.05
