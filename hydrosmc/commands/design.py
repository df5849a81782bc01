"""``hydrosmc design DIR``: design a machine's gains and analyse the loop they give.

The gains are the default law's rules (design/gain_rules.py) for the
folder's ``params.toml``; the analysis is design.analysis.gain_design (the
sampled loop with the hold, the valve's lag, the observer and the sensor
noise, over the stroke, both flow directions, with and without friction).
Writes ``DIR/design.toml`` (gains and verdict, bound to the parameter file's
sha256: ``hydrosmc codegen --machine DIR`` reads the verdict) and
``DIR/design.md`` (the report) and ``DIR/design.png`` (its modes), prints
the report, and warns with one line
per problem when the loop is weak (docs/gain-design.md).
"""
from __future__ import annotations

import argparse
import logging
from pathlib import Path

from design.analysis.gain_design import (
    design_gains,
    design_markdown,
    design_toml,
    params_digest,
    report_lines,
    weak_gain_problems,
)
from design.machine import (
    DESIGN_NAME,
    DESIGN_PLOT_NAME,
    DESIGN_REPORT_NAME,
    MachineError,
    MachineFolder,
    write_owned_files,
)
from design.parameters import ParameterError, params_from_dict
from reports.design_plot import design_plot_png

LOG = logging.getLogger(__name__)


def configure(parser: argparse.ArgumentParser) -> None:
    """Options of ``hydrosmc design``."""
    parser.add_argument("machine", type=Path, metavar="DIR", help="machine folder")


def design_files(params_text: str, source: str,
                 name: str) -> tuple[dict[str, str | bytes], list[str]]:
    """({design.toml, design.md, design.png} -> content, report lines) for a parameter file."""
    import tomllib
    params = params_from_dict(tomllib.loads(params_text), source=source)
    design = design_gains(params)
    files: dict[str, str | bytes] = {
        DESIGN_NAME: design_toml(design, params_digest(params_text)),
        DESIGN_REPORT_NAME: design_markdown(design, name),
        DESIGN_PLOT_NAME: design_plot_png(design, name)}
    return files, report_lines(design) + [f"problem: {p}" for p in weak_gain_problems(design)]


def run(args: argparse.Namespace) -> int:
    """Entry point of ``hydrosmc design DIR``; returns the exit status."""
    try:
        machine = MachineFolder.open(args.machine)
        text = machine.params.read_text(encoding="utf-8")
        files, lines = design_files(text, str(machine.params), machine.name)
        write_owned_files(machine.root, files, force=True)
    except (MachineError, ParameterError, OSError) as exc:
        LOG.error("design refused: %s", exc)
        return 1
    for line in lines:
        (LOG.warning if line.startswith("problem:") else LOG.info)("%s", line)
    LOG.info("wrote %s, %s and %s into %s", DESIGN_NAME, DESIGN_REPORT_NAME, DESIGN_PLOT_NAME,
             machine.root)
    return 0
