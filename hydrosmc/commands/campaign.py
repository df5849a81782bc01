"""``hydrosmc campaign FILE.toml --out DIR``: a Monte Carlo or grid campaign.

Each run is one closed loop of the generated C (sim/c_loop) on a truth plant
drawn from the file (sim/campaign/spec.py), with fixed seeds; the results
stream to ``DIR/runs/*.parquet`` as batches finish, so an interrupted
campaign resumes where it stopped and a finished one is only reported::

    hydrosmc campaign campaigns/paper_spread.toml --out out/campaigns/spread
    hydrosmc campaign FILE --machine examples/servo_press --workers 2 --out DIR --json
    hydrosmc campaign FILE --scheduler tcp://10.0.0.5:8786 --out DIR

Writes ``DIR/report.md``, ``DIR/summary.json`` and figures; ``--json``
prints ``runs``, ``failed_runs``, ``wall_seconds``, ``workers`` and per
variant ``success_rate``, ``rms_error_m`` (p50, p95, max) and
``saturation_fraction`` (p95).
"""
from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

from hydrosmc.arguments import CommandError, input_folder, one_line, output_folder

LOG = logging.getLogger(__name__)


def configure(parser: argparse.ArgumentParser) -> None:
    """Options of ``hydrosmc campaign``."""
    parser.add_argument("file", type=Path, metavar="FILE.toml", help="campaign file")
    parser.add_argument("--machine", type=Path, default=None, metavar="DIR",
                        help="machine folder (default: the paper's bench)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None, metavar="N",
                       help="local processes (default: every core)")
    where.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="Dask distributed scheduler, e.g. tcp://host:8786")
    parser.add_argument("--out", type=Path, required=True, metavar="DIR",
                        help="results folder (resumed if it holds this campaign)")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")


def json_summary(summary: dict) -> dict:
    """The --json object (docs/robustness.md lists its keys)."""
    return {"runs": summary["runs"], "failed_runs": summary["failed_runs"],
            "wall_seconds": summary["wall_seconds"], "workers": summary["workers"],
            "variants": {name: {"success_rate": v["success_rate"],
                                "rms_error_m": v["rms_error_m"],
                                "saturation_fraction": v["saturation_fraction"],
                                "criteria": v["criteria"]}
                         for name, v in summary["variants"].items()}}


def run(args: argparse.Namespace) -> int:
    from reports.campaign_report import write_report
    from sim.campaign import CampaignError, load_campaign, run_campaign
    from sim.campaign.summary import columns, summarize

    if args.workers is not None and args.workers < 1:
        raise CommandError(f"--workers {args.workers}: must be at least 1")
    out = output_folder(args.out)
    machine = input_folder(args.machine, "--machine") if args.machine is not None else None
    try:
        spec = load_campaign(args.file)
        result = run_campaign(spec, out, machine, args.workers, args.scheduler)
        data = columns(result.store.read())
    except CampaignError as exc:
        raise CommandError(one_line(exc)) from None
    summary = summarize(spec, data)
    summary.update(wall_seconds=result.wall_seconds, workers=result.workers,
                   backend=result.backend, computed_batches=result.computed_batches,
                   skipped_batches=result.skipped_batches)
    command = " ".join(["hydrosmc campaign", str(args.file),
                        *(["--machine", str(args.machine)] if args.machine else []),
                        "--out", str(args.out)])
    write_report(spec, data, summary, out, command)
    if args.json:
        json.dump(json_summary(summary), sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        for name, v in summary["variants"].items():
            rms = v["rms_error_m"]
            print(f"{name}: success {v['success_rate']:.1%}, RMS p50 "
                  f"{(rms['p50'] or float('nan')) * 1e3:.3g} mm, p95 "
                  f"{(rms['p95'] or float('nan')) * 1e3:.3g} mm ({v['runs']} runs)")
    return 0
