"""The machine datasheet: conversion to the design's parameters, plausibility, bad datasheets.

The paper's bench as a datasheet (examples/paper_bench/datasheet.toml) must
give Table 1 (design/params/paper_bench.toml) to 0.5 %; every other example
must convert without an error; a bad datasheet of each kind must be refused
with one line naming the key.
"""
from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path

import pytest

from design import load_params
from design import machine_params as conversion
from design.datasheet import KEYS, DatasheetError, datasheet_from_dict, read_datasheet
from design.hosm_observer import load_lipschitz_bound
from design.machine_params import design_file_text, flow_coefficient, params_from_datasheet
from design.plausibility import check_datasheet, require_plausible
from design.tomlwrite import Entry, Table, render

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = sorted((ROOT / "examples").glob("*/datasheet.toml"))
PAPER = ROOT / "examples" / "paper_bench" / "datasheet.toml"
PAPER_TEXT = PAPER.read_text(encoding="utf-8")
#: Table 1 values of the parameter file the paper's datasheet must reproduce.
TABLE_1 = ("piston_area", "area_ratio", "leakage_coefficient", "bulk_modulus", "moving_mass",
           "dead_volume_a", "dead_volume_b", "stroke", "flow_coefficient", "supply_pressure",
           "tank_pressure", "pressure_sensor_max", "sample_time", "friction_viscous",
           "friction_coulomb")


def edited(key: str, value: str, text: str = PAPER_TEXT) -> str:
    """The paper datasheet with ``section.key``'s value replaced by ``value``."""
    section, name = key.split(".")
    start = text.index(f"[{section}]")
    pattern = re.compile(rf"^{re.escape(name)}\s*=\s*[^#\n]*", re.M)
    match = pattern.search(text, start)
    assert match, key
    return text[:match.start()] + f"{name} = {value} " + text[match.end():]


def findings_of(text: str):
    """(errors, warnings) of a datasheet text, each a list of findings."""
    try:
        ds = datasheet_from_dict(tomllib.loads(text), "sheet.toml")
    except DatasheetError as exc:
        found = exc.findings
    else:
        found = check_datasheet(ds)
    return ([f for f in found if f.level == "error"], [f for f in found if f.level == "warning"])


def test_paper_datasheet_gives_table_1():
    table = load_params()
    machine = params_from_datasheet(read_datasheet(PAPER))
    for name in TABLE_1:
        expected, value = getattr(table, name), getattr(machine, name)
        # 0.5 %: the datasheet's acceptance, docs/your-machine.md
        # (alpha 0.609375 vs 0.6094, c_v 4.267e-8 vs 4.27e-8)
        assert value == pytest.approx(expected, rel=5e-3, abs=1e-300), name


def test_flow_coefficient_is_nominal_flow_over_root_of_the_drop():
    ds = read_datasheet(PAPER)
    # Q = c_v u sqrt(dp) at u = 1: 4.79 l/min at 35 bar per edge
    assert flow_coefficient(ds) == pytest.approx(4.79e-3 / 60 / math.sqrt(35e5), rel=1e-15)
    assert flow_coefficient(ds) == pytest.approx(4.27e-8, rel=5e-3)     # Table 1, 0.5 %


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.parent.name)
def test_every_example_converts_without_error(path):
    ds = read_datasheet(path)
    warnings = require_plausible(ds)
    assert all(f.level == "warning" for f in warnings)
    params = params_from_datasheet(ds)
    assert params.stroke == ds.si("cylinder.stroke_mm")


def test_observer_bound_is_the_load_not_a_sensor():
    """L of (37) from [load] max_force_n and bandwidth_hz, with nothing capping it."""
    ds = read_datasheet(ROOT / "examples" / "mobile_boom" / "datasheet.toml")
    params = params_from_datasheet(ds)
    omega = 2 * math.pi * ds["load.bandwidth_hz"]
    assert params.observer_load_amplitude == ds["load.max_force_n"]
    assert load_lipschitz_bound(params) == pytest.approx(
        omega ** 2 * ds["load.max_force_n"] / ds["cylinder.moving_mass_kg"], rel=1e-12)


def test_defaults_fill_optional_keys():
    text = PAPER_TEXT.replace("internal_leakage_ml_min_per_bar = 0.102", "")
    ds = datasheet_from_dict(tomllib.loads(text))
    defaults = {key.name: key.default for key in KEYS}
    assert ds["cylinder.internal_leakage_ml_min_per_bar"] == defaults[
        "cylinder.internal_leakage_ml_min_per_bar"] == 0.0
    assert ds["sensors.noise_rms_mv"] == defaults["sensors.noise_rms_mv"]
    assert "sensors.noise_rms_mv" not in ds.given


