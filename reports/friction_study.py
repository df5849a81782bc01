"""Figures and tables of docs/cascade.md: what friction does to the loop, before and after.

Run ``python -m reports.friction_study [--out docs/figures]``. It writes

* ``damping_vs_friction.png`` -- least-damped mode of the sampled loop
  (design.analysis.sampled_loop) against the friction slope b, paper's law
  (noise-level and large-amplitude Coulomb describing function) and default
  law (mid-stroke and the worst over the stroke);
* ``damping_vs_valve.png`` -- the paper's law at zero friction: the oil
  column's damping against the valve's bandwidth (the cause);
* ``standstill_psd.png`` -- predicted and simulated velocity spectra at rest
  (truth plant, friction replaced by b v, generated C);
* ``friction_campaign.png`` -- RMS error of experiments 1 and 2 against the
  truth's friction factor, both laws, nominal and matching compensation
  (sim/robustness.py);
* ``frictionless_experiment_1.png`` -- experiment 1 on the frictionless truth
  plant, both laws;

and prints Markdown tables (the numbers docs/cascade.md, docs/simulator.md and
README.md quote): the friction campaign, both laws over noise seeds, and the
default law on truth plants the design does not describe (valve, delay,
mass, bulk modulus, supply).
"""
from __future__ import annotations

import argparse
import logging
import math
import sys
from pathlib import Path

import numpy as np

from design import load_params
from design.analysis import sampled_loop as sl
from design.controller import DEFAULT_LAW, PAPER_LAW, law_gains
from sim.experiments import make_setup
from sim.plant import load_truth_params
from sim.robustness import (
    FRICTION_FACTORS,
    Case,
    cases,
    friction_grid,
    friction_grid_logs,
    worst_ratio,
)
from sim.standstill import standstill_inputs, velocity_psd, viscous_truth

from .plots import plt, save_figure

LOG = logging.getLogger(__name__)
DEFAULT_OUT = Path("docs") / "figures"
MM = 1e3
SLOPES = np.concatenate([[0.0], np.geomspace(1.0, 1e4, 17)])   #: b [N s/m]
POSITIONS = (0.005, 0.14, 0.235, 0.465)                          #: x_p [m] of the worst case
LOAD = 200.0
VARIANTS = ("proposed", "paper")
LABELS = {"proposed": "default (valve-aware)", "paper": "paper's law, printed gains"}


def damping_figure(params, path: Path) -> Path:
    """Least-damped mode against b for both laws (the figure of 'which loop loses damping')."""
    curves = {}
    for law, hooks, label in [(PAPER_LAW, sl.Hooks(), "paper's law, sign(v_hat) at noise level"),
                              (PAPER_LAW, sl.Hooks(coulomb="large"),
                               "paper's law, large amplitude"),
                              (DEFAULT_LAW, sl.Hooks(), "default law, x_p = 0.14 m")]:
        results = sl.stroke_sweep(params, law, law_gains(params, law), (0.14,), SLOPES,
                                  load=LOAD, hooks=hooks)
        curves[label] = [r.least_damped for r in results]
    worst = sl.stroke_sweep(params, DEFAULT_LAW, law_gains(params, DEFAULT_LAW), POSITIONS,
                            SLOPES, load=LOAD)
    curves["default law, worst of x_p = 5, 140, 235, 465 mm"] = [
        min((worst[i + k * len(SLOPES)].least_damped for k in range(len(POSITIONS))),
            key=lambda mode: mode.damping) for i in range(len(SLOPES))]
    fig, (ax, ax_f) = plt.subplots(2, 1, figsize=(9.0, 8.0), sharex=True)
    b = np.where(SLOPES > 0, SLOPES, 0.3)
    for label, modes in curves.items():
        ax.plot(b, [m.damping for m in modes], "o-", ms=3, label=label)
        ax_f.plot(b, [m.frequency_hz for m in modes], "o-", ms=3, label=label)
    for a in (ax, ax_f):
        a.set_xscale("log")
        a.grid(True, alpha=0.3)
        for slope, text in ((params.friction_viscous, "sliding nu"),
                            (100 * params.friction_viscous, "stuck ~F_s/v_eps")):
            a.axvline(slope, color="k", lw=0.6, ls=":")
            a.text(slope, a.get_ylim()[1], text, rotation=90, va="top", fontsize=7)
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_ylabel("damping of the least-damped mode [-]")
    ax.set_ylim(-0.35, 0.45)
    ax.legend(fontsize=8)
    ax_f.set_yscale("log")
    ax_f.set_ylabel("its frequency [Hz]")
    ax_f.set_xlabel("friction slope b = dF_r/dv of the plant [N s/m] (0 drawn at 0.3)")
    fig.suptitle(f"Sampled loop at rest under {LOAD:g} N, "
                 f"{params.valve_natural_frequency / (2 * math.pi):g} Hz valve")
    fig.tight_layout()
    return save_figure(fig, path)


