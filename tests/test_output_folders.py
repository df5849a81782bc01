"""Generated folders replace only what code generation owns: no user file is ever lost.

``codegen.writer`` swaps a whole folder, so it may only replace a folder that
is absent, empty, or one whose manifest lists everything in it. Every test
that refuses also checks that the refused path is byte for byte as before.
The demo's publishing step follows the same rule for ``out/<experiment>/``
and ``out/report.md``.
"""
from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
from pathlib import Path

import pytest

from codegen import project, writer
from codegen.emit import generate
from codegen.manifest import MANIFEST_NAME
from codegen.writer import OutputFolderError, check_output_folder, write_tree_atomically
from hydrosmc.cli import main as hydrosmc
from reports.demo import REPORT_TITLE, DemoError, check_replaceable


def owned(files: dict) -> dict:
    """``files`` plus the manifest listing them."""
    listing = {name: writer.sha256_bytes(content) for name, content in files.items()}
    return {**files, MANIFEST_NAME: json.dumps({"files": listing}).encode()}


def snapshot(path: Path) -> dict:
    """Every entry below ``path`` -> its bytes (None for folders), to show nothing changed."""
    if path.is_file():
        return {".": path.read_bytes()}
    return {str(p.relative_to(path)): (None if p.is_dir() else p.read_bytes())
            for p in sorted(path.rglob("*"))}


@pytest.fixture
def user_folder(tmp_path):
    """A folder of a user's: a file and a sub-folder with a file."""
    folder = tmp_path / "mine"
    (folder / "sub").mkdir(parents=True)
    (folder / "notes.txt").write_text("keep me\n")
    (folder / "sub" / "data.csv").write_text("1,2\n")
    return folder


def test_a_user_folder_is_refused_and_left_as_it_was(user_folder):
    before = snapshot(user_folder)
    with pytest.raises(OutputFolderError, match="no manifest.json"):
        write_tree_atomically(owned({"a.c": b"1\n"}), user_folder)
    assert snapshot(user_folder) == before
    assert sorted(p.name for p in user_folder.parent.iterdir()) == ["mine"]  # no temporary


def test_a_regular_file_is_refused_and_kept(tmp_path):
    target = tmp_path / "report.txt"
    target.write_text("important\n")
    with pytest.raises(OutputFolderError, match="not a folder"):
        write_tree_atomically(owned({"a.c": b"1\n"}), target)
    assert target.read_text() == "important\n"


@pytest.mark.parametrize("below", ["/dev/null/x", "FILE/x/y"])
def test_a_path_below_a_file_is_refused(tmp_path, below):
    (tmp_path / "FILE").write_text("x\n")
    target = Path(below) if below.startswith("/") else tmp_path / below
    with pytest.raises(OutputFolderError, match="is not a folder"):
        check_output_folder(target)
    assert (tmp_path / "FILE").read_text() == "x\n"


def test_an_owned_folder_with_a_foreign_file_or_folder_is_refused(tmp_path):
    out = tmp_path / "out"
    write_tree_atomically(owned({"a.c": b"1\n"}), out)
    (out / "mine.txt").write_text("mine\n")
    before = snapshot(out)
    with pytest.raises(OutputFolderError, match="mine.txt, which its manifest.json does not list"):
        write_tree_atomically(owned({"a.c": b"2\n"}), out)
    assert snapshot(out) == before
    (out / "mine.txt").unlink()
    (out / "extra").mkdir()
    with pytest.raises(OutputFolderError, match="extra/, which"):
        write_tree_atomically(owned({"a.c": b"2\n"}), out)
    assert (out / "a.c").read_bytes() == b"1\n"


def test_a_listed_name_that_is_a_link_is_refused(tmp_path):
    """A link named like a generated file is not a file codegen wrote."""
    out = tmp_path / "out"
    write_tree_atomically(owned({"a.c": b"1\n"}), out)
    (tmp_path / "elsewhere.c").write_text("x\n")
    (out / "a.c").unlink()
    (out / "a.c").symlink_to(tmp_path / "elsewhere.c")
    with pytest.raises(OutputFolderError, match="holds a.c, which"):
        check_output_folder(out)


def test_absent_empty_and_owned_folders_are_written(tmp_path):
    fresh = tmp_path / "new" / "deeper" / "out"          # parents are created
    write_tree_atomically(owned({"a.c": b"1\n"}), fresh)
    assert (fresh / "a.c").read_bytes() == b"1\n"
    empty = tmp_path / "empty"
    empty.mkdir()
    write_tree_atomically(owned({"b.c": b"2\n"}), empty)
    assert sorted(p.name for p in empty.iterdir()) == ["b.c", MANIFEST_NAME]
    write_tree_atomically(owned({"c.c": b"3\n"}), empty)    # its own folder, replaced
    assert sorted(p.name for p in empty.iterdir()) == ["c.c", MANIFEST_NAME]


def test_an_edited_generated_file_is_replaced_with_a_warning(tmp_path, caplog):
    out = tmp_path / "out"
    write_tree_atomically(owned({"a.c": b"1\n"}), out)
    (out / "a.c").write_bytes(b"hand edit\n")
    with caplog.at_level(logging.WARNING, logger="codegen.writer"):
        write_tree_atomically(owned({"a.c": b"2\n"}), out)
    assert (out / "a.c").read_bytes() == b"2\n"
    assert "edited since generation: a.c" in caplog.text


