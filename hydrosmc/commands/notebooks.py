"""``hydrosmc notebooks`` (``make notebooks``): execute the derivation notebooks, render HTML.

The work is :func:`reports.notebooks.build_notebooks`'s; this module is the command line.
"""
from __future__ import annotations

import argparse
import logging
from pathlib import Path

from design.machine import MachineError, MachineFolder
from hydrosmc.arguments import input_folder, output_folder, positive_finite
from reports.mathjax import MathJaxMissing
from reports.notebooks import (
    DEFAULT_CELL_TIMEOUT,
    DEFAULT_OUTPUT_DIR,
    NOTEBOOK_DIR,
    build_notebooks,
    notebook_sources,
)

log = logging.getLogger(__name__)


def configure(parser: argparse.ArgumentParser) -> None:
    """Options of ``hydrosmc notebooks``."""
    parser.add_argument("--machine", type=Path, default=None, metavar="DIR",
                        help="derive everything for a machine folder (HTML in DIR/out/notebooks)")
    parser.add_argument("--output-dir", type=Path, default=None,
                        help=f"where the executed .ipynb and .html go (default: "
                             f"{DEFAULT_OUTPUT_DIR}, a machine's DIR/out/notebooks)")
    parser.add_argument("--only", action="append", default=[], metavar="NAME",
                        help="run only notebooks whose file name contains NAME (repeatable)")
    parser.add_argument("--no-html", action="store_true", help="skip the HTML rendering")
    parser.add_argument("--source-dir", type=Path, default=NOTEBOOK_DIR,
                        help="directory of the NN_name.py notebooks (default: notebooks)")
    parser.add_argument("--timeout", type=float, default=DEFAULT_CELL_TIMEOUT,
                        help="seconds allowed per cell (default: %(default)s)")


def run(args: argparse.Namespace) -> int:
    """Execute the selected notebooks; 0 if every cell ran, 1 otherwise."""
    source_dir = input_folder(args.source_dir, "--source-dir")
    timeout = positive_finite(args.timeout, "--timeout")
    sources = notebook_sources(source_dir)
    if args.only:
        sources = [s for s in sources if any(name in s.name for name in args.only)]
    if not sources:
        log.error("no notebooks selected in %s", source_dir)
        return 1
    machine = None
    if args.machine is not None:
        try:
            machine = MachineFolder.open(args.machine)
        except MachineError as exc:
            log.error("%s", exc)
            return 1
    output_dir = output_folder(
        args.output_dir or (machine.out / "notebooks" if machine else DEFAULT_OUTPUT_DIR),
        "--output-dir")
    try:
        errors = build_notebooks(sources, output_dir, html=not args.no_html, timeout=timeout,
                                 machine=machine.root if machine else None)
    except MathJaxMissing as exc:
        log.error("%s", exc)
        return 1
    if errors:
        # each error was logged (notebook, cell, line) as it happened
        log.error("%d of %d notebooks failed", len(errors), len(sources))
        return 1
    log.info("%d notebook%s executed into %s", len(sources), "" if len(sources) == 1 else "s",
             output_dir)
    return 0
