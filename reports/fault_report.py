"""The fault campaign as a person reads it: the table, one figure per class, docs/safety.md.

``python -m reports.fault_report`` runs the shipped campaign
(:data:`sim.faults.CAMPAIGN_DIR`) on the paper's bench and writes its table
into docs/safety.md between the markers :data:`BEGIN` and :data:`END`, and a
figure per fault class into docs/figures/ (``faults-<class>.png``);
``hydrosmc sim faults`` writes the same table and figures into its output
folder (:func:`write_campaign_report`).
"""
from __future__ import annotations

import argparse
import json
import logging
import re
import sys
from pathlib import Path

import numpy as np

from codegen.manifest import REPO_ROOT
from codegen.safety import STATUS_BITS
from sim.faults import FLAG_MASK, ScenarioRun

from .experiment_report import json_safe
from .plots import plt, save_figure

LOG = logging.getLogger(__name__)

DOCS = REPO_ROOT / "docs" / "safety.md"
FIGURES = REPO_ROOT / "docs" / "figures"
BEGIN = "<!-- fault campaign table: python -m reports.fault_report -->"
END = "<!-- end of the fault campaign table -->"
#: The fault campaign's acceptance [m]: deviation from the healthy twin until the
#: first flag and travel after it.
DEVIATION_LIMIT = 10e-3
TRAVEL_LIMIT = 10e-3
#: Scenarios whose faulted reference is a valid one until it would cross the
#: soft limits: the piston follows it (as it must) until then, so their
#: deviation from the healthy twin is the reference's own, not a fault's.
SOFT_LIMIT_TAG = "soft-limit"


def _mm(value) -> str:
    return "-" if value is None else f"{1e3 * value:.1f}"


def _ms(value) -> str:
    return "never" if value is None else f"{1e3 * value:.0f}"


def campaign_table(runs: list[ScenarioRun]) -> str:
    """Markdown: scenario, class, detection time, first flags, deviation, travel, reaction."""
    lines = ["| scenario | class | experiment | flagged after [ms] | first flags | deviation at "
             "flag [mm] | travel after flag [mm] | end stop | reaction |",
             "|---|---|---|---:|---|---:|---:|---|---|"]
    # travel: while the fault is present (a fault that clears lets control resume)
    for run in runs:
        m = run.metrics
        detection = m["detection_time_s"] if m["fault_start_s"] is not None else m["first_flag_s"]
        flags = ", ".join(m["first_flags"]) or "none"
        lines.append(
            f"| {m['scenario']} | {m['fault_class']} | {m['experiment']} | {_ms(detection)} | "
            f"{flags} | {_mm(m['deviation_at_flag_m'] if m['fault_start_s'] is not None else None)}"
            f" | {_mm(m['travel_while_faulty_m'])} | {'yes' if m['end_stop_contact'] else 'no'} | "
            f"{m['reaction'] or '-'} |")
    return "\n".join(lines)


def acceptance(runs: list[ScenarioRun]) -> dict:
    """The campaign against its acceptance: per criterion, the scenarios failing it."""
    faulty = [r.metrics for r in runs if r.metrics["fault_start_s"] is not None]
    healthy = [r.metrics for r in runs if r.metrics["fault_start_s"] is None]
    return {
        "scenarios": len(faulty), "healthy_runs": len(healthy),
        "not_flagged": [m["scenario"] for m in faulty if m["first_flag_s"] is None],
        "false_alarms": [m["scenario"] for m in faulty + healthy if m["false_alarm"]],
        "deviation_over_limit": [m["scenario"] for m in faulty
                                 if m["deviation_at_flag_m"] > DEVIATION_LIMIT
                                 and SOFT_LIMIT_TAG not in m["tags"]],
        "travel_over_limit": [m["scenario"] for m in faulty
                              if m["travel_while_faulty_m"] is not None
                              and m["travel_while_faulty_m"] > TRAVEL_LIMIT],
        "unsafe_after_flag": [m["scenario"] for m in faulty if m["safe_after_flag"] is False],
        "reference_end_stop_contact": [m["scenario"] for m in faulty
                                       if m["fault_class"] == "reference"
                                       and m["end_stop_contact"]],
    }


