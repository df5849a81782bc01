"""Checks of command-line values the subcommands share, before any work is done.

Every check raises :class:`CommandError` with one line naming the option and
the value; :func:`hydrosmc.cli.main` logs it and exits with status 1. The
paths are checked before a simulation or a build runs, so a bad ``--out``
costs nothing (it used to fail after the whole run).
"""
from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Sequence

from codegen.safety import parameter_problems


class CommandError(Exception):
    """A command-line value that cannot be used (the message is one line)."""


def one_line(exc: BaseException, limit: int = 1000) -> str:
    """The exception's message on one line, at most ``limit`` characters.

    1000: a message naming four paths (the C-versus-parameters mismatch names
    the C folder, both parameter files and the codegen command that fixes it)
    must keep its last part, the fix, also under a long temporary folder.
    """
    text = " ".join(str(exc).split())
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _nearest_existing(path: Path) -> Path:
    ancestor = path
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    return ancestor


def _creatable(path: Path, option: str) -> None:
    """``path`` does not exist: its nearest existing ancestor must be a writable folder."""
    ancestor = _nearest_existing(path.parent)
    if not ancestor.is_dir():
        raise CommandError(f"{option} {path}: cannot be created, {ancestor} is not a folder")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise CommandError(f"{option} {path}: cannot be created, {ancestor} is not writable")


def output_folder(path: str | Path, option: str = "--out") -> Path:
    """A folder the command may write files into: an existing writable folder, or creatable.

    Nothing is created here (a run that fails later leaves nothing behind).
    """
    path = Path(path).expanduser()
    if path.exists():
        if not path.is_dir():
            raise CommandError(f"{option} {path}: exists and is not a folder")
        if not os.access(path, os.W_OK | os.X_OK):
            raise CommandError(f"{option} {path}: the folder is not writable")
        return path
    _creatable(path, option)
    return path


def output_file(path: str | Path, option: str = "--out") -> Path:
    """A file the command may (over)write: a writable regular file, or creatable."""
    path = Path(path).expanduser()
    if path.exists():
        if path.is_dir():
            raise CommandError(f"{option} {path}: is a folder, expected a file name")
        if not path.is_file():
            raise CommandError(f"{option} {path}: exists and is not a regular file")
        if not os.access(path, os.W_OK):
            raise CommandError(f"{option} {path}: the file is not writable")
        return path
    _creatable(path, option)
    return path


def input_folder(path: str | Path, option: str) -> Path:
    """An existing folder to read from."""
    path = Path(path).expanduser()
    if not path.is_dir():
        what = "does not exist" if not path.exists() else "is not a folder"
        raise CommandError(f"{option} {path}: {what}")
    return path


def positive_finite(value: float, option: str) -> float:
    """``value`` if it is a finite number above zero (seconds, durations)."""
    if not (math.isfinite(value) and value > 0):
        raise CommandError(f"{option} {value!r}: must be a finite number above zero")
    return value


def friction_values(values: Sequence[float], option: str = "--friction") -> tuple[float, float]:
    """``(nu [N s/m], F_c0 [N])`` if the generated wrapper would accept them.

    The rule is the wrapper's own run-time parameter check
    (:func:`codegen.safety.parameter_problems`: finite, not negative, at most
    the parameter limit), so the command refuses exactly what
    ``hydrosmc_set_params`` would.
    """
    nu, coulomb = (float(v) for v in values)
    problems = parameter_problems(("nu", "F_c0"), (nu, coulomb))
    if problems:
        raise CommandError(f"{option} {nu!r} {coulomb!r}: {'; '.join(problems)}")
    return nu, coulomb
