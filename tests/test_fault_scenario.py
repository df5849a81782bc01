"""Scenario files (sim/fault_scenario.py): the format, the shipped campaign, refusals.

A scenario file names a base experiment and its faults; every problem is
one line naming the file and the key. The shipped campaign
(sim/fault_scenarios/) must cover every target and every kind, with at
least 30 fault scenarios and a healthy run of every experiment.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from design import load_params
from hydrosmc.cli import main as hydrosmc
from sim.experiments import EXPERIMENTS
from sim.fault_injection import Injector, fault_window
from sim.fault_scenario import (
    KINDS,
    TARGETS,
    ScenarioError,
    load_scenario,
    scenario_from_dict,
    si_value,
)
from sim.faults import CAMPAIGN_DIR, campaign_files

PARAMS = load_params()
SCENARIOS = [load_scenario(path) for path in campaign_files()]


def test_the_shipped_campaign_covers_every_class_and_kind():
    """At least 30 fault scenarios; every target and every kind at least once;
    a healthy run (no [[fault]]) of every experiment."""
    faulty = [s for s in SCENARIOS if s.faults]
    assert len(faulty) >= 30
    assert {f.target for s in faulty for f in s.faults} == set(TARGETS)
    assert {f.kind for s in faulty for f in s.faults} == set(KINDS)
    assert {s.experiment for s in SCENARIOS if not s.faults} == set(EXPERIMENTS)
    assert len({s.name for s in SCENARIOS}) == len(SCENARIOS)           # names are unique
    assert all(s.description for s in SCENARIOS)


def test_the_campaign_is_package_data():
    """pyproject ships the scenario files with the sim package."""
    text = (CAMPAIGN_DIR.parent.parent / "pyproject.toml").read_text(encoding="utf-8")
    assert '"fault_scenarios/*.toml"' in text


def test_scaled_values_mean_the_same_on_any_machine():
    """full_scale 0 of x_p is the transducer's 0 V (-overtravel); supply 0.5
    half the supply; stroke 1 the stroke."""
    data = {"name": "s", "experiment": "sine-squared", "fault": [
        {"target": "x_p", "kind": "constant", "start_s": 1.0, "value": 0.0, "scale": "full_scale"},
        {"target": "p_A", "kind": "constant", "start_s": 1.0, "value": 0.5, "scale": "supply"},
        {"target": "reference", "kind": "constant", "start_s": 1.0, "value": 1.0,
         "scale": "stroke"}]}
    faults = scenario_from_dict(data).faults
    assert si_value(faults[0], PARAMS) == -PARAMS.position_overtravel
    assert si_value(faults[1], PARAMS) == 0.5 * PARAMS.supply_pressure
    assert si_value(faults[2], PARAMS) == PARAMS.stroke


def test_fault_windows_and_kinds_act_as_documented():
    """A one-sample spike without duration; a square wave offset half of each
    period; a drift growing by its rate; freeze holding the first value."""
    data = {"name": "s", "experiment": "sine-squared", "seed": 3, "fault": [
        {"target": "x_p", "kind": "jump", "start_s": 0.01, "value": 0.001},
        {"target": "p_A", "kind": "square", "start_s": 0.0, "value": 1e5, "period_s": 0.004},
        {"target": "p_B", "kind": "drift", "start_s": 0.0, "value": 1e5},
        {"target": "reference", "kind": "freeze", "start_s": 0.0, "duration_s": 0.003}]}
    scenario = scenario_from_dict(data)
    tau = PARAMS.sample_time
    assert fault_window(scenario.faults[0], tau) == (10, 11)
    injector = Injector(scenario, PARAMS)
    base = np.array([0.1, 2e6, 3e6])
    values = np.array([injector.transducer_inputs(k, base) for k in range(12)])
    assert values[10, 0] == 0.101 and values[9, 0] == values[11, 0] == 0.1
    np.testing.assert_array_equal(values[:4, 1] - 2e6, [1e5, 1e5, 0.0, 0.0])
    assert values[5, 2] - 3e6 == pytest.approx(5 * tau * 1e5)
    refs = [injector.reference(k, np.array([0.1 + k, 1.0, 2.0])) for k in range(5)]
    assert [r[0] for r in refs] == [0.1, 0.1, 0.1, 3.1, 4.1] and refs[1][1] == 0.0


@pytest.mark.parametrize("fault, message", [
    ({"target": "x_q", "kind": "constant", "start_s": 1.0, "value": 0.0}, "target = 'x_q'"),
    ({"target": "x_p", "kind": "skip", "start_s": 1.0, "value": 2}, "does not apply"),
    ({"target": "x_p", "kind": "constant", "start_s": 1.0}, "value missing"),
    ({"target": "x_p", "kind": "freeze", "start_s": 1.0, "value": 1.0}, "takes no value"),
    ({"target": "x_p", "kind": "square", "start_s": 1.0, "value": 1.0}, "needs period_s"),
    ({"target": "x_p", "kind": "offset", "start_s": -1.0, "value": 1.0}, "at least 0"),
    ({"target": "x_p", "kind": "offset", "start_s": 1.0, "value": math.inf}, "finite"),
    ({"target": "cycle", "kind": "skip", "start_s": 1.0, "value": 1.5}, "integer"),
    ({"target": "x_p", "kind": "offset", "start_s": 1.0, "value": 1.0, "scale": "km"}, "scale"),
    ({"target": "x_p", "kind": "offset", "start_s": 1.0, "value": 1.0, "colour": 1}, "unknown key"),
    ({"target": "x_p", "kind": "noise", "start_s": 1.0, "value": -1.0}, "negative"),
    ({"target": "spool", "kind": "stuck", "start_s": 1.0, "value": "open"}, "\"hold\""),
])
def test_a_bad_fault_is_refused_naming_the_file_and_the_key(tmp_path, fault, message):
    """The file, the fault's index and what is wrong, one line, exit status 1."""
    lines = ['name = "bad"', 'experiment = "sine-squared"', "[[fault]]"]
    for key, value in fault.items():
        text = ("inf" if value == math.inf else repr(value).replace("'", '"')
                if not isinstance(value, str) else f'"{value}"')
        lines.append(f"{key} = {text}")
    path = tmp_path / "bad.toml"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    with pytest.raises(ScenarioError, match=message) as error:
        load_scenario(path)
    assert str(path) in str(error.value) and "fault[0]" in str(error.value)
    assert "\n" not in str(error.value)
    assert hydrosmc(["sim", "faults", "--scenario", str(path), "--out", str(tmp_path / "o")]) == 1
    assert not (tmp_path / "o").exists()


def test_a_missing_scenario_file_is_one_line(tmp_path, caplog):
    assert hydrosmc(["sim", "faults", "--scenario", str(tmp_path / "none.toml")]) == 1
    assert "cannot read" in caplog.text and "Traceback" not in caplog.text
