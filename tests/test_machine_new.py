"""``hydrosmc machine new`` and a machine folder through the stages: files, ownership,
scaled experiments, its own C, the refusal of C made from other parameters, the JSON."""
from __future__ import annotations

import json
import logging
import math
import subprocess
import sys
from pathlib import Path

import pytest

from design.datasheet import read_datasheet
from design.derived import no_load_speed
from design.machine import OWNED_FILES, MachineFolder
from design.machine_params import params_from_datasheet
from hydrosmc import cli
from sim.experiment_file import load_experiments

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = {p.parent.name: p for p in sorted((ROOT / "examples").glob("*/datasheet.toml"))}
CONSOLE_SCRIPT = Path(sys.executable).with_name("hydrosmc")


def new(datasheet, folder, *extra) -> int:
    return cli.main(["machine", "new", str(datasheet), "--out", str(folder), *extra])


@pytest.fixture(scope="module")
def boom(tmp_path_factory):
    """The mobile boom's machine folder with its generated double C."""
    folder = tmp_path_factory.mktemp("machines") / "boom"
    assert new(EXAMPLES["mobile_boom"], folder) == 0
    assert cli.main(["codegen", "--machine", str(folder)]) == 0
    return folder


@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_machine_new_writes_the_folder(tmp_path, name):
    folder = tmp_path / name
    assert new(EXAMPLES[name], folder) == 0
    assert sorted(p.name for p in folder.iterdir()) == sorted(OWNED_FILES)
    machine = MachineFolder.open(folder)
    readme = machine.readme.read_text(encoding="utf-8")
    for needle in ("push force", "pull force", "no-load speed, extending",
                   "no-load speed, retracting", "hydraulic natural frequency",
                   "valve bandwidth", "What limits the loop"):
        assert needle in readme, needle
    assert machine.name == read_datasheet(EXAMPLES[name]).name


@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_scaled_experiments_follow_the_issue_rules(tmp_path, name):
    """Move over 20 % of the stroke at >= 30 % of the valve-limited speed, sine of 4 %,
    load peaks >= half the datasheet's max force, every run inside the stroke."""
    folder = tmp_path / name
    assert new(EXAMPLES[name], folder) == 0
    ds = read_datasheet(EXAMPLES[name])
    params = params_from_datasheet(ds)
    specs = load_experiments(folder / "experiments.toml")
    move, sine = specs["sine-squared"], specs["sinusoidal"]
    time = [i * 1e-3 for i in range(int(move.duration * 1e3))]
    x, dx, _ = move.reference(time)
    assert max(x) - min(x) == pytest.approx(0.2 * params.stroke, rel=1e-12)
    assert max(abs(v) for v in dx) >= 0.3 * no_load_speed(params, +1) * (1 - 1e-6)
    assert sine.reference.amplitudes == pytest.approx((0.04 * params.stroke,), rel=1e-12)
    for spec in (move, sine):
        assert spec.load.peak >= 0.5 * ds["load.max_force_n"] * (1 - 1e-12)
        assert spec.load.peak <= ds["load.max_force_n"]
    assert specs["friction-id"].kind == "friction-id"


def test_existing_folder_needs_force_and_force_touches_only_owned_files(tmp_path, caplog):
    folder = tmp_path / "press"
    assert new(EXAMPLES["servo_press"], folder) == 0
    (folder / "notes.txt").write_text("mine\n")
    (folder / "generated_c" / "double").mkdir(parents=True)
    (folder / "generated_c" / "double" / "x.c").write_text("/* kept */\n")
    (folder / "params.toml").write_text("# edited by hand\n")
    caplog.clear()
    assert new(EXAMPLES["servo_press"], folder) == 1
    assert "not empty; use --force" in caplog.text
    assert (folder / "params.toml").read_text() == "# edited by hand\n"
    assert new(EXAMPLES["servo_press"], folder, "--force") == 0
    assert (folder / "notes.txt").read_text() == "mine\n"
    assert (folder / "generated_c" / "double" / "x.c").read_text() == "/* kept */\n"
    assert (folder / "params.toml").read_text().startswith("# Design parameters")
    assert not [p for p in folder.iterdir() if p.name.startswith(".")]     # no temporaries left


def test_bad_datasheet_exits_1_with_one_line_per_problem(tmp_path, caplog):
    text = EXAMPLES["paper_bench"].read_text().replace("rod_mm = 10.0", "rod_mm = 16.0")
    text = text.replace("stroke_mm = 470.0", "stroke_mm = 0.47")
    sheet = tmp_path / "bad.toml"
    sheet.write_text(text)
    caplog.set_level(logging.ERROR)
    assert new(sheet, tmp_path / "out") == 1
    lines = [r.getMessage() for r in caplog.records]
    assert any("cylinder.stroke_mm" in line and "a value in m?" in line for line in lines)
    assert all("\n" not in line for line in lines)
    assert not (tmp_path / "out").exists()


