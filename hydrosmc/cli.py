"""The ``hydrosmc`` command line: one subcommand per pipeline stage.

Each subcommand lives in its own module of :mod:`hydrosmc.commands` exposing
``configure(parser)`` and ``run(args) -> int``; this file only dispatches,
so a stage can be added without touching the others. The command modules
are imported only when the parser is built, so ``hydrosmc --help`` lists
every stage.

No command ends in a traceback: a refused value (:class:`~hydrosmc.arguments.CommandError`,
a bad parameter file, an output folder codegen does not own) is one line
naming the file or option, exit status 1; anything else that escapes a
command is logged as one line too (``-v`` adds the traceback), exit status 1.
"""
from __future__ import annotations

import argparse
import importlib
import logging
import sys

from codegen.writer import OutputFolderError
from design.parameters import ParameterError

from .arguments import CommandError, one_line

LOG = logging.getLogger(__name__)

# name -> (module, one-line help)
COMMANDS = {
    "machine": ("hydrosmc.commands.machine", "a machine folder from a datasheet"),
    "design": ("hydrosmc.commands.design",
               "design a machine's gains and analyse its sampled loop"),
    "codegen": ("hydrosmc.commands.codegen",
                "generate the PLC-style C controller into generated_c/"),
    "sim": ("hydrosmc.commands.sim", "simulate an experiment on the truth plant"),
    "demo": ("hydrosmc.commands.demo", "codegen, build, every experiment, and out/report.md"),
    "notebooks": ("hydrosmc.commands.notebooks",
                  "execute the derivation notebooks and render HTML"),
    "bench": ("hydrosmc.commands.bench", "benchmark the controller step and the closed loop"),
    "export": ("hydrosmc.commands.export", "the controller as an FMU or as Structured Text"),
    "campaign": ("hydrosmc.commands.campaign",
                 "Monte Carlo / grid campaign over truth plants and controllers"),
}


def build_parser() -> argparse.ArgumentParser:
    """Argument parser with every subcommand."""
    parser = argparse.ArgumentParser(
        prog="hydrosmc",
        description="Observer-based sliding-mode control of a hydraulic cylinder: "
                    "symbolic design, PLC-style C, closed-loop simulation.")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module_name, text) in COMMANDS.items():
        module = importlib.import_module(module_name)
        # a module with ADD_HELP = False answers --help itself (sim: what NAME does)
        sub_parser = sub.add_parser(name, help=text, description=text,
                                    add_help=getattr(module, "ADD_HELP", True))
        module.configure(sub_parser)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``hydrosmc`` console script; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO,
                        format="%(levelname)s %(name)s: %(message)s")
    if args.command is None:
        parser.print_help()
        return 0
    try:
        return int(importlib.import_module(COMMANDS[args.command][0]).run(args) or 0)
    except (CommandError, ParameterError, OutputFolderError) as exc:
        LOG.error("hydrosmc %s: %s", args.command, one_line(exc))
        return 1
    except Exception as exc:    # a bug or an unforeseen input: still one line, status 1
        LOG.error("hydrosmc %s failed: %s: %s (run with -v for the traceback)", args.command,
                  type(exc).__name__, one_line(exc))
        LOG.debug("traceback", exc_info=True)
        return 1


if __name__ == "__main__":
    sys.exit(main())
