"""``hydrosmc demo`` (``make demo``): codegen, build, every experiment, out/report.md.

``--machine DIR`` (``make demo MACHINE=DIR``) runs the machine folder's
experiments on its truth plant with its generated C, report in
``DIR/out/report.md``. The steps are :func:`reports.demo.run_demo`'s; this
module is the command line.
"""
from __future__ import annotations

import argparse
import logging
from pathlib import Path

from design.machine import MachineError
from hydrosmc.arguments import one_line, output_folder
from reports.demo import DemoError, run_demo

LOG = logging.getLogger(__name__)


def configure(parser: argparse.ArgumentParser) -> None:
    """Options of ``hydrosmc demo``."""
    parser.add_argument("--machine", type=Path, default=None, metavar="DIR",
                        help="machine folder (default: the paper's bench)")
    parser.add_argument("--experiments", default=None, metavar="FILE",
                        help="experiments file, or 'paper' (default: the machine's, else the "
                             "paper's)")
    parser.add_argument("--out", type=Path, default=None,
                        help="output folder for report.md and figures (default: out, a "
                             "machine's DIR/out)")
    parser.add_argument("--skip-codegen", action="store_true",
                        help="use the generated C as it is (it must be up to date)")


def run(args: argparse.Namespace) -> int:
    """Entry point of ``hydrosmc demo``; returns the exit status."""
    out = None if args.out is None else output_folder(args.out, "--out")
    experiments = args.experiments
    if experiments == "paper":
        from sim.experiment_file import PAPER_EXPERIMENTS
        experiments = PAPER_EXPERIMENTS
    try:
        report = run_demo(out, args.skip_codegen, machine=args.machine,
                          experiments=experiments).report
    except (DemoError, MachineError) as exc:
        LOG.error("demo stopped: %s (no report written)", one_line(exc))
        LOG.debug("details", exc_info=True)
        return 1
    LOG.info("wrote %s", report)
    return 0
