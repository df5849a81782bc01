"""``hydrosmc codegen``: write the controller C project.

``generated_c/<precision>/`` for the paper's bench (``make codegen``), or
``DIR/generated_c/<precision>/`` for a machine folder (``--machine DIR``,
``make codegen MACHINE=DIR``), from that folder's ``params.toml``.

The output must be a folder codegen owns (absent, empty, or one it wrote:
:func:`codegen.writer.check_output_folder`); any other is refused with one
line before anything is rendered, and left untouched.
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
        folder = generate_project(args.precision, out_dir, params)
    except (ParameterError, OSError) as exc:   # a bad parameter file or output folder
        LOG.error("codegen refused: %s", exc)
        return 1
    except OutputFolderError as exc:    # a folder codegen did not write: never replaced
        LOG.error("codegen refused: --out %s", exc)
        return 1
    LOG.info("generated %s C into %s", args.precision, folder)
    return 0
