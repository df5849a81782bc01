"""Files of an experiment run: JSON metrics, PNG figures, Markdown tables.

Shared by ``hydrosmc sim`` (hydrosmc/commands/sim.py) and ``hydrosmc demo``
(reports/demo.py). JSON never holds NaN or Infinity (not valid JSON): a
non-finite metric is written as null.
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

from design.controller import DEFAULT_LAW, PAPER_LAW, variant_law
from sim.plant import truth_friction_force

from . import plots

MM = 1e3
#: Top-level keys of every run's JSON that name the machine, its files and its reference
#: (``sim.experiments.run_context``).
CONTEXT_KEYS = ("machine", "params_sha256", "c_sha256", "move_m", "reference_peak_speed_m_s",
                "valve_limited_speed_m_s")


def json_safe(value):
    """``value`` with numpy scalars as floats and non-finite floats as None."""
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


def stdout_json(result) -> dict:
    """The object ``hydrosmc sim NAME --json`` prints (schema in docs/simulator.md)."""
    full = result.to_json()
    keys: tuple[str, ...]
    if result.spec.kind == "friction-id":
        keys = ("experiment", *CONTEXT_KEYS, "identified", "truth", "gains")
    else:
        keys = ("experiment", "load_peak_N", *CONTEXT_KEYS, "runs")
    return json_safe({key: full[key] for key in keys})


def truth_friction_curve(truth):
    """v [m/s] -> the truth plant's friction force [N] (numpy), for the Fig. 4 plot."""
    def curve(velocity):
        return np.array([float(truth_friction_force(truth, v)) for v in np.ravel(velocity)])
    return curve


def save_experiment(result, folder, setup) -> dict:
    """Write ``metrics.json`` and the figures of ``result`` into ``folder``.

    Returns
    -------
    dict
        ``{"metrics": path, "figures": [paths]}``.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    name = result.spec.name
    metrics = dict(result.to_json())
    metrics["controller"] = setup.controller_kind
    metrics["truth_file"] = setup.truth.source
    metrics["params_file"] = str(setup.params_path) if setup.params_path else None
    metrics["c_source"] = str(setup.c_dir) if setup.c_dir is not None else None
    if result.spec.kind == "friction-id":
        figures = [plots.parameter_convergence_figure(result, folder / "parameter_convergence.png"),
                   plots.friction_curve_figure(result, truth_friction_curve(setup.truth),
                                               folder / "friction_curve.png")]
    else:
        # one figure per law family: the default law's variants (with the super-twisting
        # laws, which are the default law with another outer loop), then the paper's
        groups = {DEFAULT_LAW: [v for v in result.logs if variant_law(v) != PAPER_LAW],
                  PAPER_LAW: [v for v in result.logs if variant_law(v) == PAPER_LAW]}
        figures = ([plots.load_experiment_figure(result, folder / f"{name}.png",
                                                 groups[DEFAULT_LAW])]
                   if groups[DEFAULT_LAW] else [])
        if groups[PAPER_LAW]:
            figures.append(plots.load_experiment_figure(
                result, folder / f"{name}_paper.png", groups[PAPER_LAW],
                f"{result.spec.title}: the paper's law and gains (reference)"))
    path = folder / "metrics.json"
    temporary = folder / ".metrics.json.tmp"
    temporary.write_text(json.dumps(json_safe(metrics), indent=2, sort_keys=True) + "\n",
                         encoding="utf-8")
    os.replace(temporary, path)          # never a half-written metrics.json
    return {"metrics": path, "figures": figures}


def _number(value, scale=1.0, digits=3) -> str:
    if value is None or not math.isfinite(value):
        return "inf" if value == math.inf else "n/a"
    return f"{value * scale:.{digits}g}"


def comparison_table(result) -> str:
    """Markdown table: one row per variant, the load experiment's metrics."""
    lines = ["| variant | RMS error [mm] | max error [mm] | load stiffness [N/m] | "
             "velocity est. RMS [m/s] | force est. RMS [N] | RMS vs proposed |",
             "|---|---:|---:|---:|---:|---:|---:|"]
    proposed = result.metrics.get("proposed", {}).get("rms_error_m")
    for variant, m in result.metrics.items():
        ratio = (m["rms_error_m"] / proposed) if proposed else float("nan")
        lines.append(
            f"| {variant} | {_number(m['rms_error_m'], MM)} | {_number(m['max_error_m'], MM)} | "
            f"{_number(m['load_stiffness_N_per_m'])} | {_number(m['velocity_est_rms_m_s'])} | "
            f"{_number(m['force_est_rms_N'])} | {ratio:.1f}x |")
    return "\n".join(lines)


def friction_table(result) -> str:
    """Markdown table: identified against truth friction parameters."""
    nu, f_c = result.identified
    nu_t, f_t = result.truth
    return "\n".join([
        "| parameter | identified | truth plant | error |",
        "|---|---:|---:|---:|",
        f"| viscous nu [N s/m] | {nu:.2f} | {nu_t:.2f} | {100 * (nu / nu_t - 1):+.1f} % |",
        f"| Coulomb F_c0 [N] | {f_c:.2f} | {f_t:.2f} | {100 * (f_c / f_t - 1):+.1f} % |"])