def test_a_link_to_an_owned_folder_replaces_the_target_and_keeps_the_link(tmp_path):
    target = tmp_path / "real"
    write_tree_atomically(owned({"a.c": b"1\n"}), target)
    link = tmp_path / "link"
    link.symlink_to(target)
    write_tree_atomically(owned({"a.c": b"2\n"}), link)
    assert link.is_symlink() and (target / "a.c").read_bytes() == b"2\n"


def test_every_written_tree_carries_the_manifest_that_owns_it(tmp_path):
    with pytest.raises(ValueError, match="needs its manifest.json"):
        write_tree_atomically({"a.c": b"1\n"}, tmp_path / "out")
    unlisted = {**owned({"a.c": b"1\n"}), "b.c": b"2\n"}
    with pytest.raises(ValueError, match=r"does not list \['b.c'\]"):
        write_tree_atomically(unlisted, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_leftovers_of_live_processes_and_user_folders_are_kept(tmp_path):
    """Only ``.out.tmp-<pid>``/``.out.old-<pid>`` of dead processes holding files are removed."""
    live = os.getppid()                              # the process that started pytest
    done = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)
    dead = int(done.stdout)
    kept = [tmp_path / f".out.tmp-{live}", tmp_path / ".out.old-mine",
            tmp_path / f".out.old-{dead}"]
    for folder in kept:
        folder.mkdir()
    (kept[2] / "sub").mkdir()                        # not what the writer leaves: a user's
    removed = tmp_path / f".out.tmp-{dead}"
    removed.mkdir()
    (removed / "a.c").write_bytes(b"half\n")
    write_tree_atomically(owned({"a.c": b"1\n"}), tmp_path / "out")
    assert all(folder.is_dir() for folder in kept)
    assert not removed.exists()


def test_build_caches_through_generate_keep_working(tmp_path):
    """codegen.emit.generate (the truth plant's build folders) writes and rewrites its own."""
    import casadi as ca
    x = ca.SX.sym("x")
    folder = tmp_path / "build" / "truth_c"
    generate([ca.Function("twice", [x], [2 * x], ["x"], ["y"])], folder, prefix="t_")
    generate([ca.Function("thrice", [x], [3 * x], ["x"], ["y"])], folder, prefix="t_")
    assert sorted(p.name for p in folder.iterdir()) == [MANIFEST_NAME, "t_thrice.c",
                                                       "t_thrice.h"]


def test_codegen_cli_refuses_a_user_folder_before_rendering(user_folder, caplog, monkeypatch):
    """One line, status 1, the folder untouched, and no seconds spent rendering first."""
    def no_rendering(*args, **kwargs):
        raise AssertionError("rendered before the output folder was checked")
    monkeypatch.setattr(project, "render_project", no_rendering)
    before = snapshot(user_folder)
    assert hydrosmc(["codegen", "--out", str(user_folder)]) == 1
    errors = [r for r in caplog.records if r.levelno >= logging.ERROR]
    assert len(errors) == 1 and "\n" not in errors[0].getMessage()
    assert str(user_folder) in errors[0].getMessage()
    assert snapshot(user_folder) == before


@pytest.mark.parametrize("kind", ["file", "below-file"])
def test_codegen_cli_refuses_a_file_and_a_path_below_one(tmp_path, caplog, kind):
    existing = tmp_path / "existing"
    existing.write_text("data\n")
    out = existing if kind == "file" else existing / "x"
    assert hydrosmc(["codegen", "--out", str(out)]) == 1
    assert "codegen refused: --out" in caplog.text and "Traceback" not in caplog.text
    assert existing.read_text() == "data\n"


# --- the demo's output -------------------------------------------------------------


def test_the_demo_replaces_only_its_own_folders_and_report(tmp_path):
    out = tmp_path / "out"
    names = ("friction-id", "sine-squared", "sinusoidal")   # the folders it publishes
    check_replaceable(out, names)                                   # nothing there yet
    (out / "sine-squared").mkdir(parents=True)
    (out / "sine-squared" / "metrics.json").write_text("{}\n")
    (out / "sine-squared" / "sine-squared.png").write_bytes(b"png")
    (out / "report.md").write_text(REPORT_TITLE + "\n\nold\n")
    check_replaceable(out, names)                                   # what an earlier demo wrote
    (out / "sine-squared" / "notes.txt").write_text("mine\n")
    with pytest.raises(DemoError, match="notes.txt, which the demo did not write"):
        check_replaceable(out, names)
    (out / "sine-squared" / "notes.txt").unlink()
    (out / "report.md").write_text("# my own report\n")
    with pytest.raises(DemoError, match="not a report the demo wrote"):
        check_replaceable(out, names)


def test_the_demo_cli_refuses_a_user_folder_before_running(tmp_path, caplog):
    out = tmp_path / "out"
    (out / "friction-id" / "raw").mkdir(parents=True)
    before = snapshot(out)
    assert hydrosmc(["demo", "--out", str(out), "--skip-codegen"]) == 1
    assert "friction-id holds raw" in caplog.text
    assert snapshot(out) == before
