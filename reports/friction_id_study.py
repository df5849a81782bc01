"""Friction identification over noise seeds, substeps, friction mismatch and run length.

``python -m reports.friction_id_study --out DIR [--seconds 60]`` runs the
paper's friction-id experiment (the generated C controller and estimator,
the loop in Python because the estimator changes the gains every sample) on
truth plants with friction x1.0 and x1.3, three noise seeds and the
substeps 15, 20, 24 and 30, each run ``--seconds`` long instead of 30 s, and
reads the estimates' error at 10, 20, 30 s and at the end. Writes
``DIR/friction_id_study.json``, ``.md`` and ``friction_id_drift.png``
(docs/robustness.md, question 3).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")            # files only, no display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from sim.experiments import experiment_spec, make_setup, run_friction_id  # noqa: E402

LOG = logging.getLogger(__name__)
FACTORS = (1.0, 1.3)
SEEDS = (20240917, 1, 2)          # the truth file's seed first
SUBSTEPS = (15, 20, 24, 30)
READ_AT = (10.0, 20.0, 30.0)


def study(seconds: float) -> list[dict]:
    """One row per (factor, seed, substeps): relative errors of nu and F_c0 over time."""
    base = make_setup("c")
    spec = dataclasses.replace(experiment_spec("friction-id"), duration=seconds)
    rows = []
    for factor in FACTORS:
        for seed in SEEDS:
            for substeps in SUBSTEPS:
                truth = base.truth.with_overrides(friction_factor=factor, noise_seed=seed,
                                                  substeps=substeps)
                try:
                    setup = make_setup("c", truth=truth)
                except ValueError as exc:          # substeps refused for this plant
                    LOG.info("x%g seed %d %d substeps: %s", factor, seed, substeps, exc)
                    continue
                result = run_friction_id(setup, spec=spec)
                nu, f_c = result.truth
                time = result.log.time
                errors = np.column_stack([result.history[:, 0] / nu - 1,
                                          result.history[:, 1] / f_c - 1])
                reads = {f"{t:g}": errors[np.searchsorted(time, t) - 1].tolist()
                         for t in (*READ_AT, seconds) if t <= seconds}
                rows.append({"friction_factor": factor, "noise_seed": seed,
                             "substeps": substeps, "relative_error": reads,
                             "within_10_percent_at_30s": bool(
                                 np.all(np.abs(reads.get("30", [1, 1])) < 0.10)),
                             "trace": errors[::500].tolist()})
                LOG.info("x%g seed %d %d substeps: nu %+.1f %%, F_c0 %+.1f %% at 30 s",
                         factor, seed, substeps, *(100 * np.array(reads.get("30", [0, 0]))))
    return rows


def write(rows: list[dict], out: Path, seconds: float) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "friction_id_study.json").write_text(json.dumps(rows, indent=1) + "\n")
    lines = ["| friction | seed | substeps | nu @10/20/30/end s [%] | F_c0 @10/20/30/end s [%] |"
             " within 10 % at 30 s |", "|---:|---:|---:|---|---|---|"]
    for r in rows:
        reads = r["relative_error"]
        nu = " / ".join(f"{100 * reads[k][0]:+.1f}" for k in reads)
        fc = " / ".join(f"{100 * reads[k][1]:+.1f}" for k in reads)
        lines.append(f"| x{r['friction_factor']:g} | {r['noise_seed']} | {r['substeps']} | "
                     f"{nu} | {fc} | {'yes' if r['within_10_percent_at_30s'] else 'no'} |")
    (out / "friction_id_study.md").write_text("\n".join(lines) + "\n")
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.2), sharex=True)
    for r in rows:
        trace = np.array(r["trace"])
        t = np.arange(len(trace)) * 500 * 1e-3
        style = "-" if r["friction_factor"] == 1.0 else "--"
        for k, ax in enumerate(axes):
            ax.plot(t, 100 * trace[:, k], style, lw=0.7)
    for ax, name in zip(axes, ("nu", "F_c0"), strict=True):
        ax.set_ylim(-30, 30)
        ax.axhspan(-10, 10, color="g", alpha=0.08)
        ax.set_xlabel("t [s]")
        ax.set_ylabel(f"{name} error [%]")
        ax.grid(True, alpha=0.3)
    axes[0].set_title("solid x1.0, dashed x1.3 friction", fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "friction_id_drift.png", dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--seconds", type=float, default=60.0)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    write(study(args.seconds), args.out, args.seconds)
    return 0


if __name__ == "__main__":
    sys.exit(main())