def valve_figure(params, path: Path) -> Path:
    """The paper's law without friction against the valve bandwidth: the valve is the cause."""
    bandwidths = np.geomspace(40.0, 5000.0, 14)
    gains = law_gains(params, PAPER_LAW)
    controller = sl.LinearController(params, PAPER_LAW)
    rows = []
    for hz in bandwidths:
        hooks = sl.Hooks(valve_frequency=2 * math.pi * hz, coulomb="large")
        oil = [m for m in sl.analyse(params, PAPER_LAW, gains,
                                     sl.OperatingPoint(0.14, LOAD, 0, 0.0), hooks=hooks,
                                     controller=controller).modes if m.frequency_hz > 90.0]
        rows.append(min(oil, key=lambda mode: mode.damping))
    fig, ax = plt.subplots(figsize=(8.0, 4.5))
    ax.semilogx(bandwidths, [m.damping for m in rows], "o-")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.axvline(params.valve_natural_frequency / (2 * math.pi), color="k", ls=":", lw=0.8)
    ax.set_xlabel("valve natural frequency [Hz] (the bench's dotted)")
    ax.set_ylabel("oil-column damping, no friction [-]")
    ax.set_title("Paper's law and gains at 0.14 m, large amplitude: the valve lag undamps it")
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, path)


def psd_figure(params, path: Path) -> Path:
    """Predicted against simulated velocity spectra at rest, default law, three slopes."""
    truth = load_truth_params(design=params)
    fig, axes = plt.subplots(1, 3, figsize=(14.0, 4.2), sharey=True)
    for ax, slope in zip(axes, (0.0, params.friction_viscous, 1000.0), strict=True):
        gains = np.array(law_gains(params, DEFAULT_LAW))
        gains[3] = gains[4] = 0.0
        setup = make_setup("c", truth=viscous_truth(truth, slope))
        log = setup.run(standstill_inputs(setup.truth, gains, 20.0, 0.14, LOAD))
        after = log.time > 1.0
        freq, simulated = velocity_psd(log.velocity[after], params.sample_time)
        predicted = sl.analyse(params, DEFAULT_LAW, gains, sl.OperatingPoint(0.14, LOAD, 0, slope))
        row = np.zeros(predicted.matrices["A"].shape[0])
        row[1] = 1.0
        ax.semilogy(freq[1:], simulated[1:], label="truth plant, generated C")
        ax.semilogy(freq[1:], predicted.psd(freq[1:], row), "--", label="sampled-loop analysis")
        mode = predicted.least_damped
        ax.set_title(f"b = {slope:g} N s/m: least damped {mode.frequency_hz:.0f} Hz, "
                     f"zeta {mode.damping:+.3f}", fontsize=9)
        ax.set_xlabel("frequency [Hz]")
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("PSD of the piston velocity [(m/s)^2/Hz]")
    axes[0].legend(fontsize=8)
    fig.suptitle("At rest under 200 N, default law, friction compensation off")
    fig.tight_layout()
    return save_figure(fig, path)


def campaign_figure(results, path: Path) -> Path:
    """RMS error against the truth's friction factor, per experiment, law, compensation."""
    fig, axes = plt.subplots(1, 2, figsize=(12.0, 4.5))
    for ax, experiment in zip(axes, ("sine-squared", "sinusoidal"), strict=True):
        for variant in VARIANTS:
            for compensation, style in (("nominal", "o-"), ("matching", "s--")):
                rms = [results[Case(experiment, f, "nominal" if f == 1.0 else compensation),
                               variant]["rms_error_m"] * MM for f in FRICTION_FACTORS]
                ax.semilogy(FRICTION_FACTORS, rms, style,
                            label=f"{LABELS[variant]}, {compensation} compensation")
        ax.set_xlabel("truth friction / parameter file's [-]")
        ax.set_ylabel("RMS tracking error [mm]")
        ax.set_title(experiment)
        ax.grid(True, alpha=0.3, which="both")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    return save_figure(fig, path)


