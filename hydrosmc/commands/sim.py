"""``hydrosmc sim NAME``: run one of the paper's experiments on the truth plant.

Writes the figures and ``metrics.json`` into ``out/<NAME>/`` (or ``--out``)
and prints either a short table or, with ``--json``, one JSON object::

    hydrosmc sim sine-squared --json
    hydrosmc sim friction-id --controller symbolic
    hydrosmc sim sinusoidal --friction 83.3 20
    hydrosmc sim faults --scenario sim/fault_scenarios/x_p-wire-break.toml --json
    hydrosmc sim faults                      # the whole shipped campaign

A load experiment first runs the friction identification (phase 1, as on
the bench) unless ``--friction NU FC`` gives the values. ``--out``,
``--friction`` and every ``--scenario`` file are checked before anything
runs (one line, exit status 1).
"""
from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

from cbuild.binding import load_library
from codegen.manifest import read_manifest, sha256_file
from codegen.project import default_out_dir
from design.parameters import DEFAULT_PARAMS_FILE, load_params
from hydrosmc.arguments import CommandError, friction_values, one_line, output_folder
from reports.experiment_report import comparison_table, friction_table, save_experiment, stdout_json
from reports.fault_report import campaign_table, write_campaign_report
from sim.experiments import EXPERIMENTS, make_setup, run_friction_id, run_load_experiment
from sim.fault_scenario import load_scenario
from sim.faults import campaign_files, run_campaign

LOG = logging.getLogger(__name__)
DEFAULT_OUT = Path("out")


def configure(parser: argparse.ArgumentParser) -> None:
    """Options of ``hydrosmc sim``."""
    parser.add_argument("name", choices=(*EXPERIMENTS, "faults"),
                        help="experiment to run (faults: fault scenarios through the PLC "
                             "wrapper, sim/faults.py)")
    parser.add_argument("--scenario", type=Path, action="append", default=None, metavar="FILE",
                        help="faults: a scenario file (repeatable; default: every file of "
                             "sim/fault_scenarios)")
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object with the metrics on stdout")
    parser.add_argument("--controller", choices=("c", "symbolic"), default="c",
                        help="generated C through ctypes (default) or the casadi.Functions")
    parser.add_argument("--friction", nargs=2, type=float, metavar=("NU", "FC"),
                        help="friction compensation nu [N s/m], F_c0 [N] instead of "
                             "identifying it first")
    parser.add_argument("--out", type=Path, default=None,
                        help="output folder (default: out/<NAME>)")
    parser.add_argument("--params", type=Path, default=None,
                        help="design parameter file (default design/params/paper_bench.toml)")
    parser.add_argument("--truth", type=Path, default=None,
                        help="truth plant file (default sim/plant/truth_plant.toml)")
    parser.add_argument("--c-source", default="double",
                        help="generated C folder for --controller c (default generated_c/double)")


def run_experiment(args: argparse.Namespace):
    """Run ``args.name``; returns (setup, result, friction-id result or None)."""
    setup = make_setup(args.controller, params_path=args.params, truth_path=args.truth,
                       c_source=args.c_source)
    if args.name == "friction-id":
        return setup, run_friction_id(setup), None
    identification = None
    friction = friction_values(args.friction) if args.friction else None
    if friction is None:
        LOG.info("phase 1: identifying friction before %s (pass --friction to skip)", args.name)
        identification = run_friction_id(setup)
        friction = identification.identified
        LOG.info("identified nu = %.2f N s/m, F_c0 = %.2f N", *friction)
    return setup, run_load_experiment(setup, args.name, friction=friction), identification


def check_controller_matches_params(args: argparse.Namespace) -> None:
    """Refuse ``--params`` that the generated controller was not made from.

    The C controller (``--c-source``; also the wrapper of ``sim faults``) has
    the design's plant constants compiled in; run against a plant and a
    design of another parameter file it would be another machine's
    controller, silently. The manifest records the parameter file's sha256.
    """
    params = Path(args.params) if args.params is not None else DEFAULT_PARAMS_FILE
    load_params(params)                 # a bad file: its own message (ParameterError)
    if args.controller != "c" and args.name != "faults":
        return
    folder = (default_out_dir(args.c_source) if args.c_source in ("double", "float")
              else Path(args.c_source))
    try:
        recorded = read_manifest(folder)["sources"]["params"]
        digest = sha256_file(params)
    except (OSError, ValueError, KeyError, TypeError):
        return      # the loader and load_library name what is wrong with either
    if digest not in recorded.values():
        raise CommandError(
            f"--params {params}: the controller C in {folder} was generated from "
            f"{', '.join(recorded) or 'another file'}, not from this file; generate one with "
            f"`hydrosmc codegen --params {params} --out DIR` and pass --c-source DIR")


def run(args: argparse.Namespace) -> int:
    """Entry point of ``hydrosmc sim``; returns the exit status."""
    folder = output_folder(args.out if args.out is not None else DEFAULT_OUT / args.name)
    if args.friction:
        friction_values(args.friction)  # refused now, not after the run
    check_controller_matches_params(args)
    if args.name == "faults":           # the safety engineer's scenarios
        return run_faults(args)
    try:
        setup, result, _ = run_experiment(args)
    except Exception as exc:            # a clear one-line message, not a traceback
        LOG.error("hydrosmc sim %s failed: %s", args.name, one_line(exc))
        LOG.debug("details", exc_info=True)
        return 1
    files = save_experiment(result, folder, setup)
    LOG.info("wrote %s and %d figure(s) to %s", files["metrics"].name, len(files["figures"]),
             folder)
    if args.json:
        sys.stdout.write(json.dumps(stdout_json(result), sort_keys=False) + "\n")
    elif args.name == "friction-id":
        sys.stdout.write(friction_table(result) + "\n")
    else:
        sys.stdout.write(comparison_table(result) + "\n")
    return 0


def run_faults(args: argparse.Namespace) -> int:
    """``hydrosmc sim faults``: the scenario files of ``--scenario`` (default: the
    shipped campaign) through the generated wrapper, each with its healthy twin;
    ``campaign.json``, ``campaign.md`` and a figure per fault class into the
    output folder. ``--json`` prints one scenario's JSON object (a list for
    several); ``--params``, ``--truth`` and ``--c-source`` apply."""
    folder = output_folder(args.out if args.out is not None else DEFAULT_OUT / "faults")
    files = args.scenario if args.scenario else campaign_files()
    for path in files:
        load_scenario(path)             # a bad file: one line naming it and the key, now
    try:
        setup = make_setup("symbolic", params_path=args.params, truth_path=args.truth)
        runs = run_campaign(files, setup, load_library(args.c_source))
    except Exception as exc:            # a clear one-line message, not a traceback
        LOG.error("hydrosmc sim faults failed: %s", one_line(exc))
        LOG.debug("details", exc_info=True)
        return 1
    data = write_campaign_report(runs, folder)
    LOG.info("wrote campaign.json, campaign.md and the class figures to %s", folder)
    if args.json:
        scenarios = data["scenarios"]
        sys.stdout.write(json.dumps(scenarios[0] if len(scenarios) == 1 else scenarios) + "\n")
    else:
        sys.stdout.write(campaign_table(runs) + "\n")
    return 0
