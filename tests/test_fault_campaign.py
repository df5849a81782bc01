"""The fault campaign in closed loop: the generated wrapper against the truth plant.

The fault campaign's acceptance, scenario by scenario (sim/fault_scenarios/, each
with its healthy twin): every fault flagged, the piston within 10 mm of
its healthy twin until the flag and held within 10 mm after it (while the
fault is present), u = 0 and enable = 0 on every flag of a class that says
so, electrical range faults flagged in the sample they appear, missed
cycles within 10 ms, no reference scenario touching an end stop; and no
flag at all in a healthy run of any experiment, nor in 100 runs of
experiment 1 with other sensor noise.
"""
from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from cbuild.binding import load_library
from codegen.safety import RECOVERY_SAMPLES, STATUS_BITS
from design.controller import VARIANT_MODES
from hydrosmc.cli import main as hydrosmc
from reports.fault_report import (
    DEVIATION_LIMIT,
    SOFT_LIMIT_TAG,
    TRAVEL_LIMIT,
    acceptance,
    write_campaign_report,
)
from sim.closed_loop import run_closed_loop
from sim.controllers import CController, WrapperController
from sim.experiments import experiment_spec, loop_inputs
from sim.fault_injection import Injector
from sim.fault_loop import run_fault_loop
from sim.fault_plant import build_fault_plant
from sim.fault_scenario import Scenario
from sim.faults import (
    CAMPAIGN_DIR,
    FLAG_MASK,
    campaign_files,
    run_campaign,
    run_scenario,
    startup_end,
)

#: Noise seeds of the false-alarm test of experiment 1 (the requirement: 100).
FALSE_ALARM_SEEDS = 100
#: Electrical range faults: flagged in the sample they appear [s].
SAME_SAMPLE = 0.0
#: Missed cycles: flagged within [s] (the requirement).
MISSED_CYCLE_LIMIT = 10e-3


@pytest.fixture(scope="module")
def library():
    return load_library("double")


@pytest.fixture(scope="module")
def campaign(symbolic_setup, library):
    """The shipped campaign, run once: metrics by scenario file stem."""
    runs = run_campaign(campaign_files(), symbolic_setup, library)
    return {run.scenario.source.rsplit("/", 1)[-1].removesuffix(".toml"): run for run in runs}


@pytest.mark.slow   # the whole campaign: 48 scenarios and their twins, 4 min of closed loop
def test_every_fault_is_flagged_in_time_and_the_piston_held(campaign):
    """Flagged; deviation from the healthy twin until the flag <= 10 mm (but
    the soft-limit scenarios, whose reference is valid until then); travel
    after the flag <= 10 mm while the fault is present; safe outputs from
    the flag on."""
    for name, run in campaign.items():
        m = run.metrics
        if m["fault_start_s"] is None:
            continue
        assert m["first_flag_s"] is not None and not m["false_alarm"], name
        if SOFT_LIMIT_TAG not in m["tags"]:
            assert m["deviation_at_flag_m"] <= DEVIATION_LIMIT, (name, m)
        assert m["travel_while_faulty_m"] <= TRAVEL_LIMIT, (name, m)
        assert m["safe_after_flag"], name
    assert not any(v for v in acceptance(list(campaign.values())).values() if isinstance(v, list))


@pytest.mark.slow   # the whole campaign (shared with the test above)
def test_electrical_faults_in_the_same_sample_missed_cycles_within_10_ms(campaign):
    """A reading at a rail is flagged by its range bit in the sample it
    appears; a missed cycle is flagged (bridged or a timing fault) within 10 ms."""
    for name, bit in (("x_p-wire-break", "POSITION_RANGE"), ("x_p-short", "POSITION_RANGE"),
                      ("p_A-short", "PRESSURE_A_RANGE")):
        m = campaign[name].metrics
        assert m["detection_time_s"] == SAME_SAMPLE and bit in m["first_flags"], (name, m)
    for name, run in campaign.items():
        if run.metrics["fault_class"] == "cycle":
            assert run.metrics["detection_time_s"] <= MISSED_CYCLE_LIMIT, name
    assert "TIMING" in {n for _, names in campaign["cycle-every-second"].metrics["status_history"]
                        for n in names}                 # the second missed cycle is a fault


