"""``hydrosmc codegen``: write the controller C project.

``generated_c/<precision>/`` for the paper's bench (``make codegen``), or
``DIR/generated_c/<precision>/`` for a machine folder (``--machine DIR``,
``make codegen MACHINE=DIR``), from that folder's ``params.toml``.

The output must be a folder codegen owns (absent, empty, or one it wrote:
:func:`codegen.writer.check_output_folder`); any other is refused with one
line before anything is rendered, and left untouched.

Weak gains are refused too, with one line naming the worst point, unless
``--allow-weak-gains``: the default law's loop for the parameter file
unstable, its dominant damping below 0.5, or k_0 too high for the valve
(design.analysis.gain_design; a machine's ``design.toml`` holds the verdict).
The paper's printed gains are the reference variant's (``controller_step_paper``),
run-time gains of the C, and are not what this checks.
"""
from __future__ import annotations

import argparse
import logging
from pathlib import Path

from codegen.emit import PRECISIONS
from codegen.project import check_project, default_out_dir, generate_project, regenerate_command
from codegen.writer import OutputFolderError
from design.machine import MachineError, MachineFolder
from design.parameters import ParameterError

LOG = logging.getLogger(__name__)


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``hydrosmc codegen`` to ``parser``."""
    parser.add_argument("--precision", choices=PRECISIONS, default="double",
                        help="floating type of the generated C (default: double)")
    parser.add_argument("--machine", type=Path, default=None, metavar="DIR",
                        help="machine folder: its params.toml into DIR/generated_c/<precision>")
    parser.add_argument("--params", type=Path, default=None,
                        help="parameter file (default: design/params/paper_bench.toml)")
    parser.add_argument("--out", type=Path, default=None,
                        help="output folder (default: generated_c/<precision>)")
    parser.add_argument("--check", action="store_true",
                        help="only check that the folder matches the current sources")
    parser.add_argument("--allow-weak-gains", action="store_true",
                        help="generate even if the designed loop is unstable or its dominant "
                             "damping is below 0.5 (studies; docs/gain-design.md)")


def weak_gains(args: argparse.Namespace, params: Path | None) -> list[str]:
    """Why the default law's gains for ``params`` are weak (design.analysis.gain_design).

    A machine folder's ``design.toml`` answers if it was written for exactly
    this ``params.toml`` (``hydrosmc design``); otherwise the loop is analysed here.
    """
    import tomllib

    from design.analysis.gain_design import design_gains, params_digest, weak_gain_problems
    from design.parameters import load_params
    if args.machine is not None and params is not None:
        record = MachineFolder(args.machine).design
        if record.is_file():
            try:
                data = tomllib.loads(record.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                data = {}
            if data.get("params_sha256") == params_digest(params.read_text(encoding="utf-8")):
                verdict = data.get("verdict", {})
                return [str(p) for p in verdict.get("problems", [])]
    return weak_gain_problems(design_gains(load_params(params)))


def targets(args: argparse.Namespace) -> tuple[Path, Path | None]:
    """(output folder, parameter file or None for the default) of the arguments."""
    if args.machine is not None:
        if args.params is not None or args.out is not None:
            raise MachineError("--machine takes the machine's params.toml and writes its "
                               "generated_c/: do not combine it with --params or --out")
        machine = MachineFolder.open(args.machine)
        return machine.generated_c(args.precision), machine.params
    out_dir = args.out if args.out is not None else default_out_dir(args.precision)
    return out_dir, args.params


def run(args: argparse.Namespace) -> int:
    """Generate (or with ``--check`` verify) the project; returns the exit status."""
    try:
        out_dir, params = targets(args)
    except MachineError as exc:
        LOG.error("codegen refused: %s", exc)
        return 1
    if args.check:
        problems = check_project(out_dir)
        for problem in problems:
            LOG.error("%s: %s", out_dir, problem)
        if problems:
            LOG.error("%s is stale: run `%s`", out_dir, regenerate_command(out_dir))
            return 1
        LOG.info("%s matches the current sources", out_dir)
        return 0
    try:
        problems = weak_gains(args, params)
    except ParameterError as exc:
        LOG.error("codegen refused: %s", exc)
        return 1
    if problems and not args.allow_weak_gains:
        where = args.machine if args.machine is not None else (params or "the paper's bench")
        LOG.error("codegen refused: weak gains for %s: %s (see `hydrosmc design DIR`; "
                  "--allow-weak-gains to generate anyway)", where, "; ".join(problems))
        return 1
    for problem in problems:
        LOG.warning("weak gains (--allow-weak-gains): %s", problem)
    try:
        folder = generate_project(args.precision, out_dir, params)
    except (ParameterError, OSError) as exc:   # a bad parameter file or output folder
        LOG.error("codegen refused: %s", exc)
        return 1
    except OutputFolderError as exc:    # a folder codegen did not write: never replaced
        LOG.error("codegen refused: --out %s", exc)
        return 1
    LOG.info("generated %s C into %s", args.precision, folder)
    return 0
