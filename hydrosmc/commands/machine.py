"""``hydrosmc machine new DATASHEET.toml --out DIR``: a machine folder from a datasheet.

Reads and checks the datasheet (:mod:`design.datasheet`,
:mod:`design.plausibility`: one line per problem, errors refuse with exit
status 1), converts it (:mod:`design.machine_params`, :mod:`sim.machine`),
writes ``DIR/{datasheet,params,truth_plant,experiments}.toml`` and
``DIR/README.md`` (:mod:`reports.machine_readme`), and designs the gains
(``hydrosmc design``: ``DIR/design.toml``, ``DIR/design.md``). An existing non-empty
``DIR`` is refused unless ``--force``, which replaces only those files.
"""
from __future__ import annotations

import argparse
import logging
import tempfile
from pathlib import Path

from codegen.manifest import sha256_file
from design.datasheet import DatasheetError, read_datasheet
from design.machine import (
    DATASHEET_NAME,
    EXPERIMENTS_NAME,
    PARAMS_NAME,
    README_NAME,
    TRUTH_NAME,
    MachineError,
    write_owned_files,
)
from design.machine_params import design_file_text
from design.parameters import ParameterError, params_from_dict
from design.plausibility import require_plausible
from hydrosmc.commands.design import design_files
from reports.machine_readme import render_machine_readme
from sim.experiment_file import load_experiments
from sim.machine import check_experiments_file, experiments_file_text, truth_file_text

LOG = logging.getLogger(__name__)


def configure(parser: argparse.ArgumentParser) -> None:
    """Options of ``hydrosmc machine``."""
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    new = sub.add_parser("new", help="write a machine folder from a datasheet",
                         description="Write a machine folder (design parameters, truth plant, "
                                     "experiments, README) from a datasheet TOML; keys and "
                                     "units: docs/your-machine.md.")
    new.add_argument("datasheet", type=Path, help="datasheet TOML (units in the key names)")
    new.add_argument("--out", type=Path, required=True, help="machine folder to write")
    new.add_argument("--force", action="store_true",
                     help="replace the files machine new owns in an existing folder "
                          "(nothing else is touched)")


def _header(kind: str, datasheet: Path, name: str) -> str:
    return (f"{kind} of machine {name!r}, written by `hydrosmc machine new` from {datasheet}\n"
            f"(sha256 {sha256_file(datasheet)[:16]}). Edit the datasheet and run\n"
            f"`hydrosmc machine new ... --force` rather than this file.\n"
            f"Keys are SI unless the key names another unit.")


def machine_files(datasheet: Path,
                  folder: Path) -> tuple[dict[str, str | bytes], list[str]]:
    """The files of the machine folder (name -> text) and the plausibility warnings.

    Raises
    ------
    ParameterError
        The datasheet cannot be read, or is refused (:class:`DatasheetError`).
    """
    ds = read_datasheet(datasheet)
    warnings = [f.line(ds.source) for f in require_plausible(ds)]
    params_text = design_file_text(ds, _header("Design parameters", datasheet, ds.name))
    import tomllib
    params = params_from_dict(tomllib.loads(params_text), source=str(folder / PARAMS_NAME))
    experiments_text = experiments_file_text(ds, params,
                                             _header("Experiments", datasheet, ds.name))
    with tempfile.TemporaryDirectory() as scratch:
        path = Path(scratch) / EXPERIMENTS_NAME
        path.write_text(experiments_text, encoding="utf-8")
        check_experiments_file(path, params)
        experiments = load_experiments(path)
    design, report = design_files(params_text, str(folder / PARAMS_NAME), ds.name)
    files: dict[str, str | bytes] = {
        **design,
        DATASHEET_NAME: datasheet.read_text(encoding="utf-8"),
        PARAMS_NAME: params_text,
        TRUTH_NAME: truth_file_text(ds, params, _header("Truth plant", datasheet, ds.name)),
        EXPERIMENTS_NAME: experiments_text,
        README_NAME: render_machine_readme(ds.name, params, ds["valve.bandwidth_hz"],
                                           str(datasheet), experiments, warnings, str(folder)),
    }
    warnings += [line[len("problem: "):] for line in report if line.startswith("problem: ")]
    for line in report:
        if not line.startswith("problem: "):
            LOG.info("design: %s", line)
    return files, warnings


def run(args: argparse.Namespace) -> int:
    """Entry point of ``hydrosmc machine new``; returns the exit status."""
    try:
        files, warnings = machine_files(args.datasheet, args.out)
    except DatasheetError as exc:
        for finding in exc.findings:
            (LOG.error if finding.level == "error" else LOG.warning)("%s",
                                                                    finding.line(exc.source))
        LOG.error("%s refused: %d error(s), no machine folder written", exc.source,
                  sum(f.level == "error" for f in exc.findings))
        return 1
    except ParameterError as exc:
        LOG.error("%s", exc)
        return 1
    for line in warnings:
        LOG.warning("%s", line)
    try:
        write_owned_files(args.out, files, force=args.force)
    except MachineError as exc:
        LOG.error("%s", exc)
        return 1
    LOG.info("machine folder %s written; next: `hydrosmc codegen --machine %s`", args.out,
             args.out)
    return 0
