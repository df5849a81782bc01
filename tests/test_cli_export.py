"""``hydrosmc export``: what it writes, and one line, status 1, for what it refuses."""
from __future__ import annotations

import logging
from pathlib import Path

import pytest
from test_cli_refusals import refused

from codegen.manifest import sha256_file
from codegen.st.law import st_literal
from design import load_params
from hydrosmc.cli import main as hydrosmc

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "mobile_boom" / "datasheet.toml"


def test_export_st_writes_its_folder_and_refuses_one_it_does_not_own(tmp_path, caplog):
    out = tmp_path / "st"
    assert hydrosmc(["export", "st", "--precision", "float", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == [
        "FB_Hydrosmc.st", "FB_HydrosmcInitialState.st", "FB_HydrosmcLaw.st", "hydrosmc.xml",
        "manifest.json"]
    assert " : REAL;" in (out / "FB_HydrosmcLaw.st").read_text()
    assert "enable : BOOL;" in (out / "FB_Hydrosmc.st").read_text()
    assert hydrosmc(["export", "st", "--precision", "float", "--out", str(out)]) == 0
    (out / "notes.txt").write_text("mine")
    refused(caplog, ["export", "st", "--out", str(out)], str(out))
    assert (out / "notes.txt").read_text() == "mine"


def test_export_fmu_refusals_are_one_line(tmp_path, caplog):
    refused(caplog, ["export", "fmu", "--out", str(tmp_path / "c.zip")], "--out", ".fmu")
    refused(caplog, ["export", "fmu", "--plant", "--precision", "float", "--out",
                     str(tmp_path / "p.fmu")], "--plant")
    refused(caplog, ["export", "fmu", "--machine", str(tmp_path / "none"), "--out",
                     str(tmp_path / "c.fmu")], "no such machine folder")
    refused(caplog, ["export", "fmu", "--out", "/dev/null/c.fmu"], "--out")
    assert not list(tmp_path.iterdir())


def test_a_machine_without_its_c_is_refused_with_the_command_that_makes_it(tmp_path, caplog):
    machine = tmp_path / "boom"
    with caplog.at_level(logging.ERROR):
        assert hydrosmc(["machine", "new", str(EXAMPLE), "--out", str(machine)]) == 0
    refused(caplog, ["export", "fmu", "--machine", str(machine), "--out",
                     str(tmp_path / "c.fmu")], f"hydrosmc codegen --machine {machine}")
    assert not (tmp_path / "c.fmu").exists()


@pytest.mark.slow
def test_a_machine_gets_its_own_fmus_and_st(tmp_path, caplog):
    validate_fmu = pytest.importorskip("fmpy.validation", reason="needs FMPy").validate_fmu
    machine = tmp_path / "boom"
    with caplog.at_level(logging.ERROR):
        assert hydrosmc(["machine", "new", str(EXAMPLE), "--out", str(machine)]) == 0
        assert hydrosmc(["codegen", "--machine", str(machine)]) == 0
        for extra, name in (([], "c.fmu"), (["--plant", "--fmi", "2"], "p.fmu")):
            assert hydrosmc(["export", "fmu", *extra, "--machine", str(machine), "--out",
                             str(tmp_path / name)]) == 0
            assert validate_fmu(str(tmp_path / name)) == []
        assert hydrosmc(["export", "st", "--machine", str(machine), "--out",
                         str(tmp_path / "st")]) == 0
    law = (tmp_path / "st" / "FB_HydrosmcLaw.st").read_text()
    assert sha256_file(machine / "params.toml")[:12] in law      # the machine's own law
    # ... and its own wrapper: the guards' bounds from its parameter file
    wrapper = (tmp_path / "st" / "FB_Hydrosmc.st").read_text()
    stroke = st_literal(load_params(machine / "params.toml").stroke, "double")
    assert f"STROKE : LREAL := {stroke};" in wrapper
