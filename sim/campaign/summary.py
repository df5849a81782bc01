"""Scores of a campaign's results: success per criterion, percentiles, worst cases, sensitivity.

A run succeeds when it ran (no error) and meets every [success] entry of the
file; each criterion is also reported on its own. The sensitivity of a
metric to a parameter is Spearman's rank correlation over the runs of one
variant (monotone, scale-free; |rho| ranks the parameters); for the sensor
offsets it is taken of |offset|, since either sign moves the piston off.
"""
from __future__ import annotations

import math

import numpy as np

from .spec import FLAG_METRICS, CampaignSpec

PERCENTILES = (50, 95)
WORST = 5


def columns(table) -> dict[str, np.ndarray]:
    """A pyarrow Table as name -> numpy array."""
    return {name: np.asarray(table.column(name).to_pylist()) for name in table.column_names}


def criteria(spec: CampaignSpec, data: dict) -> dict[str, np.ndarray]:
    """Per [success] entry, a bool per run (a failed run meets none)."""
    ran = data["error"] == ""
    result = {}
    for name, bound in spec.success.items():
        values = data[name]
        if name in FLAG_METRICS:
            ok = values.astype(bool) == bound
        else:
            ok = np.asarray(values, dtype=float) <= bound     # NaN: not met
        result[name] = ok & ran
    return result


def success(spec: CampaignSpec, data: dict) -> np.ndarray:
    ok = data["error"] == ""
    for met in criteria(spec, data).values():
        ok = ok & met
    return ok


def _ranks(values: np.ndarray) -> np.ndarray:
    order = np.argsort(values, kind="stable")
    ranks = np.empty(len(values))
    ranks[order] = np.arange(len(values))
    return ranks


def spearman(x: np.ndarray, y: np.ndarray) -> float:
    """Spearman's rho of the finite pairs (NaN if fewer than 3 or a constant)."""
    keep = np.isfinite(x) & np.isfinite(y)
    if keep.sum() < 3 or np.ptp(x[keep]) == 0 or np.ptp(y[keep]) == 0:
        return math.nan
    return float(np.corrcoef(_ranks(x[keep]), _ranks(y[keep]))[0, 1])


def _magnitude(name: str, values: np.ndarray) -> np.ndarray:
    """|offset| for the sensor offsets: the error grows with either sign."""
    return np.abs(values) if "offset" in name else values


def _percentiles(values: np.ndarray) -> dict:
    finite = values[np.isfinite(values)]
    if not len(finite):
        return {**{f"p{p}": None for p in PERCENTILES}, "max": None}
    return {**{f"p{p}": float(np.percentile(finite, p)) for p in PERCENTILES},
            "max": float(finite.max())}


def summarize(spec: CampaignSpec, data: dict) -> dict:
    """Per variant: success rate (overall and per criterion), percentiles, worst, sensitivity."""
    ok = success(spec, data)
    met = criteria(spec, data)
    names = spec.parameter_names
    varied = [n for n in names if n in spec.vary or n in spec.grid]
    variants = {}
    for variant in spec.variants:
        mine = data["variant"] == variant
        rms = np.asarray(data["rms_error_m"], dtype=float)[mine]
        saturation = np.asarray(data["saturation_fraction"], dtype=float)[mine]
        order = np.argsort(np.where(np.isfinite(rms), rms, np.inf))[::-1][:WORST]
        ids = data["run_id"][mine]
        worst = [{"run_id": int(ids[i]), "rms_error_m": float(rms[i]),
                  "error": str(data["error"][mine][i]),
                  **{n: float(data[n][mine][i]) for n in names}} for i in order]
        sensitivity = {n: spearman(_magnitude(n, np.asarray(data[n], dtype=float)[mine]), rms)
                       for n in varied}
        ranking = sorted(sensitivity, key=lambda n: -abs(sensitivity[n])
                         if math.isfinite(sensitivity[n]) else 0.0)
        variants[variant] = {
            "runs": int(mine.sum()),
            "success_rate": float(ok[mine].mean()) if mine.any() else None,
            "criteria": {n: float(m[mine].mean()) for n, m in met.items()},
            "rms_error_m": _percentiles(rms),
            "max_error_m": _percentiles(np.asarray(data["max_error_m"], dtype=float)[mine]),
            "saturation_fraction": {"p95": _percentiles(saturation)["p95"]},
            "worst": worst,
            "sensitivity_rms": {n: sensitivity[n] for n in ranking},
        }
    grid = []
    for point, values in enumerate(spec.grid_points):
        for variant in spec.variants:
            mine = (data["grid_point"] == point) & (data["variant"] == variant)
            rms = np.asarray(data["rms_error_m"], dtype=float)[mine]
            grid.append({"variant": variant, **values, "runs": int(mine.sum()),
                         "success_rate": float(ok[mine].mean()) if mine.any() else None,
                         "rms_error_m": _percentiles(rms),
                         "saturation_fraction": _percentiles(np.asarray(
                             data["saturation_fraction"], dtype=float)[mine])})
    return {"runs": int(len(data["run_id"])), "failed_runs": int((data["error"] != "").sum()),
            # the runs' own time on one core each, summed (whichever invocation ran them)
            "compute_seconds": float(np.sum(np.asarray(data["run_seconds"], dtype=float))),
            "variants": variants, "grid": grid}
