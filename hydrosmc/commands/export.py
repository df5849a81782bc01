"""``hydrosmc export``: the controller for system simulation (FMU) and for PLCs (Structured Text).

* ``hydrosmc export fmu [--machine DIR] [--precision double|float] [--fmi 3|2]
  [--plant] --out FILE.fmu``: an FMI co-simulation FMU of the generated
  controller (``--plant``: of the simulator's truth plant), FMI 3.0 unless
  ``--fmi 2``; needs FMPy for the FMI headers (``pip install -e '.[export]'``).
* ``hydrosmc export st [--machine DIR] [--precision double|float] --out DIR``:
  the controller (the PLC wrapper FB_Hydrosmc around the law) as IEC 61131-3
  Structured Text function blocks and PLCopen XML.

How to use either in a master tool or a PLC IDE: docs/export.md.
"""
from __future__ import annotations

import argparse
import logging
from pathlib import Path

from cbuild.binding import StaleCodeError
from codegen.emit import PRECISIONS
from design.machine import MachineError, MachineFolder

from ..arguments import CommandError, output_file, output_folder

LOG = logging.getLogger(__name__)


def configure(parser: argparse.ArgumentParser) -> None:
    """Add ``fmu`` and ``st`` to ``parser``."""
    sub = parser.add_subparsers(dest="format", metavar="FORMAT", required=True)
    fmu = sub.add_parser("fmu", help="an FMI co-simulation FMU of the controller (or --plant)",
                         description="An FMI 3.0 (or 2.0) co-simulation FMU: the generated "
                                     "controller C, or with --plant the truth plant.")
    fmu.add_argument("--out", type=Path, required=True, metavar="FILE.fmu")
    fmu.add_argument("--fmi", type=int, choices=(3, 2), default=3,
                     help="FMI version (default: 3)")
    fmu.add_argument("--plant", action="store_true",
                     help="the simulator's truth plant instead of the controller")
    st = sub.add_parser("st", help="the controller as IEC 61131-3 Structured Text and PLCopen "
                                   "XML",
                        description="FB_Hydrosmc (the PLC wrapper: guards, status, enable, "
                                    "recovery), FB_HydrosmcLaw and FB_HydrosmcInitialState as "
                                    ".st files and one PLCopen XML project.")
    st.add_argument("--out", type=Path, required=True, metavar="DIR")
    for each in (fmu, st):
        each.add_argument("--machine", type=Path, default=None, metavar="DIR",
                          help="a machine folder (default: the paper's bench)")
        each.add_argument("--precision", choices=PRECISIONS, default="double",
                          help="LREAL/double (default) or REAL/float")


def _fmu(args: argparse.Namespace) -> Path:
    from export.fmu.models import controller_spec, plant_spec
    from export.fmu.package import ExportError, write_fmu

    out = output_file(args.out)
    if out.suffix != ".fmu":
        raise CommandError(f"--out {out}: an FMU file name ends in .fmu")
    if args.plant and args.precision != "double":
        raise CommandError("--plant: the truth plant is simulated in double only; "
                           "drop --precision")
    try:
        spec = plant_spec(args.machine) if args.plant else controller_spec(args.precision,
                                                                           args.machine)
        return write_fmu(spec, args.fmi, out)
    except (StaleCodeError, ExportError) as exc:
        raise CommandError(str(exc)) from exc


def _st(args: argparse.Namespace) -> Path:
    from codegen.st.project import write_st

    out = output_folder(args.out)
    params = MachineFolder.open(args.machine).params if args.machine is not None else None
    return write_st(out, args.precision, params)


def run(args: argparse.Namespace) -> int:
    """Write the export; returns the exit status."""
    try:
        written = _fmu(args) if args.format == "fmu" else _st(args)
    except MachineError as exc:
        raise CommandError(str(exc)) from exc
    LOG.info("exported %s", written)
    return 0
