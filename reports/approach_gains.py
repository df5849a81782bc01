"""Question 2's evidence beyond the map: the gain rule against each approach's best, and why.

``python -m reports.approach_gains --out out/approach_gains`` writes
``approach_gains.md`` and ``approach_gains.json``:

1. **The rule against each variant's best** on the nominal plant (the paper's
   bench, sine-squared, file noise). Both variants take their load-handling
   gains from the same load class (design/gain_rules.py (R5), (R7)); this
   sweeps that one design number around the rule: the observer's L for
   approach 2 (EOFS, ``proposed``), and C and lambda of the super-twisting
   law for approach 1 (``super-twisting``, the symbolic law with
   ``rate_factor`` / ``surface_factor``, Python loop, about 3 s a run).
2. **Mechanisms per sample time** (nominal noise and valve): the STA's
   chattering (frequency and RMS of the tracking error above
   :data:`CHATTER_BAND_HZ`), each law's load-estimate error (the STA's is
   ``m w``) and the lag of that estimate behind the true load
   (:func:`estimate_lag`).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import logging
from pathlib import Path

import numpy as np

from design.differentiator import levant_gains
from design.gain_rules import valve_aware_design, valve_aware_gains
from design.hosm_observer import OBSERVER_ORDER
from design.super_twisting import super_twisting_step_function
from sim.campaign.sample_time import setup_for_sample_time
from sim.experiments import make_setup, run_load_experiment

LOG = logging.getLogger(__name__)

EXPERIMENT = "sine-squared"
VARIANTS = ("proposed", "super-twisting", "super-twisting-tuned")
OBSERVER_FACTORS = (0.25, 0.5, 1.0, 2.0, 4.0)
RATE_FACTORS = (0.0625, 0.125, 0.25, 0.5, 1.0, 2.0, 4.0)
SURFACE_FACTORS = (0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0)
SAMPLE_TIMES = (0.25e-3, 0.5e-3, 1e-3, 2e-3, 4e-3)
#: Tracking error above this is chattering, below it load tracking [Hz]
#: (the experiment's reference and load are below 2 Hz).
CHATTER_BAND_HZ = 10.0


def eofs_sweep(setup, factors=OBSERVER_FACTORS) -> list[dict]:
    """Approach 2's RMS [m] with the observer's L times each factor (the rule is 1)."""
    lipschitz = valve_aware_design(setup.params).lipschitz
    rows = []
    for factor in factors:
        gains = valve_aware_gains(setup.params, levant_gains(OBSERVER_ORDER, factor * lipschitz))
        m = run_load_experiment(setup, EXPERIMENT, variants=("proposed",),
                                gains=gains).metrics["proposed"]
        rows.append({"L_factor": factor, "rms_error_m": m["rms_error_m"]})
    return rows


def sta_sweep(rate_factors=RATE_FACTORS, surface_factors=SURFACE_FACTORS) -> list[dict]:
    """Approach 1's RMS [m] with C and lambda of rule (R7) times each pair of factors."""
    setup = make_setup(controller="symbolic")
    design = setup.design
    rows = []
    for rate in rate_factors:
        for surface in surface_factors:
            law = super_twisting_step_function(design.params, design.linearizing_input,
                                               rate_factor=rate, surface_factor=surface)
            setup.design = dataclasses.replace(design, controller_step_sta=law)
            m = run_load_experiment(setup, EXPERIMENT,
                                    variants=("super-twisting",)).metrics["super-twisting"]
            LOG.info("STA C x%g, lambda x%g: %.4f mm", rate, surface, m["rms_error_m"] * 1e3)
            rows.append({"C_factor": rate, "lambda_factor": surface,
                         "rms_error_m": m["rms_error_m"]})
    return rows


def estimate_lag(time, truth, estimate) -> float:
    """Delay [s] of ``estimate`` behind ``truth``, least squares: ``F_hat - F ~ -lag dF/dt``.

    A first-order fit, good for lags well below the load's period (0.5 s and
    more here); it reads sub-sample lags that a correlation peak cannot.
    """
    rate = np.gradient(truth, time)
    return float(-np.dot(estimate - truth, rate) / np.dot(rate, rate))