def frictionless_figure(logs, path: Path) -> Path:
    """Experiment 1 on the frictionless truth plant: error and u, both laws."""
    case = Case("sine-squared", 0.0, "matching")
    fig, axes = plt.subplots(2, 2, figsize=(12.0, 6.0), sharex=True)
    for column, variant in enumerate(VARIANTS):
        log = logs[case, variant]
        axes[0, column].plot(log.time, log.tracking_error * MM, color="C3")
        axes[0, column].set_ylabel("x_p - x_d [mm]")
        axes[0, column].set_title(f"{LABELS[variant]}, no friction")
        axes[1, column].plot(log.time, log.u, lw=0.6)
        axes[1, column].set_ylabel("valve command u [-]")
        axes[1, column].set_xlabel("time [s]")
        for ax in axes[:, column]:
            ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, path)


def campaign_table(results) -> str:
    """Markdown: one row per case, both laws."""
    lines = ["| experiment | truth friction | compensation | paper's law: RMS [mm] / saturated "
             "| default: RMS [mm] / max [mm] / saturated | default: standstill p-p [mm] "
             "| default: v_hat err [mm/s] | default: F_ext err [N] |",
             "|---|---|---|---:|---:|---:|---:|---:|"]
    for case in cases():
        paper, default = results[case, "paper"], results[case, "proposed"]
        lines.append(
            f"| {case.experiment} | x{case.friction_factor:g} | {case.compensation} | "
            f"{paper['rms_error_m'] * MM:.2f} / {100 * paper['u_saturated_fraction']:.0f} % | "
            f"{default['rms_error_m'] * MM:.4f} / {default['max_error_m'] * MM:.3f} / "
            f"{100 * default['u_saturated_fraction']:.0f} % | "
            f"{default['standstill_pp_m'] * MM:.3f} | "
            f"{default['velocity_est_rms_m_s'] * MM:.1f} | {default['force_est_rms_N']:.1f} |")
    for experiment in ("sine-squared", "sinusoidal"):
        for variant in VARIANTS:
            ratio, case = worst_ratio(results, experiment, variant)
            lines.append(f"\n{experiment}, {LABELS[variant]}: worst RMS {ratio:.2f}x the nominal "
                         f"case ({case.label})")
    return "\n".join(lines)


#: Truth-plant changes the design does not know of (mismatch factors, delay).
MISMATCHES: dict[str, dict[str, object]] = {"valve 40 Hz": {"valve_frequency_factor": 0.5},
    "valve 150 Hz": {"valve_frequency_factor": 150.0 / 80.0},
    "valve 1 kHz": {"valve_frequency_factor": 12.5},
    "computation delay": {"computation_delay": True},
    "mass x1.3": {"moving_mass_factor": 1.3},
    "E' x0.7": {"bulk_modulus_factor": 0.7},
    "E' x1.3": {"bulk_modulus_factor": 1.3},
    "supply x0.8": {"supply_pressure_factor": 0.8}}
#: Noise seeds of the spread table (None: the truth file's).
SEEDS = (None, 1, 2, 3, 4)