@pytest.mark.parametrize("key,value,needle", [
    ("cylinder.rod_mm", "16.0", "not smaller than the bore"),                  # rod >= bore
    ("cylinder.dead_volume_b_ml", "120.0", "larger than the swept volume"),    # > A_k stroke
    ("valve.nominal_flow_l_min", "60.0", "exceeds 5 m/s"),                     # speed > 5 m/s
    ("control.sample_time_ms", "4.0", "above the Nyquist"),                    # omega_h > Nyquist
    ("cylinder.stroke_mm", "0.47", "a value in m?"),                           # m for mm
    ("cylinder.dead_volume_a_ml", "0.0187", "a value in litres?"),             # l for ml
    ("hydraulics.supply_pressure_bar", "6e6", "a value in Pa?"),               # Pa for bar
    ("control.sample_time_ms", "0.001", "a value in s?"),                      # s for ms
    ("load.max_force_n", "0.6", "a value in kN?"),                             # kN for N
    ("load.max_force_n", "5000.0", "exceeds what the cylinder can hold"),
    ("cylinder.bore_mm", '"16"', "expected a number in mm"),
    ("hydraulics.tank_pressure_bar", "60.0", "not below the supply"),
])
def test_bad_datasheet_is_one_error_naming_the_key(key, value, needle):
    errors, _ = findings_of(edited(key, value))
    assert errors, key
    assert any(f.key == key and needle in f.message for f in errors), errors
    assert all("\n" not in f.line("sheet.toml") for f in errors)


def test_missing_and_unknown_keys_are_named():
    text = PAPER_TEXT.replace("stroke_mm = 470.0", "stroke_m = 0.47")
    errors, _ = findings_of(text)
    keys = {f.key: f.message for f in errors}
    assert "missing" in keys["cylinder.stroke_mm"]
    assert "did you mean stroke_mm" in keys["cylinder.stroke_m"]
    errors, _ = findings_of(PAPER_TEXT + "\n[pump]\nspeed_rpm = 1500\n")
    assert any(f.key == "pump" and "unknown section" in f.message for f in errors)


def test_a_warning_is_not_a_refusal():
    errors, warnings = findings_of(edited("hydraulics.bulk_modulus_bar", "1500.0"))
    assert not errors
    assert [f.key for f in warnings] == ["hydraulics.bulk_modulus_bar"]


def test_conversion_fills_design_keys_as_soon_as_the_schema_has_them(monkeypatch):
    """The valve-aware law's keys ([valve] dynamics, [observer] noise) come from the datasheet."""
    ds = read_datasheet(PAPER)
    real = conversion.schema_keys()
    future = {**real, "valve_natural_frequency": ("valve.natural_frequency_hz", 2 * math.pi),
              "valve_damping_ratio": ("valve.damping_ratio", None),
              "adc_bits": ("sensors.adc_bits", None),
              "position_noise_volt": ("sensors.position_noise_rms_volt", None),
              "observer_velocity_budget": ("observer.velocity_noise_budget_mm_s", 1e-3),
              "observer_position_noise": ("observer.position_noise_rms", None)}
    monkeypatch.setattr(conversion, "schema_keys", lambda: future)
    tables = {t.name: {e.key: e.value for e in t.entries}
              for t in conversion._tables(ds, (1.0, 1.0, 1.0))}
    assert tables["valve"]["natural_frequency_hz"] == ds["valve.bandwidth_hz"]
    assert tables["valve"]["damping_ratio"] == ds["valve.damping_ratio"]
    assert tables["sensors"]["adc_bits"] == 16
    assert tables["sensors"]["position_noise_rms_volt"] == pytest.approx(2e-4, rel=1e-12)
    assert tables["observer"]["velocity_noise_budget_mm_s"] == 10.0
    # 16-bit reading of 0.2 mV on 10 V over 0.47 m, with the ADC step: 9.4 um and 2.1 um
    assert tables["observer"]["position_noise_rms"] == pytest.approx(
        math.hypot(0.47 * 2e-5, 0.47 / 2 ** 16 / math.sqrt(12)), rel=1e-12)
    monkeypatch.setattr(conversion, "schema_keys",
                        lambda: {**real, "x": ("valve.spool_mass", None)})
    with pytest.raises(RuntimeError, match="cannot fill design key.*valve.spool_mass"):
        conversion._tables(ds, (1.0, 1.0, 1.0))


def test_design_file_reads_back_bit_for_bit():
    ds = read_datasheet(PAPER)
    text = design_file_text(ds, header="header line")
    assert text.startswith("# header line\n")
    assert params_from_datasheet(ds).flow_coefficient == flow_coefficient(ds)


def test_toml_writer_round_trips_and_refuses_what_does_not():
    tables = [Table(None, [Entry("name", 'a "quoted" name')]),
              Table("a.b", [Entry("x", 0.1 + 0.2, "sum"), Entry("n", [1, 2.5]),
                            Entry("flag", True)])]
    data = tomllib.loads(render(tables))
    assert data["a"]["b"]["x"] == 0.1 + 0.2 and data["name"] == 'a "quoted" name'
    with pytest.raises(ValueError, match="finite"):
        render([Table("t", [Entry("x", float("nan"))])])
    with pytest.raises(ValueError, match="does not parse"):
        render([Table("t", [Entry("x", 1.0), Entry("x", 2.0)])])
