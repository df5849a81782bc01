"""Code generation itself: deterministic, committed output up to date, atomic, manifest."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import casadi as ca
import pytest

from codegen import writer
from codegen.emit import emit_sources
from codegen.floatmode import check_single_precision, to_single_precision
from codegen.manifest import MANIFEST_NAME, REPO_ROOT, check_manifest, read_manifest, sha256_file
from codegen.project import check_project, generate_project, project_functions, render_project
from design.parameters import DEFAULT_PARAMS_FILE
from hydrosmc.cli import main as hydrosmc
from support.codegen import PRECISIONS, committed_dir


@pytest.fixture(scope="module")
def fresh(tmp_path_factory):
    """A fresh `make codegen` of both precisions into a temporary folder."""
    root = tmp_path_factory.mktemp("fresh")
    return {p: generate_project(p, root / p) for p in PRECISIONS}


@pytest.mark.parametrize("precision", PRECISIONS)
def test_committed_generated_c_equals_a_fresh_codegen(precision, fresh):
    """generated_c/<precision> is byte-identical to a fresh run: if this fails,
    run `make codegen` (and `make codegen PRECISION=float`) and commit."""
    committed = {p.name: p.read_bytes() for p in committed_dir(precision).iterdir()}
    regenerated = {p.name: p.read_bytes() for p in fresh[precision].iterdir()}
    assert sorted(committed) == sorted(regenerated)
    differing = sorted(name for name in committed if committed[name] != regenerated[name])
    assert not differing, f"stale: {differing}; run `make codegen PRECISION={precision}`"


@pytest.mark.parametrize("precision", PRECISIONS)
def test_codegen_is_deterministic(precision, fresh):
    """Two runs in one process, and the earlier one in a separate folder, agree byte for byte."""
    again = render_project(precision)
    assert again == {p.name: p.read_bytes() for p in fresh[precision].iterdir()}
    assert not any(b"/tmp" in content or b"pytest" in content for content in again.values())


def test_every_design_function_is_generated(design):
    """Each casadi.Function of the Design has its .c/.h pair and manifest record."""
    manifest = read_manifest(committed_dir("double"))
    for name in design.functions():
        assert f"hydrosmc_{name}.c" in manifest["files"]
        assert f"hydrosmc_{name}.h" in manifest["files"]
        assert manifest["functions"][name]["symbol"] == f"hydrosmc_{name}"
    assert {"hydrosmc.h", "hydrosmc.c"} <= set(manifest["files"])


def test_manifest_records_inputs_recipe_and_files():
    """casadi version, sha256 of the parameter file, the recipe to render the
    project again, and the sha256 of every generated file, checked against the
    files themselves."""
    folder = committed_dir("double")
    manifest = read_manifest(folder)
    assert manifest["casadi_version"] == ca.__version__
    assert manifest["sources"] == {"params": {
        "design/params/paper_bench.toml": sha256_file(DEFAULT_PARAMS_FILE)}}
    assert manifest["project"] == {"precision": "double",
                                   "params": "design/params/paper_bench.toml"}
    for name, digest in manifest["files"].items():
        assert sha256_file(folder / name) == digest
    assert set(manifest["files"]) == {p.name for p in folder.iterdir()} - {MANIFEST_NAME}
    assert check_manifest(folder) == []
    assert check_project(folder) == []


def test_manifest_check_names_each_problem(tmp_path, fresh):
    """Edited, missing and extra files are each reported by name."""
    folder = tmp_path / "copy"
    folder.mkdir()
    for path in fresh["double"].iterdir():
        (folder / path.name).write_bytes(path.read_bytes())
    (folder / "hydrosmc.c").write_text("/* edited */\n")
    (folder / "hydrosmc_force_loop.h").unlink()
    (folder / "notes.txt").write_text("x\n")
    problems = "\n".join(check_manifest(folder))
    assert "hydrosmc.c was modified" in problems
    assert "hydrosmc_force_loop.h is missing" in problems
    assert "notes.txt is not listed" in problems
    (folder / MANIFEST_NAME).unlink()
    assert "missing" in check_manifest(folder)[0]


def _copy_of_the_stages(tmp_path):
    """design/ and codegen/ copied into ``tmp_path`` (a repository root of their own)."""
    for package in ("design", "codegen"):
        shutil.copytree(REPO_ROOT / package, tmp_path / package,
                        ignore=shutil.ignore_patterns("__pycache__"))
    return tmp_path


def _check_with(root, folder) -> list[str]:
    """check_project(folder) in a fresh interpreter that imports the stages from ``root``."""
    code = ("import json, sys; from codegen.project import check_project; "
            "print(json.dumps(check_project(sys.argv[1])))")
    done = subprocess.run([sys.executable, "-c", code, str(folder)], capture_output=True,
                          text=True, cwd=root, env={**os.environ, "PYTHONPATH": str(root)},
                          timeout=300)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


@pytest.mark.slow
def test_a_docstring_edit_needs_no_codegen_but_a_changed_law_does(tmp_path, fresh):
    """Staleness is decided by the emitted C, not by the Python's text: with a
    docstring of design/controller.py edited the committed folder is still
    fresh; with one constant of the law changed it is stale, naming the files."""
    root = _copy_of_the_stages(tmp_path / "repo")
    folder = root / "generated"
    shutil.copytree(fresh["double"], folder)
    controller = root / "design" / "controller.py"
    text = controller.read_text(encoding="utf-8")
    edited = text.replace('"""The controller step of the paper (Fig. 5),',
                          '"""The paper\'s controller step (docstring edited by a test),', 1)
    assert edited != text
    controller.write_text(edited, encoding="utf-8")
    assert _check_with(root, folder) == []
    law = root / "design" / "cascade.py"
    text = law.read_text(encoding="utf-8")
    assert text.count("k0 * (") >= 1, "the test's edit point moved: pick another constant"
    law.write_text(text.replace("k0 * (", "1.5 * k0 * (", 1), encoding="utf-8")
    problems = _check_with(root, folder)
    assert any("hydrosmc_controller_step.c differs" in p for p in problems), problems