@pytest.mark.slow   # the whole campaign (shared)
def test_reference_faults_never_touch_an_end_stop_and_healthy_runs_never_flag(campaign):
    for name, run in campaign.items():
        m = run.metrics
        if m["fault_class"] == "reference":
            assert not m["end_stop_contact"], name
        if m["fault_class"] == "healthy":
            assert m["first_flag_s"] is None and m["healthy_twin_flags"] == 0, name
            assert m["end_stop_contact"] is False, name


@pytest.mark.slow   # writes the report of the whole campaign (shared)
def test_the_report_has_a_figure_per_class_and_the_json_every_field(campaign, tmp_path):
    data = write_campaign_report(list(campaign.values()), tmp_path)
    classes = {run.metrics["fault_class"] for run in campaign.values()} - {"healthy"}
    assert sorted(p.name for p in tmp_path.glob("*.png")) == sorted(f"faults-{c}.png"
                                                                      for c in classes)
    assert len(data["scenarios"]) == len(campaign)
    assert (tmp_path / "campaign.md").read_text().count("\n") == len(campaign) + 2


@pytest.mark.slow   # 100 runs of experiment 1, one minute of closed loop
def test_no_false_alarm_over_100_noise_seeds_of_experiment_1(symbolic_setup, library):
    """Experiment 1 through the wrapper with 100 other seeds of the sensor
    noise: not one flag after the start-up recovery (false-alarm rate 0)."""
    plant = build_fault_plant(symbolic_setup.truth)
    spec = experiment_spec("sine-squared", symbolic_setup.params.stroke)
    inputs = loop_inputs(symbolic_setup, spec, symbolic_setup.gains, VARIANT_MODES["proposed"])
    injector = Injector(Scenario(name="healthy", experiment="sine-squared"),
                        symbolic_setup.params)
    flagged = []
    for seed in range(FALSE_ALARM_SEEDS):
        log = run_fault_loop(plant, symbolic_setup.truth,
                             WrapperController(library, symbolic_setup.gains,
                                               spec.start_position),
                             inputs, injector, noise_seed=seed)
        after = np.arange(len(log.time)) >= startup_end(log)
        if np.any((log.status[after] & FLAG_MASK) != 0):
            flagged.append(seed)
        assert startup_end(log) == RECOVERY_SAMPLES       # the start-up hold, then control
    assert flagged == []


def test_one_scenario_through_the_cli_prints_the_fields_of_the_campaign_json(tmp_path, capsys):
    """``hydrosmc sim faults --scenario FILE --json``: one JSON object with the
    fields the campaign JSON lists; the wire break is flagged at its first sample."""
    path = CAMPAIGN_DIR / "x_p-wire-break.toml"
    assert hydrosmc(["sim", "faults", "--scenario", str(path), "--json",
                     "--out", str(tmp_path)]) == 0
    data = json.loads(capsys.readouterr().out)
    for key in ("scenario", "fault_start_s", "first_flag_s", "first_flags", "deviation_at_flag_m",
                "travel_after_flag_m", "max_error_after_fault_m", "end_stop_contact",
                "max_contact_speed_m_s", "safe_after_flag", "status_history"):
        assert key in data, key
    assert data["first_flag_s"] == data["fault_start_s"] and data["safe_after_flag"]
    assert "POSITION_RANGE" in data["first_flags"]
    assert (tmp_path / "faults-x_p.png").is_file()


def test_a_healthy_run_through_the_wrapper_is_the_raw_step_after_the_start_up(symbolic_setup,
                                                                            library):
    """Experiment 2 through the wrapper equals the raw generated controller_step
    started as the wrapper starts (the observer at the first reading holding the
    measured force, u = 0 for the recovery samples), bit for bit, with no flag:
    the guards never act on a healthy run."""
    spec = replace(experiment_spec("sinusoidal", symbolic_setup.params.stroke), duration=3.0)
    gains = symbolic_setup.gains
    inputs = loop_inputs(symbolic_setup, spec, gains, VARIANT_MODES["proposed"])
    wrapped = WrapperController(library, gains, spec.start_position)
    through_wrapper = run_closed_loop(symbolic_setup.plant, wrapped, inputs)
    raw = run_closed_loop(symbolic_setup.plant, StartedLikeTheWrapper(library, symbolic_setup),
                          inputs)
    assert np.array_equal(through_wrapper.x_truth, raw.x_truth)
    assert np.array_equal(through_wrapper.u, raw.u)
    assert not np.any(np.array(wrapped.status[RECOVERY_SAMPLES:]) & FLAG_MASK)


