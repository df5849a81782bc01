"""Scores of a closed-loop run, computed over an evaluation window."""
from __future__ import annotations

import numpy as np

from .closed_loop import LoopLog


def rms(values) -> float:
    """Root mean square of ``values``."""
    values = np.asarray(values, dtype=float)
    return float(np.sqrt(np.mean(values ** 2)))


def load_stiffness(load_force, position_error) -> float:
    """Load force over the position deviation it causes [N/m].

    The least-squares fit of ``e = -F / K`` over the window:
    ``K = -sum(F^2) / sum(F e)``. For a constant load this is
    ``F / |mean deviation|``; for a sinusoidal one it weighs the deviation
    in phase with the load. Positive F pushes the piston in (negative e), so
    a stiff axis gives a large positive K; a negative K means the
    deviation leans into the load (over-compensation). ``inf`` when the
    error has no component along the load at all.
    """
    load_force = np.asarray(load_force, dtype=float)
    position_error = np.asarray(position_error, dtype=float)
    projection = float(np.dot(load_force, position_error))
    if projection == 0.0:
        return float("inf")
    return -float(np.dot(load_force, load_force)) / projection


def run_metrics(log: LoopLog, evaluation_start: float, stroke: float | None = None) -> dict:
    """Metrics of one run from ``evaluation_start`` [s] to its end.

    Returns
    -------
    dict
        ``rms_error_m``, ``max_error_m`` (x_p - x_d), ``load_stiffness_N_per_m``,
        ``velocity_est_rms_m_s`` (velocity the law used minus the true one),
        ``force_est_rms_N`` (HOSM load estimate minus the load force),
        ``u_max_abs``, ``u_saturated_fraction`` (|u| >= 1, whole run); with
        ``stroke`` [m] also ``saturation_fraction`` (share of samples of the
        whole run with |u_unsat| > 1 or not finite: the law asked for more than
        the valve has) and ``end_stop_contact`` (the true piston left
        ``[0, stroke]`` at some sample: it touched an end stop).
    """
    window = log.time >= evaluation_start
    error = log.tracking_error[window]
    extra = {} if stroke is None else {
        "saturation_fraction": float(np.mean(~(np.abs(log.u_unsat) <= 1.0))),
        "end_stop_contact": bool(np.any((log.position < 0.0) | (log.position > stroke)))}
    return {
        "rms_error_m": rms(error),
        "max_error_m": float(np.max(np.abs(error))),
        "load_stiffness_N_per_m": load_stiffness(log.load_force[window], error),
        "velocity_est_rms_m_s": rms(log.v_hat[window] - log.velocity[window]),
        "force_est_rms_N": rms(log.f_ext_hat[window] - log.load_force[window]),
        "u_max_abs": float(np.max(np.abs(log.u))),
        "u_saturated_fraction": float(np.mean(np.abs(log.u) >= 1.0)),
        **extra,
    }


def all_finite(log: LoopLog) -> bool:
    """True if no logged signal holds NaN or Inf."""
    return all(np.all(np.isfinite(value)) for value in log.arrays().values())