def mechanisms(base, sample_times=SAMPLE_TIMES) -> list[dict]:
    """Per sample time: chattering of the STA, load-estimate error and lag of both laws."""
    rows = []
    for tau in sample_times:
        setup = base if tau == base.params.sample_time else setup_for_sample_time(base, tau)
        result = run_load_experiment(setup, EXPERIMENT, variants=VARIANTS)
        start = result.spec.evaluation_start
        for variant, log in result.logs.items():
            keep = log.time >= start
            t, e = log.time[keep], log.tracking_error[keep]
            spectrum = np.fft.rfft(e - e.mean())
            freq = np.fft.rfftfreq(len(e), t[1] - t[0])
            fast = freq > CHATTER_BAND_HZ
            chatter_rms = float(np.sqrt(2.0 * np.sum(np.abs(spectrum[fast]) ** 2)) / len(e))
            peak = float(freq[fast][np.argmax(np.abs(spectrum[fast]))])
            force_error = log.f_ext_hat[keep] - log.load_force[keep]
            rows.append({
                "sample_time_s": tau, "variant": variant,
                "rms_error_m": result.metrics[variant]["rms_error_m"],
                "chatter_rms_m": chatter_rms, "chatter_peak_hz": peak,
                "load_estimate_rms_N": float(np.sqrt(np.mean(force_error ** 2))),
                "load_estimate_lag_s": estimate_lag(t, log.load_force[keep], log.f_ext_hat[keep]),
                "force_gain": float(setup.gains[0])})
    return rows


def markdown(eofs, sta, mech) -> str:
    lines = ["# Question 2: the gain rule against each approach's best, and why", "",
             f"Nominal plant, `{EXPERIMENT}`; command `python -m reports.approach_gains`.", "",
             "## Approach 2 (EOFS): observer L around the rule", "",
             "| L / rule | RMS [mm] |", "|---:|---:|"]
    lines += [f"| {r['L_factor']:g} | {r['rms_error_m'] * 1e3:.4f} |" for r in eofs]
    lines += ["", "## Approach 1 (super-twisting): C and lambda around the rule", "",
              "| C / rule | " + " | ".join(f"lambda x{s:g}" for s in SURFACE_FACTORS) + " |",
              "|---:|" + "---:|" * len(SURFACE_FACTORS)]
    for rate in RATE_FACTORS:
        cells = [r for r in sta if r["C_factor"] == rate]
        lines.append(f"| {rate:g} | " + " | ".join(f"{r['rms_error_m'] * 1e3:.4f}"
                                                   for r in cells) + " |")
    lines += ["", "## Per sample time (nominal noise and valve)", "",
              "| tau [ms] | variant | k_0 [1/s] | RMS [mm] | error above "
              f"{CHATTER_BAND_HZ:g} Hz, RMS [mm] | its peak [Hz] | load estimate error RMS [N] "
              "| estimate lag [ms] |", "|---:|---|---:|---:|---:|---:|---:|---:|"]
    lines += [f"| {r['sample_time_s'] * 1e3:g} | {r['variant']} | {r['force_gain']:.0f} | "
              f"{r['rms_error_m'] * 1e3:.4f} | {r['chatter_rms_m'] * 1e3:.4f} | "
              f"{r['chatter_peak_hz']:.1f} | {r['load_estimate_rms_N']:.1f} | "
              f"{r['load_estimate_lag_s'] * 1e3:.2f} |" for r in mech]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out/approach_gains"))
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    base = make_setup()
    eofs = eofs_sweep(base)
    mech = mechanisms(base)
    sta = sta_sweep()
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "approach_gains.json").write_text(json.dumps(
        {"eofs": eofs, "super_twisting": sta, "mechanisms": mech}, indent=2) + "\n",
        encoding="utf-8")
    (args.out / "approach_gains.md").write_text(markdown(eofs, sta, mech), encoding="utf-8")
    LOG.info("wrote %s", args.out / "approach_gains.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