def mismatch_table() -> str:
    """Markdown: the default law on truth plants the design does not describe exactly."""
    truth = load_truth_params(design=load_params())
    grid = [Case(e, f, c) for e in ("sine-squared", "sinusoidal")
            for f, c in ((0.0, "nominal"), (1.0, "nominal"), (2.0, "matching"))]
    lines = ["| truth plant | " + " | ".join(c.label for c in grid) + " |",
             "|---|" + "---:|" * len(grid)]
    for label, changes in MISMATCHES.items():
        results = friction_grid(grid, truth=truth.with_overrides(**changes))
        cells = [f"{results[c, 'proposed']['rms_error_m'] * MM:.3f} mm / "
                 f"{100 * results[c, 'proposed']['u_saturated_fraction']:.0f} %" for c in grid]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def seed_table() -> str:
    """Markdown: RMS error of both laws over noise seeds (the paper's loop is chaotic)."""
    truth = load_truth_params(design=load_params())
    lines = ["| noise seed | exp 1 paper's law [mm] | exp 1 default [mm] | exp 2 paper's law [mm] "
             "| exp 2 default [mm] |", "|---|---:|---:|---:|---:|"]
    grid = [Case("sine-squared", 1.0, "nominal"), Case("sinusoidal", 1.0, "nominal")]
    for seed in SEEDS:
        changes = {} if seed is None else {"noise_seed": seed}
        results = friction_grid(grid, VARIANTS, truth=truth.with_overrides(**changes))
        cells = [f"{results[c, v]['rms_error_m'] * MM:.4g}" for c in grid for v in
                 ("paper", "proposed")]
        lines.append(f"| {'file' if seed is None else seed} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


#: Data-sheet valve bandwidths [Hz] the rules are applied to in :func:`valve_design_table`.
DESIGN_VALVES_HZ = (40.0, 80.0, 150.0, 300.0, 1000.0)


def valve_design_table() -> str:
    """Markdown: the rules applied to the bench with other valves (design and truth alike).

    For each data-sheet bandwidth: the designed k_0 and c_a, the worst
    least-damped mode of the sampled loop over the stroke at zero friction,
    and experiment 1 on the frictionless truth plant with that valve (the
    symbolic controller of that design: no generated C exists for it).
    """
    from dataclasses import replace

    from design.build import build_design
    from design.controller import default_gains
    from design.gain_rules import valve_aware_design
    from sim.closed_loop import run_closed_loop
    from sim.controllers import SymbolicController
    from sim.experiments import Setup, experiment_spec, loop_inputs
    from sim.plant import build_truth_plant

    base = load_params()
    truth = load_truth_params(design=base)
    lines = ["| valve [Hz] | k0 [1/s] | c_a | worst zeta, no friction (x_p) "
             "| exp 1, no friction: RMS / saturated |", "|---:|---:|---:|---|---:|"]
    for hz in DESIGN_VALVES_HZ:
        params = replace(base, valve_natural_frequency=2 * math.pi * hz)
        design = valve_aware_design(params)
        worst = min(sl.stroke_sweep(params, DEFAULT_LAW, default_gains(params), POSITIONS),
                    key=lambda r: r.least_damped.damping)
        plant = build_truth_plant(truth.with_overrides(design=params, friction_factor=0.0))
        built = build_design(params)
        setup = Setup(design=built, truth=plant.truth, plant=plant,
                      controller=SymbolicController(built.controller_step),
                      gains=default_gains(params))
        spec = experiment_spec("sine-squared", params.stroke)
        gains = default_gains(params)
        gains[3] = gains[4] = 0.0
        log = run_closed_loop(plant, setup.controller, loop_inputs(setup, spec, gains, (1, 1, 0)))
        window = log.time >= spec.evaluation_start
        rms = float(np.sqrt(np.mean(log.tracking_error[window] ** 2)))
        lines.append(f"| {hz:g} | {design.force_gain:.1f} | {design.acceleration_factor:.3f} | "
                     f"{worst.least_damped.damping:+.3f} at {worst.point.position:g} m | "
                     f"{rms * MM:.3f} mm / {100 * np.mean(np.abs(log.u) >= 1):.0f} % |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Write the figures into ``--out`` and print the campaign tables."""
    parser = argparse.ArgumentParser(prog="python -m reports.friction_study",
                                     description="figures and tables of docs/cascade.md")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="figure folder")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    params = load_params()
    LOG.info("linear analysis")
    damping_figure(params, args.out / "damping_vs_friction.png")
    valve_figure(params, args.out / "damping_vs_valve.png")
    LOG.info("standstill spectra")
    psd_figure(params, args.out / "standstill_psd.png")
    LOG.info("friction campaign")
    results, logs = friction_grid_logs(cases(), variants=VARIANTS)
    campaign_figure(results, args.out / "friction_campaign.png")
    frictionless_figure(logs, args.out / "frictionless_experiment_1.png")
    sys.stdout.write(campaign_table(results) + "\n\n")
    LOG.info("noise seeds")
    sys.stdout.write(seed_table() + "\n\n")
    LOG.info("truth plants the design does not describe")
    sys.stdout.write(mismatch_table() + "\n\n")
    LOG.info("the rules with other valves")
    sys.stdout.write(valve_design_table() + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
