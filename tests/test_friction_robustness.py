"""The loop must not need friction to be stable: the paper's experiments on truth plants
without friction up to twice the file's, generated C in the loop.

Acceptance of the default controller (sim/robustness.py runs the campaign):
on experiment 1 and experiment 2, for truth friction x0, x0.25, x0.5, x1 and
x2, with the friction compensation at the parameter file's nominal values or
matching the truth,

* RMS tracking error at most 1.5x that of the nominal case (x1, nominal);
* at most 5 % saturated samples;
* no limit cycle at standstill larger than 0.1 mm peak-to-peak;

and on experiment 1 the velocity estimate within 15 mm/s RMS, the load
estimate within 2.8 % of the load peak whenever the compensation matches
the truth (with mismatched compensation the observer reports the friction
difference as load, by design). The paper's law with its printed gains is
run alongside: its collapse at low friction is what the default law fixes.
"""
from __future__ import annotations

import pytest

from sim.experiments import experiment_spec
from sim.robustness import FRICTION_FACTORS, Case, cases, friction_grid, worst_ratio

#: every test here reads one campaign: 18 runs per law on five truth plants (C builds)
pytestmark = pytest.mark.slow

EXPERIMENTS = ("sine-squared", "sinusoidal")
CASES = cases(EXPERIMENTS)
#: Acceptance bounds of the friction campaign (docs/cascade.md quotes them).
RATIO, SATURATION, STANDSTILL_PP, VELOCITY_RMS, LOAD_SHARE = 1.5, 0.05, 1e-4, 15e-3, 0.028


@pytest.fixture(scope="module")
def campaign():
    return friction_grid(CASES, variants=("proposed", "paper"))


def load_peak(experiment: str, stroke: float) -> float:
    return experiment_spec(experiment, stroke).load.peak


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.label)
def test_no_saturation_and_no_limit_cycle_at_standstill(campaign, case):
    metrics = campaign[case, "proposed"]
    assert metrics["u_saturated_fraction"] <= SATURATION
    assert metrics["standstill_pp_m"] <= STANDSTILL_PP
    assert metrics["finite"]


@pytest.mark.parametrize("experiment", EXPERIMENTS)
def test_rms_error_within_1_5x_of_the_nominal_case(campaign, experiment):
    ratio, case = worst_ratio(campaign, experiment)
    assert ratio <= RATIO, f"{case.label}: {ratio:.2f}x the nominal case's RMS error"


@pytest.mark.parametrize("case", [c for c in CASES if c.experiment == "sine-squared"],
                         ids=lambda c: c.label)
def test_estimates_on_experiment_1(campaign, params, case):
    metrics = campaign[case, "proposed"]
    assert metrics["velocity_est_rms_m_s"] <= VELOCITY_RMS
    if case.compensation == "matching" or case.friction_factor == 1.0:
        assert metrics["force_est_rms_N"] <= LOAD_SHARE * load_peak(case.experiment,
                                                                     params.stroke)


def test_the_paper_loop_collapses_where_the_default_one_does_not(campaign):
    """Today's loop (paper's law and gains) on the smooth cylinder: saturated
    most of the time and tens of times the default loop's error; the default
    loop at most 1.5x its own nominal everywhere on experiment 1."""
    smooth = Case("sine-squared", FRICTION_FACTORS[0], "matching")
    paper, default = campaign[smooth, "paper"], campaign[smooth, "proposed"]
    assert paper["u_saturated_fraction"] > 0.5
    assert paper["rms_error_m"] > 100 * default["rms_error_m"]
