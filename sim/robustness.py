"""The paper's experiments on truth plants whose friction differs from the parameter file.

Seal friction drops with temperature and wear and rises with new seals, so
the loop must not depend on it ("the loop
must not need friction to be stable"). :func:`friction_grid` runs a load
experiment on the truth plant with its friction scaled by each factor
(``[mismatch] friction_factor``: Coulomb, static and viscous together), with
the friction compensation either at the parameter file's nominal values or
matching the truth, and scores each run (:func:`robustness_metrics`).

``hydrosmc``'s figures and tables of it: reports/friction_study.py; the
acceptance tests: tests/test_friction_robustness.py.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from design import load_params

from .experiment_file import load_experiments
from .experiments import Setup, make_setup, run_load_experiment
from .metrics import all_finite, run_metrics
from .plant import load_truth_params

LOG = logging.getLogger(__name__)

#: Truth friction factors of the campaign: none, a quarter, half, nominal, double.
FRICTION_FACTORS = (0.0, 0.25, 0.5, 1.0, 2.0)
#: Friction compensation of the controller: the file's values, or the truth's.
COMPENSATIONS = ("nominal", "matching")
#: Windows [s] in which each experiment is at rest (reference constant, load
#: faded in): after the move of experiment 1, before the motion of experiment 2.
STANDSTILL = {"sine-squared": (4.0, 6.0), "sinusoidal": (0.8, 1.0)}


@dataclass(frozen=True)
class Case:
    """One run of the campaign."""

    experiment: str               #: "sine-squared" or "sinusoidal"
    friction_factor: float        #: truth friction / parameter file's [-]
    compensation: str             #: "nominal" or "matching"

    @property
    def label(self) -> str:
        return f"{self.experiment} x{self.friction_factor:g} {self.compensation}"


def cases(experiments=("sine-squared", "sinusoidal"), factors=FRICTION_FACTORS,
          compensations=COMPENSATIONS) -> list[Case]:
    """Every (experiment, factor, compensation); at factor 1 'matching' is 'nominal'."""
    return [Case(e, f, c) for e in experiments for f in factors for c in compensations
            if not (f == 1.0 and c == "matching")]


def compensation_values(setup: Setup, case: Case) -> tuple[float, float]:
    """(nu [N s/m], F_c0 [N]) the controller compensates with in ``case``."""
    p = setup.params
    scale = case.friction_factor if case.compensation == "matching" else 1.0
    return p.friction_viscous * scale, p.friction_coulomb * scale


def standstill_peak_to_peak(log, window) -> float:
    """Peak-to-peak of x_p - x_d [m] over ``window`` (s, s): a limit cycle at rest shows here."""
    inside = (log.time >= window[0]) & (log.time < window[1])
    return float(np.ptp(log.tracking_error[inside]))


def rest_window(spec, step: float = 1e-3) -> tuple[float, float]:
    """Where ``spec``'s reference is at rest (s, s): the last fifth of its longest rest.

    The last fifth, as the paper's (0.8, 1.0) s before experiment 2's motion:
    away from the start's transient and from the end of a move.
    """
    t = np.arange(0.0, spec.duration, step)
    _, dx, ddx = (np.asarray(a, dtype=float) for a in spec.reference(t))
    rest = (np.abs(dx) == 0.0) & (np.abs(ddx) == 0.0)
    best, start = (0.0, 0.0), None
    for i, at_rest in enumerate(np.append(rest, False)):
        if at_rest and start is None:
            start = i
        elif not at_rest and start is not None:
            if (i - start) > (best[1] - best[0]) / step:
                best = (t[start], t[i - 1])
            start = None
    return best[1] - 0.2 * (best[1] - best[0]), best[1]


def robustness_metrics(log, case: Case, evaluation_start: float, window=None) -> dict:
    """:func:`sim.metrics.run_metrics`, the standstill peak-to-peak and whether all is finite.

    ``window`` (s, s): where the reference is at rest (default: the paper experiment's).
    """
    metrics = run_metrics(log, evaluation_start)
    window = STANDSTILL[case.experiment] if window is None else window
    metrics["standstill_pp_m"] = standstill_peak_to_peak(log, window)
    metrics["finite"] = all_finite(log)
    return metrics


def friction_grid(case_list, variants=("proposed",), truth=None, c_source="double",
                  setups: dict | None = None, machine=None) -> dict:
    """Run every case of ``case_list`` in each variant; ``{(case, variant): metrics}``.

    One truth plant (and C loop) per friction factor, built from ``truth``
    (default: the shipped truth file) with ``friction_factor`` replaced;
    ``setups`` may hold them from an earlier call (factor -> Setup) and is
    filled in. Logs are not kept (``friction_grid_logs`` keeps them).
    ``machine`` (a design.machine.MachineFolder): its truth plant, C and
    experiments (by the cases' names) instead of the paper's bench.
    """
    results, _ = friction_grid_logs(case_list, variants, truth, c_source, setups, keep=False,
                                    machine=machine)
    return results


def friction_grid_logs(case_list, variants=("proposed",), truth=None, c_source="double",
                       setups: dict | None = None, keep: bool = True, machine=None):
    """:func:`friction_grid` and, if ``keep``, the logs ``{(case, variant): LoopLog}``."""
    setups = {} if setups is None else setups
    specs = load_experiments(machine.experiments) if machine is not None else None
    if truth is None:
        truth = (make_setup("c", machine=machine).truth if machine is not None
                 else load_truth_params(design=load_params()))
    results, logs = {}, {}
    for case in case_list:
        setup = setups.get(case.friction_factor)
        if setup is None:
            overridden = truth.with_overrides(friction_factor=case.friction_factor)
            setup = (make_setup("c", machine=machine, truth=overridden) if machine is not None
                     else make_setup("c", truth=overridden, c_source=c_source))
            setups[case.friction_factor] = setup
        spec = specs[case.experiment] if specs is not None else case.experiment
        window = rest_window(specs[case.experiment]) if specs is not None else None
        result = run_load_experiment(setup, spec,
                                     friction=compensation_values(setup, case), variants=variants)
        for variant in variants:
            metrics = robustness_metrics(result.logs[variant], case, result.spec.evaluation_start,
                                         window)
            results[case, variant] = metrics
            if keep:
                logs[case, variant] = result.logs[variant]
            LOG.info("%s, %s: RMS %.4f mm, %.1f %% saturated", case.label, variant,
                     metrics["rms_error_m"] * 1e3, 100 * metrics["u_saturated_fraction"])
    return results, logs


def worst_ratio(results: dict, experiment: str, variant: str = "proposed") -> tuple[float, Case]:
    """Largest RMS error over the nominal case's (factor 1, nominal) and where it is."""
    nominal = results[Case(experiment, 1.0, "nominal"), variant]["rms_error_m"]
    ratios = {case: m["rms_error_m"] / nominal for (case, v), m in results.items()
              if v == variant and case.experiment == experiment}
    case = max(ratios, key=ratios.__getitem__)
    return ratios[case], case
