"""``hydrosmc sim NAME``: run one experiment on the truth plant.

The experiments come from an experiments file (:mod:`sim.experiment_file`):
the paper's by default, a machine's ``experiments.toml`` with ``--machine
DIR``, any file with ``--experiments FILE`` (``--experiments paper``: the
paper's, unscaled, also on a machine). Writes the figures and
``metrics.json`` into ``out/<NAME>/`` (a machine: ``DIR/out/<NAME>/``, or
``--out``) and prints a short table or, with ``--json``, one JSON object::

    hydrosmc sim sine-squared --json
    hydrosmc sim sine-squared --machine boom --json
    hydrosmc sim sine-squared --machine boom --experiments paper
    hydrosmc sim friction-id --controller symbolic
    hydrosmc sim sinusoidal --friction 83.3 20
    hydrosmc sim sine-squared --help          # what sine-squared does
    hydrosmc sim faults --scenario sim/fault_scenarios/x_p-wire-break.toml --json
    hydrosmc sim faults --machine examples/boom   # the whole shipped campaign on a machine

A load experiment whose file says ``friction = "identified"`` first runs the
file's friction identification (phase 1, as on the bench) unless ``--friction
NU FC`` gives the values. ``--out``, ``--friction`` and whether the C was
generated from the simulated parameters are checked before anything runs
(one line, exit status 1), and so is every ``--scenario`` file.
"""
from __future__ import annotations

import argparse
import json
import logging
import sys
import textwrap
from pathlib import Path

from cbuild.binding import load_library
from design.controller import VARIANT_MODES
from design.machine import MachineFolder
from design.parameters import DEFAULT_PARAMS_FILE
from hydrosmc.arguments import friction_values, one_line, output_folder
from reports.experiment_report import comparison_table, friction_table, save_experiment, stdout_json
from reports.fault_report import campaign_table, write_campaign_report
from sim.experiment_file import PAPER_EXPERIMENTS, identification_of, load_experiments
from sim.experiments import VARIANTS, make_setup, run_friction_id, run_load_experiment
from sim.fault_scenario import load_scenario
from sim.faults import campaign_files, run_campaign
from sim.setup import check_c_matches, resolve_inputs

LOG = logging.getLogger(__name__)
DEFAULT_OUT = Path("out")
#: ``--help`` is answered by :func:`run`, which knows NAME's experiments file.
ADD_HELP = False


def configure(parser: argparse.ArgumentParser) -> None:
    """Options of ``hydrosmc sim``."""
    parser.add_argument("-h", "--help", action="store_true",
                        help="show this help (with NAME: also what NAME does) and exit")
    parser.add_argument("name", nargs="?", metavar="NAME",
                        help="experiment of the experiments file (the paper's: friction-id, "
                             "sine-squared, sinusoidal), or faults (the fault scenarios)")
    parser.add_argument("--machine", type=Path, default=None, metavar="DIR",
                        help="machine folder: its parameters, truth plant, C and experiments")
    parser.add_argument("--experiments", default=None, metavar="FILE",
                        help="experiments file, or 'paper' for the paper's (default: the "
                             "machine's experiments.toml, else the paper's)")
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
                        help="output folder (default: out/<NAME>, a machine's DIR/out/<NAME>)")
    parser.add_argument("--params", type=Path, default=None,
                        help="design parameter file (default: the machine's, else "
                             "design/params/paper_bench.toml)")
    parser.add_argument("--truth", type=Path, default=None,
                        help="truth plant file (default: the machine's, else "
                             "sim/plant/truth_plant.toml)")
    parser.add_argument("--c-source", default=None,
                        help="generated C folder for --controller c (default: the machine's "
                             "generated_c/double, else generated_c/double)")
    parser.add_argument("--variants", nargs="+", choices=tuple(VARIANT_MODES), default=None,
                        metavar="VARIANT",
                        help="controller variants of a load experiment (default: the paper's "
                             f"comparisons; any of {', '.join(VARIANT_MODES)})")
    parser.set_defaults(sim_parser=parser)


def experiments_path(args: argparse.Namespace) -> Path:
    """The experiments file the arguments select."""
    if args.experiments == "paper":
        return PAPER_EXPERIMENTS
    if args.experiments is not None:
        return Path(args.experiments)
    if args.machine is not None:
        return MachineFolder.open(args.machine).experiments
    return PAPER_EXPERIMENTS