class StartedLikeTheWrapper:
    """The raw generated controller_step, with the wrapper's start-up restart and hold."""

    name = "raw"

    def __init__(self, library, setup):
        self.step = CController(library.function("controller_step"))
        self.params = setup.params
        self.calls = 0

    def __call__(self, meas, ref, state, gains, modes):
        p = self.params
        if self.calls == 0:
            state = np.array([meas[0], 0.0, 0.0, 0.0, meas[0], 0.0])
            state[2] = -(p.piston_area * (meas[1] - p.area_ratio * meas[2])) / p.moving_mass
        out = list(self.step(meas, ref, state, gains, modes))
        if self.calls < RECOVERY_SAMPLES:
            out[0] = 0.0
        self.calls += 1
        return tuple(out)


@pytest.mark.slow   # the cycle scenarios and their twins with the float build, ~15 s
def test_the_float_build_catches_missed_cycles_in_closed_loop(symbolic_setup):
    """The float wrapper (a PLC with a single-precision FPU) against the truth
    plant on every cycle scenario: flagged within 10 ms, the piston held within
    the travel bound, safe outputs from the flag on. (Before the cycle counter,
    float never flagged a missed cycle: its timing check compared times.)"""
    float_library = load_library("float")
    plant = build_fault_plant(symbolic_setup.truth)
    cycle_files = [path for path in campaign_files() if path.stem.startswith("cycle-")]
    assert len(cycle_files) >= 4
    for path in cycle_files:
        m = run_scenario(path, symbolic_setup, float_library, plant).metrics
        assert m["fault_class"] == "cycle", path.stem
        assert m["detection_time_s"] is not None, path.stem
        assert m["detection_time_s"] <= MISSED_CYCLE_LIMIT, (path.stem, m)
        assert m["travel_while_faulty_m"] <= TRAVEL_LIMIT, (path.stem, m)
        assert m["safe_after_flag"] and not m["end_stop_contact"], path.stem


def test_a_dropout_is_flagged_at_once_and_recovers_by_the_rule(symbolic_setup, library):
    """All readings NaN for 50 ms in closed loop (``x_p-dropout``, what a
    fieldbus delivers): flagged in its first sample (SENSOR_NOT_FINITE) with
    u = 0 and enable = 0 throughout; then exactly RECOVERY_SAMPLES valid
    samples of u = 0 with enable = 1 (RECOVERING). By then the reference has
    moved on by more than the jump bound, so REFERENCE holds the piston
    (u = 0, enable = 1) rather than let it catch up in a jump: it stays within
    1 mm to the end of the run (measured 0.53 mm: the piston moving at 0.1 m/s
    stops, then the hydraulic lock yields to experiment 1's changing load)."""
    run = run_scenario(CAMPAIGN_DIR / "x_p-dropout.toml", symbolic_setup, library)
    log = run.log
    bit = {name: 1 << STATUS_BITS[name][0] for name in
           ("SENSOR_NOT_FINITE", "RECOVERING", "REFERENCE")}
    k0 = int(np.argmax(log.time >= 2.0 - 1e-12))
    k1 = int(np.argmax(log.time >= 2.05 - 1e-12))
    assert run.metrics["detection_time_s"] == 0.0
    assert np.all(log.status[k0:k1] & bit["SENSOR_NOT_FINITE"])
    assert np.all(log.u[k0:k1] == 0.0) and np.all(log.enable[k0:k1] == 0)
    hold = slice(k1, k1 + RECOVERY_SAMPLES)
    assert np.all(log.status[hold] & bit["RECOVERING"]) and np.all(log.enable[hold] == 1)
    assert not np.any(log.status[hold] & bit["SENSOR_NOT_FINITE"])
    after = slice(k1 + RECOVERY_SAMPLES, None)
    assert not np.any(log.status[after] & bit["RECOVERING"])      # the hold ended at 20
    assert np.all(log.status[after] & bit["REFERENCE"]) and np.all(log.u[k0:] == 0.0)
    assert np.all(log.enable[after] == 1)
    assert np.abs(log.position[k0:] - log.position[k0]).max() < 1e-3