@pytest.mark.slow   # a fresh interpreter
def test_bad_datasheet_from_the_console_has_no_traceback(tmp_path):
    sheet = tmp_path / "bad.toml"
    sheet.write_text(EXAMPLES["paper_bench"].read_text().replace("dead_volume_a_ml = 18.7",
                                                                 "dead_volume_a_ml = 0.0187"))
    done = subprocess.run([str(CONSOLE_SCRIPT), "machine", "new", str(sheet), "--out",
                           str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    assert done.returncode == 1
    assert "Traceback" not in done.stderr
    errors = [line for line in done.stderr.splitlines() if line.startswith("ERROR")]
    assert "cylinder.dead_volume_a_ml" in errors[0] and "a value in litres?" in errors[0]


def test_machine_c_is_in_the_machine_folder(boom):
    machine = MachineFolder.open(boom)
    manifest = json.loads((machine.generated_c() / "manifest.json").read_text())
    assert list(manifest["sources"]["params"]) == [str(machine.params.resolve())]
    assert cli.main(["codegen", "--machine", str(boom), "--check"]) == 0


def test_c_of_other_parameters_is_an_error_naming_the_fix(boom, tmp_path, caplog):
    machine = MachineFolder.open(boom)
    caplog.set_level(logging.ERROR)
    # the boom's parameters with the paper's C
    assert cli.main(["sim", "sine-squared", "--params", str(machine.params), "--c-source",
                     "double", "--friction", "0", "0"]) == 1
    assert "was generated from design/params/paper_bench.toml" in caplog.text
    # a loose parameter file and no C for it
    loose = tmp_path / "mine.toml"
    loose.write_text(machine.params.read_text())
    caplog.clear()
    assert cli.main(["sim", "sine-squared", "--params", str(loose)]) == 1
    assert f"`hydrosmc codegen --params {loose} --out {tmp_path / 'mine_c' / 'double'}`" \
        in caplog.text
    # a machine without its C yet, then its parameter file edited after codegen
    edited = tmp_path / "edited"
    assert new(EXAMPLES["servo_press"], edited) == 0
    caplog.clear()
    assert cli.main(["sim", "sine-squared", "--machine", str(edited)]) == 1
    assert f"run `hydrosmc codegen --machine {edited}`" in caplog.text
    assert cli.main(["codegen", "--machine", str(edited)]) == 0
    params = edited / "params.toml"
    params.write_text(params.read_text().replace("coulomb = 100.0", "coulomb = 120.0"))
    caplog.clear()
    assert cli.main(["sim", "sine-squared", "--machine", str(edited)]) == 1
    assert "C of other parameters is never run" in caplog.text
    assert f"`hydrosmc codegen --machine {edited}`" in caplog.text


def test_sim_name_help_says_what_name_does(boom, capsys):
    assert cli.main(["sim", "sine-squared", "--help"]) == 0
    out = capsys.readouterr().out
    assert "Experiment 1 (Fig. 6)" in out and "0.10 m to 0.18 m" in out
    assert cli.main(["sim", "sinusoidal", "--machine", str(boom), "--help"]) == 0
    out = capsys.readouterr().out
    assert "sinusoidal (load" in out and "almost constant load" in out


def test_paper_experiments_outside_the_stroke_are_refused(tmp_path, caplog):
    folder = tmp_path / "press"
    assert new(EXAMPLES["servo_press"], folder) == 0
    caplog.set_level(logging.ERROR)
    assert cli.main(["sim", "sine-squared", "--machine", str(folder), "--experiments", "paper",
                     "--controller", "symbolic", "--friction", "0", "0"]) == 1
    assert "outside the stroke 0 .. 0.15 m" in caplog.text


@pytest.mark.slow   # C loop build and three variants on the boom
def test_machine_json_names_machine_files_and_reference(boom, capsys):
    assert cli.main(["sim", "sine-squared", "--machine", str(boom), "--json",
                     "--friction", "2000", "500"]) == 0
    data = json.loads(capsys.readouterr().out)
    ds = read_datasheet(EXAMPLES["mobile_boom"])
    params = params_from_datasheet(ds)
    assert data["machine"] == "mobile-boom"
    assert len(data["params_sha256"]) == len(data["c_sha256"]) == 64
    assert data["move_m"] == pytest.approx(0.2 * params.stroke, rel=1e-9)
    assert data["valve_limited_speed_m_s"] == pytest.approx(no_load_speed(params, +1), rel=1e-12)
    assert data["reference_peak_speed_m_s"] >= 0.3 * data["valve_limited_speed_m_s"] * (1 - 1e-6)
    for run in data["runs"].values():
        assert 0.0 <= run["saturation_fraction"] <= 1.0
        assert isinstance(run["end_stop_contact"], bool)
        assert set(run["gains"]) == {"k0", "kp", "kv", "L"}
        assert run["gains"]["L"] == pytest.approx(
            (2 * math.pi * ds["load.bandwidth_hz"]) ** 2 * ds["load.max_force_n"]
            / ds["cylinder.moving_mass_kg"], rel=1e-9)
    metrics = json.loads((boom / "out" / "sine-squared" / "metrics.json").read_text())
    for key in ("machine", "params_sha256", "c_sha256", "move_m", "reference_peak_speed_m_s",
                "valve_limited_speed_m_s"):
        assert metrics[key] == data[key], key
    assert (boom / "out" / "sine-squared" / "sine-squared.png").stat().st_size > 10_000