def describe(args: argparse.Namespace) -> str:
    """The help text: the options, then what NAME does (or every experiment of the file)."""
    text = args.sim_parser.format_help()
    if args.name == "faults":
        return text + "\nfaults: fault scenario files (sim/fault_scenarios/*.toml: sensor, " \
                      "valve, timing and reference faults), each with its healthy twin.\n"
    try:
        path = experiments_path(args)
        specs = load_experiments(path)
    except Exception as exc:        # the help must not fail on a bad file
        return text + f"\n(experiments file not readable: {exc})\n"
    chosen = [specs[args.name]] if args.name in specs else list(specs.values())
    lines = [text, f"experiments of {path}:" if args.name not in specs else ""]
    for spec in chosen:
        lines.append(f"{spec.name} ({spec.kind}, {spec.duration:g} s): {spec.title}")
        lines += textwrap.wrap(spec.description, 88, initial_indent="  ",
                               subsequent_indent="  ")
    if args.name is not None and args.name not in specs:
        lines.append(f"(no experiment {args.name!r} in {path})")
    return "\n".join(lines) + "\n"


def run_experiment(args: argparse.Namespace):
    """Run ``args.name``; returns (setup, result, friction-id result or None)."""
    specs = load_experiments(experiments_path(args))
    if args.name not in specs:
        raise KeyError(f"no experiment {args.name!r}; this file has {', '.join(specs)} "
                       f"(and faults)")
    spec = specs[args.name]
    setup = make_setup(args.controller, params_path=args.params, truth_path=args.truth,
                       c_source=args.c_source, machine=args.machine)
    if spec.kind == "friction-id":
        return setup, run_friction_id(setup, spec=spec), None
    identification = None
    friction = friction_values(args.friction) if args.friction else None
    if friction is None and spec.friction == "identified":
        phase = identification_of(specs)
        LOG.info("phase 1: identifying friction (%s) before %s (pass --friction to skip)",
                 phase.name if phase else "?", spec.name)
        identification = run_friction_id(setup, spec=phase)
        friction = identification.identified
        LOG.info("identified nu = %.2f N s/m, F_c0 = %.2f N", *friction)
    elif friction is None and spec.friction == "none":
        friction = (0.0, 0.0)
    variants = tuple(args.variants) if args.variants else VARIANTS
    return (setup, run_load_experiment(setup, spec, friction=friction, variants=variants),
            identification)


def default_folder(args: argparse.Namespace) -> Path:
    """Where the run's files go: ``--out``, else out/NAME (a machine: DIR/out/NAME)."""
    if args.out is not None:
        return args.out
    if args.machine is not None:
        return MachineFolder(args.machine).out / args.name
    return DEFAULT_OUT / args.name


def run(args: argparse.Namespace) -> int:
    """Entry point of ``hydrosmc sim``; returns the exit status."""
    if args.help:
        sys.stdout.write(describe(args))
        return 0
    if args.name is None:
        args.sim_parser.print_usage(sys.stderr)
        LOG.error("hydrosmc sim: NAME is missing (hydrosmc sim --help lists the experiments)")
        return 2
    folder = output_folder(default_folder(args), "--out")   # refused now, not after the run
    if args.friction:
        friction_values(args.friction)
    # the parameter file, and that the C was generated from it (the fault
    # scenarios run the C wrapper whatever --controller says)
    resolve_inputs("c" if args.name == "faults" else args.controller, args.params, args.truth,
                   args.c_source, args.machine)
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
    elif result.spec.kind == "friction-id":
        sys.stdout.write(friction_table(result) + "\n")
    else:
        sys.stdout.write(comparison_table(result) + "\n")
    return 0


def run_faults(args: argparse.Namespace) -> int:
    """``hydrosmc sim faults``: the scenario files of ``--scenario`` (default: the
    shipped campaign) through the generated wrapper, each with its healthy twin;
    ``campaign.json``, ``campaign.md`` and a figure per fault class into the
    output folder. ``--json`` prints one scenario's JSON object (a list for
    several); ``--params``, ``--truth``, ``--c-source`` and ``--machine`` apply."""
    folder = output_folder(default_folder(args), "--out")
    files = args.scenario if args.scenario else campaign_files()
    for path in files:
        load_scenario(path)             # a bad file: one line naming it and the key, now
    try:
        setup = make_setup("symbolic", params_path=args.params, truth_path=args.truth,
                           machine=args.machine)
        c_source = args.c_source
        if c_source is None:
            c_source = (setup.machine_folder.generated_c("double") if setup.machine_folder
                        else "double")
        check_c_matches(c_source, setup.params_path or DEFAULT_PARAMS_FILE)
        runs = run_campaign(files, setup, load_library(c_source))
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