def class_figure(run: ScenarioRun, path: Path) -> Path:
    """Position against its healthy twin, valve command and enable, flag bits of one scenario."""
    log, twin, m = run.log, run.healthy, run.metrics
    start = m["fault_start_s"]
    window = (log.time >= start - 0.3) & (log.time <= start + 1.2)
    t = log.time[window]
    fig, axes = plt.subplots(3, 1, figsize=(8.0, 7.5), sharex=True)
    axes[0].plot(t, log.reference_nominal[window, 0] * 1e3, "k--", lw=1, label="x_d (experiment)")
    axes[0].plot(t, twin.position[window] * 1e3, lw=1, label="x_p, healthy twin")
    axes[0].plot(t, log.position[window] * 1e3, lw=1.2, label="x_p, with the fault")
    measured = np.where(log.called, log.meas[:, 0], np.nan)[window]
    axes[0].plot(t, measured * 1e3, ":", lw=1, label="x_p reading")
    axes[0].set_ylabel("position [mm]")
    axes[0].legend(fontsize=7)
    axes[1].plot(t, log.u[window], lw=1, label="u (controller)")
    axes[1].plot(t, log.u_valve[window], lw=1, alpha=0.7, label="what the spool followed")
    axes[1].plot(t, log.opening[window], lw=1, label="shut-off valve opening")
    axes[1].set_ylabel("[-]")
    axes[1].legend(fontsize=7)
    status = np.where(log.called, log.status, 0)[window] & FLAG_MASK
    names = [n for n, (bit, _, _) in STATUS_BITS.items() if np.any(status & (1 << bit))]
    for row, name in enumerate(names):
        on = (status & (1 << STATUS_BITS[name][0])) != 0
        axes[2].fill_between(t, row + 0.1, row + 0.9, where=on, step="post")
    axes[2].set_yticks(np.arange(len(names)) + 0.5, names, fontsize=7)
    axes[2].set_xlabel("time [s]")
    for ax in axes:
        ax.axvline(start, color="tab:red", lw=1)
        if m["first_flag_s"] is not None:
            ax.axvline(m["first_flag_s"], color="tab:green", lw=1, ls="--")
    for ax in axes[:2]:
        ax.grid(True, alpha=0.3)
    fig.suptitle(f"{m['scenario']}: flagged after {_ms(m['detection_time_s'])} ms, deviation "
                 f"{_mm(m['deviation_at_flag_m'])} mm, travel {_mm(m['travel_after_flag_m'])} mm",
                 fontsize=9)
    fig.tight_layout()
    return save_figure(fig, path)


def class_figures(runs: list[ScenarioRun], folder: Path) -> list[Path]:
    """One figure per fault class: its first scenario (the campaign's file order)."""
    chosen: dict = {}
    for run in runs:
        if run.metrics["fault_start_s"] is not None:
            chosen.setdefault(run.metrics["fault_class"], run)
    return [class_figure(run, Path(folder) / f"faults-{name}.png") for name, run in chosen.items()]


def write_campaign_report(runs: list[ScenarioRun], folder: Path) -> dict:
    """``campaign.json``, ``campaign.md`` and the class figures into ``folder``;
    returns the JSON."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    class_figures(runs, folder)
    data = json_safe({"scenarios": [run.metrics for run in runs], "acceptance": acceptance(runs)})
    (folder / "campaign.json").write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    (folder / "campaign.md").write_text(campaign_table(runs) + "\n", encoding="utf-8")
    return data


def replace_block(text: str, block: str) -> str:
    """``text`` with everything between :data:`BEGIN` and :data:`END` replaced by ``block``."""
    pattern = re.compile(re.escape(BEGIN) + r".*?" + re.escape(END), re.S)
    if not pattern.search(text):
        raise ValueError(f"docs/safety.md has no block {BEGIN} ... {END}")
    return pattern.sub(lambda _: f"{BEGIN}\n{block}\n{END}", text)


def main(argv: list[str] | None = None) -> int:
    """``python -m reports.fault_report``: the campaign's table into docs/safety.md, figures."""
    from cbuild.binding import load_library
    from sim.experiments import make_setup
    from sim.faults import campaign_files, run_campaign

    parser = argparse.ArgumentParser(prog="python -m reports.fault_report",
                                     description=main.__doc__)
    parser.add_argument("--docs", type=Path, default=DOCS, help="markdown file with the block")
    parser.add_argument("--figures", type=Path, default=FIGURES, help="folder of the figures")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    runs = run_campaign(campaign_files(), make_setup("symbolic"), load_library("double"))
    summary = acceptance(runs)
    block = (campaign_table(runs) + "\n\n" + f"{summary['scenarios']} fault scenarios and "
             f"{summary['healthy_runs']} healthy runs; failing the acceptance: "
             + (", ".join(f"{k} {v}" for k, v in summary.items() if isinstance(v, list) and v)
                or "none") + ".")
    args.docs.write_text(replace_block(args.docs.read_text(encoding="utf-8"), block),
                         encoding="utf-8")
    written = class_figures(runs, args.figures)
    LOG.info("wrote the table into %s and %d figures into %s", args.docs, len(written),
             args.figures)
    return 0


if __name__ == "__main__":
    sys.exit(main())
