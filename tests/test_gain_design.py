"""The gain design of a machine (``hydrosmc design``) and the refusal of weak gains at codegen.

Fast: the analysis of the designed loop (design.analysis.gain_design) on the
paper's bench and the refusal of a loop the analysis shows weak. The
closed-loop acceptance of the designed gains on the example machines is
tests/test_machine_acceptance.py (slow).
"""
from __future__ import annotations

import dataclasses
import logging
import math
import tomllib
from pathlib import Path

import pytest

from design.analysis.gain_design import MIN_DAMPING, design_gains, weak_gain_problems
from design.controller import DEFAULT_LAW, law_gains
from design.gain_rules import valve_aware_design
from hydrosmc import cli

ROOT = Path(__file__).resolve().parent.parent
PAPER_PARAMS = ROOT / "design" / "params" / "paper_bench.toml"


def test_bench_design_is_well_damped_and_names_what_limits_it(params):
    d = design_gains(params)
    assert weak_gain_problems(d) == []
    assert all(p.stable for p in d.points)
    assert min(p.dominant_damping for p in d.points) >= MIN_DAMPING
    # 3 stroke points x 2 flow directions x (no friction, sliding)
    assert len(d.points) == 12
    assert {p.direction for p in d.points} == {1, -1}
    assert d.limited_by.startswith("the valve")    # 1/(2T) = 152 < omega_h,min/4 = 181 1/s
    assert d.gains["k0"] == pytest.approx(valve_aware_design(params).force_gain, rel=0)


def test_k0_too_high_for_the_valve_is_weak(params):
    gains = law_gains(params, DEFAULT_LAW).copy()
    gains[0] *= 3.0                                 # k0 = 3/(2T)
    problems = weak_gain_problems(design_gains(params, gains))
    assert any("too high for the valve" in p for p in problems), problems


def fast_valve_params(tmp_path: Path) -> Path:
    """The bench with a 300 Hz valve, beyond the rules' reach (docs/cascade.md: zeta < 0)."""
    text = PAPER_PARAMS.read_text(encoding="utf-8").replace(
        "natural_frequency_hz = 80.0", "natural_frequency_hz = 300.0")
    assert "natural_frequency_hz = 300.0" in text
    path = tmp_path / "fast_valve.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_codegen_refuses_weak_gains_in_one_line_unless_allowed(tmp_path, caplog):
    path = fast_valve_params(tmp_path)
    out = tmp_path / "c"
    with caplog.at_level(logging.ERROR):
        assert cli.main(["codegen", "--params", str(path), "--out", str(out)]) == 1
    errors = [r.getMessage() for r in caplog.records if r.levelno >= logging.ERROR]
    assert len(errors) == 1 and "weak gains" in errors[0] and "x_p =" in errors[0], errors
    assert "\n" not in errors[0]
    assert not out.exists()                         # nothing half-written
    assert cli.main(["codegen", "--params", str(path), "--out", str(out),
                     "--allow-weak-gains"]) == 0
    assert (out / "manifest.json").is_file()


def test_design_writes_gains_and_verdict_for_its_params(tmp_path):
    folder = tmp_path / "bench"
    assert cli.main(["machine", "new", str(ROOT / "examples/paper_bench/datasheet.toml"),
                     "--out", str(folder)]) == 0
    record = tomllib.loads((folder / "design.toml").read_text(encoding="utf-8"))
    assert record["verdict"]["weak"] is False
    assert record["verdict"]["dominant_damping"] >= MIN_DAMPING
    report = (folder / "design.md").read_text(encoding="utf-8")
    for needle in ("bandwidth:", "limited by:", "dominant damping", "margins", "predicted noise"):
        assert needle in report, needle
    # a changed params.toml is not judged by the old verdict: codegen analyses it again
    params = folder / "params.toml"
    params.write_text(params.read_text(encoding="utf-8").replace(
        "natural_frequency_hz = 80.0", "natural_frequency_hz = 300.0"), encoding="utf-8")
    assert cli.main(["codegen", "--machine", str(folder)]) == 1
    assert cli.main(["design", str(folder)]) == 0   # warns, writes the new verdict
    record = tomllib.loads((folder / "design.toml").read_text(encoding="utf-8"))
    assert record["verdict"]["weak"] is True and record["verdict"]["problems"]


def test_velocity_gain_rule_drops_kv_for_a_valve_near_the_oil_column(params):
    """(R3): 2 m k0 on the bench (phi_h = -151 deg); 0 for a valve near its oil column."""
    d = valve_aware_design(params)
    assert d.velocity_gain == pytest.approx(2 * params.moving_mass * d.force_gain)
    slow_column = dataclasses.replace(params, valve_natural_frequency=2 * math.pi * 150.0)
    near = valve_aware_design(slow_column)
    assert near.acceleration_factor < 1.5 and near.velocity_gain == 0.0


GAIN_PAGE = (ROOT / "docs" / "gain-design.md").read_text(encoding="utf-8")


@pytest.mark.parametrize("folder", ["paper_bench", "servo_press", "mobile_boom",
                                    "excavator_boom"])
def test_gain_page_rows_are_the_designed_gains(folder):
    """docs/gain-design.md's example table: k0, kp, kv, L are what the datasheet gives."""
    from design.datasheet import read_datasheet
    from design.machine_params import params_from_datasheet
    ds = read_datasheet(ROOT / "examples" / folder / "datasheet.toml")
    d = valve_aware_design(params_from_datasheet(ds))
    row = next(line for line in GAIN_PAGE.splitlines() if line.startswith(f"| {ds.name} | "))
    cells = [c.strip() for c in row.split("|")[2:6]]
    # the table shows 3-4 significant digits: 0.5 % covers the rounding
    for shown, value in zip(cells, (d.force_gain, d.position_gain, d.velocity_gain,
                                    d.lipschitz), strict=True):
        assert float(shown) == pytest.approx(value, rel=5e-3, abs=1e-12), (folder, shown)
