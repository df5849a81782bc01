"""No ``hydrosmc`` command ends in a traceback on a bad file, path or value.

Each case: exit status 1, exactly one error line, naming the file or option
(and the key), and for the output paths: refused before the run, not after
it. The cases are the ones issue reports found (``piston_area = 1e308``, a
400-digit integer, ``sample_time = 1e300``, arrays nested thousands deep, a
truth file that is not UTF-8, ``substeps = 1000000000``, ``--out /dev/null/x``
after a whole simulation, ``--friction nan nan`` exiting 0) and more of the
same kind.
"""
from __future__ import annotations

import logging
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from design.parameters import DEFAULT_PARAMS_FILE
from hydrosmc import cli
from hydrosmc.cli import main as hydrosmc
from sim.plant.parameters import DEFAULT_TRUTH_FILE

CONSOLE_SCRIPT = Path(sys.executable).with_name("hydrosmc")


def replaced(path: Path, key: str, value: str) -> str:
    """The text of ``path`` with the line ``key = ...`` (unique in the file) replaced."""
    lines = path.read_text(encoding="utf-8").splitlines(keepends=True)
    hits = [i for i, line in enumerate(lines) if line.split("=")[0].strip() == key]
    assert len(hits) == 1, key
    lines[hits[0]] = f"{key} = {value}\n"
    return "".join(lines)


def refused(caplog, argv: list[str], *needles: str) -> str:
    """Run ``hydrosmc argv``: status 1 and one error line containing ``needles``."""
    caplog.clear()
    with caplog.at_level(logging.INFO):
        assert hydrosmc(argv) == 1
    errors = [r.getMessage() for r in caplog.records if r.levelno >= logging.ERROR]
    assert len(errors) == 1, errors
    assert "\n" not in errors[0] and "Traceback" not in caplog.text
    for needle in needles:
        assert needle in errors[0], errors[0]
    return errors[0]


@pytest.fixture
def bad_params(tmp_path):
    """Factory: the design file with one value replaced, written to tmp_path."""
    def make(key: str, value: str) -> str:
        path = tmp_path / f"{key}.toml"
        path.write_text(replaced(DEFAULT_PARAMS_FILE, key, value), encoding="utf-8")
        return str(path)
    return make


@pytest.mark.parametrize("key, value, needle", [
    ("piston_area", "1e308", "cylinder.piston_area = 1e+308 is outside"),
    ("bulk_modulus", "1e308", "cylinder.bulk_modulus = 1e+308 is outside"),
    ("sample_time", "1e300", "sampling.sample_time = 1e+300 is outside"),
    ("piston_area", "9" * 400, "cylinder.piston_area: a 400-digit integer"),
    ("stroke", "[" * 5000 + "]" * 5000, "nested too deeply"),
])
def test_codegen_refuses_a_bad_parameter_file_in_one_line(tmp_path, caplog, bad_params, key,
                                                          value, needle):
    path = bad_params(key, value)
    refused(caplog, ["codegen", "--params", path, "--out", str(tmp_path / "out")], path, needle)
    assert not (tmp_path / "out").exists()


def test_codegen_refuses_a_folder_as_parameter_file(tmp_path, caplog):
    refused(caplog, ["codegen", "--params", str(tmp_path), "--out", str(tmp_path / "out")],
            f"{tmp_path}: cannot read (the path is a folder)")


@pytest.fixture
def no_simulation(monkeypatch):
    """Fail the test if ``hydrosmc sim`` starts an experiment."""
    from hydrosmc.commands import sim

    def started(*args, **kwargs):
        raise AssertionError("the simulation ran before the arguments were checked")
    monkeypatch.setattr(sim, "run_experiment", started)
    monkeypatch.setattr(sim, "make_setup", started)


@pytest.mark.parametrize("argv, needle", [
    (["sim", "friction-id", "--out", "/dev/null/x"],
     "--out /dev/null/x: cannot be created, /dev/null is not a folder"),
    (["sim", "faults", "--out", "/dev/null/x"], "--out /dev/null/x: cannot be created"),
    (["sim", "sinusoidal", "--friction", "nan", "nan"],
     "--friction nan nan: nu = nan is not finite; F_c0 = nan is not finite"),
    (["sim", "sinusoidal", "--friction", "83.3", "-20"], "F_c0 = -20.0 must be >= 0.0"),
    (["sim", "sinusoidal", "--friction", "inf", "20"], "nu = inf is not finite"),
])
def test_sim_checks_its_arguments_before_it_simulates(tmp_path, caplog, no_simulation, argv,
                                                      needle):
    if "--out" not in argv:
        argv = [*argv, "--out", str(tmp_path / "out")]
    refused(caplog, argv, needle)


def test_sim_refuses_an_existing_file_as_output_folder(tmp_path, caplog, no_simulation):
    target = tmp_path / "results"
    target.write_text("mine\n")
    refused(caplog, ["sim", "friction-id", "--out", str(target)], "exists and is not a folder")
    assert target.read_text() == "mine\n"


@pytest.fixture
def bad_truth(tmp_path):
    """Factory: a truth file from raw bytes."""
    def make(content: bytes) -> str:
        path = tmp_path / "truth.toml"
        path.write_bytes(content)
        return str(path)
    return make


def test_sim_names_a_truth_file_that_is_not_utf8(tmp_path, caplog, bad_truth):
    path = bad_truth(b"\xff\xfe" + DEFAULT_TRUTH_FILE.read_bytes())
    refused(caplog, ["sim", "friction-id", "--truth", path, "--out", str(tmp_path / "out")],
            f"{path}: not UTF-8 text")


