"""PNG figures of the experiments, laid out like the paper's Figs. 3, 4, 6 and 7.

Signals are SI in the logs; mm and bar appear only in axis labels (values
scaled at plotting time).
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")            # files only, no display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from design.parameters import BAR  # noqa: E402  (Pa -> bar, for labels only)

MM = 1e3                          # m -> mm, for labels only
#: |u_unsat| beyond this is drawn at it (the unsaturated law can ask for 1e3).
U_UNSAT_SHOWN = 2.0
VARIANT_LABELS = {"proposed": "proposed (HOSM + compensation)",
                  "no-compensation": "no load compensation",
                  "linear-filter": "linear filter (41), no compensation",
                  "paper": "paper's law and gains (HOSM + compensation)",
                  "paper-no-compensation": "paper's law, no load compensation",
                  "paper-linear-filter": "paper's law, linear filter (41)"}


def save_figure(fig, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def load_experiment_figure(result, path, variants=None, title: str | None = None) -> Path:
    """Fig. 6 / 7 style: one column per variant (default: every variant of ``result``).

    Rows: position and reference [mm]; tracking error [mm]; velocity used by
    the law and reference [m/s]; load force acting on the piston (the truth
    plant's, what a load cell reads) and the HOSM estimate [N]; valve command
    u (saturated) and u before saturation [-]; measured chamber pressures
    p_A, p_B [bar].
    """
    variants = list(result.logs) if variants is None else list(variants)
    fig, axes = plt.subplots(6, len(variants), figsize=(5.0 * len(variants), 14.0),
                             sharex=True, squeeze=False)
    error_limit = max(np.max(np.abs(log.tracking_error)) for log in result.logs.values()) * MM
    for column, variant in enumerate(variants):
        log = result.logs[variant]
        t = log.time
        ax = axes[:, column]
        ax[0].plot(t, log.reference[:, 0] * MM, label="reference $x_{p,d}$")
        ax[0].plot(t, log.position * MM, label="position $x_p$")
        ax[0].set_ylabel("position [mm]")
        ax[0].set_title(VARIANT_LABELS.get(variant, variant))
        ax[1].plot(t, log.tracking_error * MM, color="C3")
        ax[1].set_ylim(-1.05 * error_limit, 1.05 * error_limit)
        ax[1].set_ylabel("error $x_p - x_{p,d}$ [mm]")
        ax[2].plot(t, log.reference[:, 1], label="reference $\\dot x_{p,d}$")
        ax[2].plot(t, log.v_hat, label="estimate used by the law", alpha=0.8)
        ax[2].set_ylabel("velocity [m/s]")
        ax[3].plot(t, log.load_force, label="load force on the piston (truth, load cell)")
        ax[3].plot(t, log.f_ext_hat, label="HOSM estimate $\\hat F_{ext}$", alpha=0.8)
        ax[3].set_ylabel("load force $F_{ext}$ [N]")
        unsat = np.clip(log.u_unsat, -U_UNSAT_SHOWN, U_UNSAT_SHOWN)
        ax[4].plot(t, unsat, color="C7", lw=0.8, label="$u$ before saturation (clipped at "
                                                      f"$\\pm${U_UNSAT_SHOWN:g})")
        ax[4].plot(t, log.u, color="C0", lw=0.8, label="$u$ sent to the valve")
        ax[4].set_ylabel("valve command u [-]")
        ax[5].plot(t, log.meas[:, 1] / BAR, label="$p_A$ (measured)")
        ax[5].plot(t, log.meas[:, 2] / BAR, label="$p_B$ (measured)")
        ax[5].set_ylabel("pressure [bar]")
        ax[5].set_xlabel("time [s]")
        metrics = result.metrics[variant]
        ax[1].text(0.02, 0.92, f"RMS {metrics['rms_error_m'] * MM:.2f} mm",
                   transform=ax[1].transAxes, va="top")
        for a in ax:
            a.grid(True, alpha=0.3)
        if column == 0:
            for a in (ax[0], ax[2], ax[3], ax[4], ax[5]):
                a.legend(loc="best", fontsize="small")
    fig.suptitle(result.spec.title if title is None else title)
    fig.tight_layout()
    return save_figure(fig, path)


def parameter_convergence_figure(result, path) -> Path:
    """Fig. 3 style: identified nu and F_c0 over time (truth dashed); position and reference."""
    log, history = result.log, result.history
    t = log.time
    fig, axes = plt.subplots(3, 1, figsize=(8.0, 8.0), sharex=True)
    axes[0].plot(t, history[:, 0], label="identified $\\hat\\nu$")
    axes[0].axhline(result.truth[0], color="k", ls="--", label="truth plant $\\nu$")
    axes[0].set_ylabel("viscous [N s/m]")
    axes[1].plot(t, history[:, 1], label="identified $\\hat F_{c0}$")
    axes[1].axhline(result.truth[1], color="k", ls="--", label="truth plant $F_{c0}$")
    axes[1].set_ylabel("Coulomb [N]")
    axes[2].plot(t, log.reference[:, 0] * MM, label="reference $x_{p,d}$")
    axes[2].plot(t, log.position * MM, label="position $x_p$", alpha=0.8)
    axes[2].set_ylabel("position [mm]")
    axes[2].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    fig.suptitle("Friction identification: parameter convergence (Fig. 3)")
    fig.tight_layout()
    return save_figure(fig, path)


def friction_curve_figure(result, truth_friction, path) -> Path:
    """Fig. 4 style: identified model (21) against the off-line friction from (22b).

    ``truth_friction`` is a callable v [m/s] -> F_r [N] (the truth plant's
    friction, for reference).
    """
    nu, f_c = result.identified
    offline = result.offline
    fig, ax = plt.subplots(figsize=(7.0, 5.0))
    ax.plot(offline["velocity"], offline["friction"], ".", ms=1.5, alpha=0.3, color="C7",
            label="off-line from (22b), reference acceleration")
    v = np.linspace(np.min(offline["velocity"]), np.max(offline["velocity"]), 801)
    ax.plot(v, nu * v + f_c * np.sign(v), color="C0", lw=2,
            label=f"identified (21): $\\nu$ = {nu:.1f} N s/m, $F_{{c0}}$ = {f_c:.1f} N")
    ax.plot(v, truth_friction(v), color="k", ls="--", lw=1, label="truth plant friction")
    ax.set_xlabel("velocity [m/s]")
    ax.set_ylabel("friction force [N]")
    ax.set_ylim(np.percentile(offline["friction"], 0.5) - 20,
                np.percentile(offline["friction"], 99.5) + 20)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    ax.set_title("Friction model from on-line identification (Fig. 4)")
    fig.tight_layout()
    return save_figure(fig, path)