def test_a_changed_parameter_file_makes_the_project_stale(tmp_path):
    """A project generated from a parameter file is stale once the file changes."""
    params = tmp_path / "bench.toml"
    params.write_text(DEFAULT_PARAMS_FILE.read_text(encoding="utf-8"), encoding="utf-8")
    folder = generate_project("double", tmp_path / "gen", params)
    assert check_project(folder) == []
    params.write_text(params.read_text(encoding="utf-8").replace(
        "force_gain = 125.0", "force_gain = 130.0"), encoding="utf-8")
    problems = check_project(folder)
    assert any("params source" in p and "changed since generation" in p for p in problems)


def owned(files: dict) -> dict:
    """``files`` with the manifest that lists them (every generated tree carries one)."""
    listing = {name: writer.sha256_bytes(content) for name, content in files.items()}
    return {**files, MANIFEST_NAME: json.dumps({"files": listing}).encode()}


def dead_pid() -> int:
    """The pid of a process that has exited (a killed run's temporary carries such a pid)."""
    done = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)
    return int(done.stdout)


class _FailingFiles(dict):
    """A file mapping that raises while the third file is written."""

    def __getitem__(self, name):
        if name == sorted(self)[2]:
            raise OSError("disk full (simulated)")
        return super().__getitem__(name)


def test_interrupted_write_leaves_the_previous_folder(tmp_path):
    """An exception mid-write keeps the old folder intact and leaves no temporary."""
    out = tmp_path / "out"
    before = owned({"a.c": b"old a\n", "b.c": b"old b\n"})
    writer.write_tree_atomically(before, out)
    with pytest.raises(OSError, match="disk full"):
        writer.write_tree_atomically(_FailingFiles(owned({f"{n}.c": b"new\n" for n in "abcd"})),
                                     out)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_leftovers_of_a_killed_run_are_removed(tmp_path):
    """A run killed between the two renames leaves .out.old-*; the next run cleans up
    and writes exactly the new files (nothing stale survives)."""
    out = tmp_path / "out"
    pid = dead_pid()
    (tmp_path / f".out.old-{pid}").mkdir()
    (tmp_path / f".out.tmp-{pid}").mkdir()
    writer.write_tree_atomically(owned({"x.c": b"1\n"}), out)
    writer.write_tree_atomically(owned({"y.c": b"2\n"}), out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST_NAME, "y.c"]


