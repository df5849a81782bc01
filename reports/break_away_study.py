"""The truth plant's integration error at the break-away, against the stick mode's h |lambda|.

``python -m reports.break_away_study [--friction 1 2 0] [--span 3]`` runs
experiment 1 closed loop once per friction factor (the default controller,
symbolic), then replays its valve command and load reference open loop
with RK4 at the substeps the plant picks and ``span`` more and fewer, and
with CVODES (BDF, rtol 1e-10), and logs per substep count ``h |lambda_max|``,
``h * stick_rate`` and the largest position and pressure differences.
This is how ``sim.plant.stiffness.STICK_STEP_EIGENVALUE`` was chosen
(docs/simulator.md, "Integration"); tests/test_truth_plant.py holds the bound
at the chosen substeps.
"""
from __future__ import annotations

import argparse
import logging

import numpy as np

from design import build_design, load_params
from design.controller import default_gains
from sim.closed_loop import run_closed_loop
from sim.controllers import SymbolicController
from sim.experiments import Setup, experiment_spec, loop_inputs
from sim.plant import N_TRUTH, build_truth_plant, cvodes_step_function, load_truth_params
from sim.plant.stiffness import stick_rate, stiffest_mode

LOG = logging.getLogger(__name__)


def replay(step, x0, u, f_ref) -> np.ndarray:
    """(N, 7) truth states at the samples when ``step`` is fed the recorded inputs."""
    states = np.empty((len(u), N_TRUTH))
    x = np.asarray(x0, dtype=float)
    for k in range(len(u)):
        states[k] = x
        x = np.asarray(step(x, u[k], f_ref[k])).ravel()
    return states


def study(friction_factor: float, span: int) -> list[dict]:
    """One row per substep count around the plant's choice, for one friction factor."""
    params = load_params()
    design = build_design(params)
    truth = load_truth_params(design=params).with_overrides(friction_factor=friction_factor)
    plant = build_truth_plant(truth)
    setup = Setup(design=design, truth=plant.truth, plant=plant,
                  controller=SymbolicController(design.controller_step),
                  gains=np.asarray(default_gains(params)))
    inputs = loop_inputs(setup, experiment_spec("sine-squared", params.stroke), setup.gains,
                         (1.0, 1.0, 0.0))
    log = run_closed_loop(plant, setup.controller, inputs)
    u, f_ref, x0 = log.u_applied, log.load_reference, inputs.x0
    reference = replay(cvodes_step_function(plant), x0, u, f_ref)
    stiffest, stick = stiffest_mode(truth).magnitude, stick_rate(truth)
    rows = []
    chosen = int(plant.truth.substeps or 0)      # resolved by build_truth_plant
    for substeps in range(max(1, chosen - span), chosen + span + 1):
        step = build_truth_plant(plant.truth.with_overrides(substeps=substeps)).step
        states = replay(step, x0, u, f_ref)
        h = plant.truth.sample_time / substeps
        rows.append({"friction_factor": friction_factor, "substeps": substeps,
                     "chosen": substeps == chosen, "h_lambda_max": h * stiffest,
                     "h_stick_rate": h * stick,
                     "position_error_m": float(np.abs(states[:, 0] - reference[:, 0]).max()),
                     "pressure_error_pa": float(np.abs(states[:, 2:4]
                                                       - reference[:, 2:4]).max())})
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--friction", type=float, nargs="+", default=[1.0, 2.0, 0.0],
                        help="truth friction factors (default 1 2 0)")
    parser.add_argument("--span", type=int, default=3,
                        help="substep counts either side of the plant's choice (default 3)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    for factor in args.friction:
        for row in study(factor, args.span):
            LOG.info("friction x%.2g substeps %2d%s h|lambda_max| %.3f h*stick_rate %.3f: "
                     "%.3g m, %.3g Pa", row["friction_factor"], row["substeps"],
                     " (chosen)" if row["chosen"] else "", row["h_lambda_max"],
                     row["h_stick_rate"], row["position_error_m"], row["pressure_error_pa"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