def test_sim_refuses_a_billion_substeps_instead_of_hanging(tmp_path, caplog, bad_truth):
    text = replaced(DEFAULT_TRUTH_FILE, "min_substeps", "1000000000")
    path = bad_truth(text.encode())
    refused(caplog, ["sim", "friction-id", "--truth", path, "--out", str(tmp_path / "out")],
            path, "integration.min_substeps = 1000000000 is too many")


@pytest.mark.parametrize("option, wrong", [
    ("--truth", DEFAULT_PARAMS_FILE),      # the design file given as truth file
    ("--params", DEFAULT_TRUTH_FILE),      # and the other way round
])
def test_sim_names_a_file_of_the_other_kind(tmp_path, caplog, option, wrong):
    refused(caplog, ["sim", "friction-id", option, str(wrong), "--out", str(tmp_path / "out")],
            str(wrong), "unknown")


@pytest.mark.parametrize("name", ["friction-id", "faults"])
def test_sim_refuses_a_design_file_the_controller_c_was_not_generated_from(
        tmp_path, caplog, bad_params, no_simulation, name):
    """The committed C has the bench's plant compiled in: run against another
    design it would be another machine's controller, silently."""
    other = bad_params("force_gain", "130.0")
    refused(caplog, ["sim", name, "--params", other, "--out", str(tmp_path / "out")],
            "was generated from design/params/paper_bench.toml",
            f"not from the simulated {other}", "hydrosmc codegen --params")


def test_sim_accepts_a_copy_of_the_design_file_the_c_was_generated_from(tmp_path):
    from hydrosmc.commands import sim
    copy = tmp_path / "copy.toml"
    copy.write_bytes(DEFAULT_PARAMS_FILE.read_bytes())
    args = cli.build_parser().parse_args(["sim", "friction-id", "--params", str(copy)])
    # same bytes: the same design, accepted (a mismatch raises)
    sim.resolve_inputs(args.controller, args.params, args.truth, args.c_source, args.machine)


def test_sim_names_a_missing_controller_folder_in_one_line(tmp_path, caplog):
    refused(caplog, ["sim", "friction-id", "--c-source", str(tmp_path / "none"),
                     "--out", str(tmp_path / "out")], str(tmp_path / "none"))


@pytest.mark.parametrize("argv, needle", [
    (["bench", "--out", "/dev/null/x"], "--out /dev/null/x: cannot be created"),
    (["bench", "--out", "."], "--out .: is a folder, expected a file name"),
    (["bench", "--python-seconds", "-1"], "--python-seconds -1.0: must be a finite number"),
    (["bench", "--python-seconds", "nan"], "--python-seconds nan: must be a finite number"),
    (["bench", "--controller-root", "/nonexistent/root"], "--controller-root /nonexistent"),
    (["notebooks", "--timeout", "0"], "--timeout 0.0: must be a finite number above zero"),
    (["notebooks", "--source-dir", "/nonexistent/nb"], "--source-dir /nonexistent/nb: does not"),
    (["notebooks", "--output-dir", "/dev/null/x"], "--output-dir /dev/null/x: cannot be"),
    (["demo", "--out", "/dev/null/x"], "--out /dev/null/x: cannot be created"),
])
def test_bench_notebooks_and_demo_check_their_paths_and_numbers_first(tmp_path, caplog, argv,
                                                                     needle):
    if argv[0] == "bench" and "--out" not in argv:
        argv = [*argv, "--out", str(tmp_path / "bench.json")]
    refused(caplog, argv, needle)


def test_bench_refuses_a_file_as_build_folder(tmp_path, caplog):
    build = tmp_path / "build"
    build.write_text("x\n")
    refused(caplog, ["bench", "--build-dir", str(build), "--out", str(tmp_path / "b.json")],
            f"--build-dir {build}: exists and is not a folder")


@pytest.fixture
def crashing_command(tmp_path, monkeypatch):
    """COMMANDS with one stage ``crash`` that raises an unforeseen error."""
    (tmp_path / "hydrosmc_fake_crash.py").write_text(textwrap.dedent("""
        def configure(parser):
            pass

        def run(args):
            raise ZeroDivisionError("a bug\\nover two lines")
    """))
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(cli, "COMMANDS", {"crash": ("hydrosmc_fake_crash", "crash")})


def test_an_unforeseen_error_is_one_line_and_status_1(crashing_command, caplog):
    message = refused(caplog, ["crash"], "hydrosmc crash failed: ZeroDivisionError: a bug over "
                                         "two lines", "-v for the traceback")
    assert message.count("\n") == 0


def test_verbose_adds_the_traceback_of_an_unforeseen_error(crashing_command, caplog):
    with caplog.at_level(logging.DEBUG):
        assert hydrosmc(["-v", "crash"]) == 1
    assert any(r.exc_info and r.exc_info[0] is ZeroDivisionError for r in caplog.records)


@pytest.mark.slow   # fresh interpreters
@pytest.mark.parametrize("argv", [
    ["codegen", "--out", "/dev/null/x"],
    ["sim", "friction-id", "--out", "/dev/null/x"],
    ["sim", "sinusoidal", "--friction", "nan", "nan"],
])
def test_the_console_script_prints_no_traceback(argv):
    done = subprocess.run([str(CONSOLE_SCRIPT), *argv], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 1
    assert "Traceback" not in done.stderr and done.stdout == ""
    assert len([line for line in done.stderr.splitlines() if line.startswith("ERROR")]) == 1