def test_swap_uses_rename(tmp_path, monkeypatch):
    """The new folder appears by os.rename of a complete temporary folder."""
    renames = []
    real_rename = os.rename

    def spy(source, target):
        renames.append((os.path.basename(source), os.path.basename(target),
                        sorted(os.listdir(source))))
        real_rename(source, target)
    monkeypatch.setattr(writer.os, "rename", spy)
    out = tmp_path / "out"
    writer.write_tree_atomically(owned({"a.c": b"1\n"}), out)
    writer.write_tree_atomically(owned({"a.c": b"2\n", "b.c": b"3\n"}), out)
    assert renames[-1][1] == "out" and renames[-1][2] == ["a.c", "b.c", MANIFEST_NAME]
    assert renames[-2][0] == "out"


@pytest.mark.parametrize("source, expected", [
    ("w[1]=6.0940000000000005e-01;", "w[1]=6.0940000000000005e-01f;"),
    ("w[3]=545200000.;", "w[3]=545200000.f;"),
    ("a=.5; b=1e-3; c=2;", "a=.5f; b=1e-3f; c=2;"),
    ("w[2]=sqrt(w[2]); w[4]=pow(w[4],w[5]);", "w[2]=sqrtf(w[2]); w[4]=powf(w[4],w[5]);"),
    ("return fmax(x, y);", "return fmaxf(x, y);"),
    ("w=casadi_fmax(w,1.);", "w=casadi_fmax(w,1.f);"),
    ("/* CasADi 3.8.2. sqrt(2.0) */ x=0.;", "/* CasADi 3.8.2. sqrt(2.0) */ x=0.f;"),
    ('const char* s = "1.5 sqrt(x)";', 'const char* s = "1.5 sqrt(x)";'),
    ("a01=w[12]; x=1.5f;", "a01=w[12]; x=1.5f;"),
])
def test_float_conversion_rewrites_literals_and_calls(source, expected):
    """Literals get f, math calls their float variant; comments, strings,
    identifiers, integers and already-float literals stay as they are."""
    assert to_single_precision(source) == expected


def test_float_conversion_refuses_to_leave_double_behind():
    """A `double` type in code cannot be converted safely: refuse."""
    with pytest.raises(ValueError, match="double"):
        to_single_precision("double x = 1;")
    assert check_single_precision("float x = 1.f; /* double */") == []


def test_emit_prefixes_every_exported_symbol():
    """Files and exported functions carry the prefix; unknown precision refused."""
    x = ca.SX.sym("x")
    sources = emit_sources([ca.Function("twice", [x], [2 * x])], prefix="truth_")
    assert sorted(sources) == ["truth_twice.c", "truth_twice.h"]
    assert b"int32_t truth_twice(" in sources["truth_twice.c"]
    assert b"truth_twice_SZ_W" in sources["truth_twice.h"]
    with pytest.raises(ValueError, match="precision"):
        emit_sources([], precision="half")


def test_cli_writes_and_checks(tmp_path):
    """`hydrosmc codegen --out DIR` writes a fresh folder; `--check` passes on it and
    fails (exit 1) once a generated file is edited."""
    out = tmp_path / "float"
    assert hydrosmc(["codegen", "--precision", "float", "--out", str(out)]) == 0
    assert json.loads((out / MANIFEST_NAME).read_text())["precision"] == "float"
    assert hydrosmc(["codegen", "--precision", "float", "--out", str(out), "--check"]) == 0
    (out / "hydrosmc.h").write_text("/* edited */\n")
    assert hydrosmc(["codegen", "--precision", "float", "--out", str(out), "--check"]) == 1


def test_project_functions_include_the_initial_state(design, params):
    """The wrapper's start-up state is generated from design.controller.initial_state."""
    from design.controller import initial_state
    functions = {f.name(): f for f in project_functions(design)}
    state = functions["controller_initial_state"](0.123)
    assert list(map(float, ca.vec(state).full().ravel())) == list(initial_state(params, 0.123))
