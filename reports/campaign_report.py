"""A campaign's report: report.md, figures and summary.json in its results folder.

Figures: the RMS error against each varied parameter (one panel each,
colour = variant, crosses = not a success), a 2-D robustness map (success
share over the first two varied parameters, binned), and the CDF of the RMS
error per variant; for a grid campaign of two or more variants, which one
wins: the paired ratio of each variant's RMS to the first's per grid point
(``variant_ratio.png`` and a table).
"""
from __future__ import annotations

import json
import logging
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")            # files only, no display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from sim.campaign.spec import PARAMETERS, CampaignSpec  # noqa: E402
from sim.campaign.summary import success  # noqa: E402

LOG = logging.getLogger(__name__)
MAP_BINS = 6


def _varied(spec: CampaignSpec) -> list[str]:
    return [n for n in spec.parameter_names if n in spec.vary or n in spec.grid]


def plot_error_vs_parameters(spec: CampaignSpec, data: dict, path: Path) -> Path | None:
    names = _varied(spec)
    if not names:
        return None
    ok = success(spec, data)
    fig, axes = plt.subplots(1, len(names), figsize=(3.2 * len(names), 3.0), squeeze=False,
                             sharey=True)
    rms = np.asarray(data["rms_error_m"], dtype=float) * 1e3
    for ax, name in zip(axes[0], names, strict=True):
        for variant in spec.variants:
            mine = data["variant"] == variant
            x = np.asarray(data[name], dtype=float)
            line = ax.scatter(x[mine & ok], rms[mine & ok], s=8, label=variant)
            ax.scatter(x[mine & ~ok], rms[mine & ~ok], s=14, marker="x",
                       color=line.get_facecolor()[0])
        ax.set_xlabel(f"{name} [{PARAMETERS[name][1]}]")
        ax.set_yscale("log")
        ax.grid(True, alpha=0.3)
    axes[0][0].set_ylabel("RMS error [mm]")
    axes[0][-1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_robustness_map(spec: CampaignSpec, data: dict, path: Path) -> Path | None:
    names = _varied(spec)
    if len(names) < 2:
        return None
    a, b = names[:2]
    ok = success(spec, data)
    fig, axes = plt.subplots(1, len(spec.variants), figsize=(3.6 * len(spec.variants), 3.2),
                             squeeze=False)
    x_all, y_all = (np.asarray(data[n], dtype=float) for n in (a, b))
    categorical = a in spec.grid and b in spec.grid
    if categorical:             # grid values: one cell each, equally spaced
        x_values, y_values = np.array(spec.grid[a]), np.array(spec.grid[b])
        x_all = np.searchsorted(np.sort(x_values), x_all).astype(float)
        y_all = np.searchsorted(np.sort(y_values), y_all).astype(float)
        x_edges = np.arange(len(x_values) + 1) - 0.5
        y_edges = np.arange(len(y_values) + 1) - 0.5
    else:
        x_edges = np.linspace(np.nanmin(x_all), np.nanmax(x_all) + 1e-12, MAP_BINS + 1)
        y_edges = np.linspace(np.nanmin(y_all), np.nanmax(y_all) + 1e-12, MAP_BINS + 1)
    for ax, variant in zip(axes[0], spec.variants, strict=True):
        mine = data["variant"] == variant
        total, _, _ = np.histogram2d(x_all[mine], y_all[mine], [x_edges, y_edges])
        good, _, _ = np.histogram2d(x_all[mine & ok], y_all[mine & ok], [x_edges, y_edges])
        share = np.where(total > 0, good / np.maximum(total, 1), np.nan)
        image = ax.pcolormesh(x_edges, y_edges, share.T, vmin=0, vmax=1, cmap="RdYlGn")
        if categorical:
            ax.set_xticks(range(len(x_values)), [f"{v:g}" for v in np.sort(x_values)])
            ax.set_yticks(range(len(y_values)), [f"{v:g}" for v in np.sort(y_values)])
        ax.set_title(variant, fontsize=9)
        ax.set_xlabel(a)
        ax.set_ylabel(b)
    fig.colorbar(image, ax=axes[0].tolist(), label="success share")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def variant_ratios(spec: CampaignSpec, data: dict) -> list[dict]:
    """Per other variant and grid point: median over samples of RMS(it) / RMS(first), paired.

    The runs of one sample and grid point share the plant and the noise, so the
    ratio of a pair is two laws on the same run; above 1 the first variant
    wins. Empty unless the campaign has two or more variants and a grid.
    """
    if len(spec.variants) < 2 or not spec.grid:
        return []
    first = spec.variants[0]
    rms = np.asarray(data["rms_error_m"], dtype=float)
    samples, points = np.asarray(data["sample"]), np.asarray(data["grid_point"])
    variants = np.asarray(data["variant"])

    def by_sample(here, variant):
        mine = here & (variants == variant)
        return dict(zip(samples[mine], rms[mine], strict=True))

    rows = []
    for other in spec.variants[1:]:
        for index, point in enumerate(spec.grid_points):
            here = points == index
            a, b = by_sample(here, first), by_sample(here, other)
            pairs = [b[s] / a[s] for s in sorted(set(a) & set(b)) if a[s] > 0]
            rows.append({"variant": other, **point, "pairs": len(pairs),
                         "ratio": float(np.median(pairs)) if pairs else math.nan})
    return rows


def plot_variant_ratio(spec: CampaignSpec, data: dict, path: Path) -> Path | None:
    """Which variant wins: RMS(other) / RMS(first) over the first two grid axes.

    One row of panels per other variant, one panel per value of a third grid
    axis (if any); the colour is the log of the paired median ratio, each
    cell annotated with it.
    """
    rows = variant_ratios(spec, data)
    names = list(spec.grid)
    if not rows or len(names) < 2:
        return None
    a, b = names[0], names[1]
    panel_values = spec.grid[names[2]] if len(names) > 2 else (None,)
    others = spec.variants[1:]
    fig, axes = plt.subplots(len(others), len(panel_values),
                             figsize=(3.4 * len(panel_values), 3.2 * len(others) + 0.4),
                             squeeze=False)
    fig.subplots_adjust(hspace=0.5)
    finite = [abs(math.log10(r["ratio"])) for r in rows if r["ratio"] > 0]
    limit = max(finite) if finite else 1.0
    for row_axes, other in zip(axes, others, strict=True):
        for ax, value in zip(row_axes, panel_values, strict=True):
            grid = np.full((len(spec.grid[b]), len(spec.grid[a])), np.nan)
            for r in rows:
                if r["variant"] == other and (value is None or r[names[2]] == value):
                    grid[spec.grid[b].index(r[b]), spec.grid[a].index(r[a])] = r["ratio"]
            ax.imshow(np.log10(grid), origin="lower", cmap="RdBu_r", vmin=-limit, vmax=limit,
                      aspect="auto")
            for (i, j), ratio in np.ndenumerate(grid):
                if math.isfinite(ratio):
                    ax.text(j, i, f"{ratio:.3g}", ha="center", va="center", fontsize=7)
            ax.set_xticks(range(len(spec.grid[a])), [f"{v:g}" for v in spec.grid[a]],
                          fontsize=7)
            ax.set_yticks(range(len(spec.grid[b])), [f"{v:g}" for v in spec.grid[b]],
                          fontsize=7)
            ax.set_xlabel(f"{a} [{PARAMETERS[a][1]}]", fontsize=8)
            if ax is row_axes[0]:
                ax.set_ylabel(f"{other}\n{b}", fontsize=8)
            if value is not None:
                ax.set_title(f"{names[2]} = {value:g}", fontsize=8)
    fig.suptitle(f"RMS of the row's variant / RMS {spec.variants[0]}: above 1 (red) "
                 f"{spec.variants[0]} wins, below 1 (blue) the row's variant", fontsize=9)
    scale = matplotlib.cm.ScalarMappable(matplotlib.colors.Normalize(-limit, limit), "RdBu_r")
    fig.colorbar(scale, ax=axes.ravel().tolist(), label="log10 of the RMS ratio")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_rms_cdf(spec: CampaignSpec, data: dict, path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(4.5, 3.2))
    for variant in spec.variants:
        rms = np.sort(np.asarray(data["rms_error_m"], dtype=float)[data["variant"] == variant])
        rms = rms[np.isfinite(rms)]
        if len(rms):
            ax.step(rms * 1e3, np.arange(1, len(rms) + 1) / len(rms), where="post",
                    label=variant)
    bound = spec.success.get("rms_error_m")
    if isinstance(bound, float):
        ax.axvline(bound * 1e3, color="k", linestyle=":", label="success bound")
    ax.set_xscale("log")
    ax.set_xlabel("RMS error [mm]")
    ax.set_ylabel("share of runs")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _mm(value) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{value * 1e3:.3g}"


def markdown(spec: CampaignSpec, summary: dict, figures: list[Path], command: str,
             data: dict | None = None) -> str:
    lines = [f"# Campaign {spec.title or spec.source}", "",
             f"`{command}`: experiment `{spec.experiment}`, {summary['runs']} runs "
             f"({summary['failed_runs']} failed to run), {summary['workers']} workers "
             f"({summary['backend']}), {summary['wall_seconds']:.1f} s this invocation "
             f"({summary['skipped_batches']} batches were already done); the runs took "
             f"{summary['compute_seconds']:.0f} core-seconds.", "",
             "Success: " + ", ".join(f"{k} {'<=' if not isinstance(v, bool) else '=='} {v}"
                                     for k, v in spec.success.items()), "",
             "| variant | runs | success | " + " | ".join(spec.success) +
             " | RMS p50 [mm] | RMS p95 [mm] | RMS max [mm] | saturation p95 |",
             "|---|---:|---:|" + "---:|" * len(spec.success) + "---:|---:|---:|---:|"]
    for variant, v in summary["variants"].items():
        sat = v["saturation_fraction"]["p95"]
        lines.append(
            f"| {variant} | {v['runs']} | {v['success_rate']:.1%} | "
            + " | ".join(f"{v['criteria'][k]:.1%}" for k in spec.success)
            + f" | {_mm(v['rms_error_m']['p50'])} | {_mm(v['rms_error_m']['p95'])} | "
              f"{_mm(v['rms_error_m']['max'])} | "
              f"{'-' if sat is None else f'{sat:.3f}'} |")
    for variant, v in summary["variants"].items():
        lines += ["", f"## {variant}", "", "Sensitivity of the RMS error (Spearman's rho, "
                  "ranked): " + ", ".join(f"{n} {r:+.2f}" for n, r in v["sensitivity_rms"].items()
                                         if math.isfinite(r)), "", "Worst runs:", "",
                  "| run | RMS [mm] | " + " | ".join(spec.parameter_names) + " | error |",
                  "|---:|---:|" + "---:|" * len(spec.parameter_names) + "---|"]
        for w in v["worst"]:
            lines.append(f"| {w['run_id']} | {_mm(w['rms_error_m'])} | "
                         + " | ".join(f"{w[n]:.4g}" for n in spec.parameter_names)
                         + f" | {w['error'] or ''} |")
    if spec.grid:
        names = list(spec.grid)
        lines += ["", "## Per grid point", "",
                  "| variant | " + " | ".join(names) + " | runs | success | RMS p50 [mm] | "
                  "RMS max [mm] | saturation p50 |",
                  "|---|" + "---:|" * (len(names) + 5)]
        for g in summary["grid"]:
            sat = g["saturation_fraction"]["p50"]
            lines.append(f"| {g['variant']} | " + " | ".join(f"{g[n]:g}" for n in names)
                         + f" | {g['runs']} | {g['success_rate']:.0%} | "
                           f"{_mm(g['rms_error_m']['p50'])} | {_mm(g['rms_error_m']['max'])} | "
                           f"{'-' if sat is None else f'{sat:.3f}'} |")
    ratios = variant_ratios(spec, data) if data is not None else []
    if ratios:
        names = list(spec.grid)
        lines += ["", f"## RMS of each variant / RMS {spec.variants[0]} per grid point "
                  f"(paired median; above 1 {spec.variants[0]} wins)", "",
                  "| variant | " + " | ".join(names) + " | pairs | ratio |",
                  "|---|" + "---:|" * (len(names) + 2)]
        lines += [f"| {r['variant']} | " + " | ".join(f"{r[n]:g}" for n in names)
                  + f" | {r['pairs']} | {r['ratio']:.3g} |" for r in ratios]
    lines += ["", *[f"![{p.stem}]({p.name})" for p in figures], ""]
    return "\n".join(lines)


def write_report(spec: CampaignSpec, data: dict, summary: dict, out: Path,
                 command: str) -> Path:
    """report.md, summary.json and the figures in ``out``; the report's path."""
    out = Path(out)
    figures = [p for p in (
        plot_error_vs_parameters(spec, data, out / "error_vs_parameters.png"),
        plot_robustness_map(spec, data, out / "robustness_map.png"),
        plot_rms_cdf(spec, data, out / "rms_cdf.png"),
        plot_variant_ratio(spec, data, out / "variant_ratio.png")) if p is not None]
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    report = out / "report.md"
    report.write_text(markdown(spec, summary, figures, command, data), encoding="utf-8")
    LOG.info("campaign report: %s", report)
    return report
