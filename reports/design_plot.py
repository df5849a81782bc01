"""``DIR/design.png``: the modes of a machine's designed loop, damping against frequency.

One marker per closed-loop mode at every operating point that
design.analysis.gain_design analyses; the dominant band (up to 2 k_0) and
the required damping 0.5 drawn in, so the plot shows what limits the loop.
"""
from __future__ import annotations

import io
import math

import matplotlib

matplotlib.use("Agg")            # files only, no display
import matplotlib.pyplot as plt  # noqa: E402

from design.analysis.gain_design import DOMINANT_BAND, MIN_DAMPING, GainDesign  # noqa: E402


def design_plot_png(design: GainDesign, name: str) -> bytes:
    """The PNG (bytes) of every analysed mode: frequency [Hz] against damping [-]."""
    fig, ax = plt.subplots(figsize=(7.0, 4.2))
    styles = {"none": ("o", "tab:red"), "sliding": ("s", "tab:blue")}
    shown = set()
    for p in design.points:
        marker, colour = styles[p.friction]
        label = f"friction {p.friction}" if p.friction not in shown else None
        shown.add(p.friction)
        ax.scatter([m[0] for m in p.modes], [m[1] for m in p.modes], marker=marker,
                   facecolors="none", edgecolors=colour, label=label, s=28)
    band_hz = DOMINANT_BAND * design.k0 / (2 * math.pi)
    ax.axvspan(1.0, band_hz, color="0.9", zorder=0,
               label=f"dominant band (<= {DOMINANT_BAND:g} k0)")
    ax.axhline(MIN_DAMPING, color="k", ls="--", lw=0.8, label=f"zeta = {MIN_DAMPING}")
    ax.axhline(0.0, color="k", lw=0.6)
    ax.axvline(design.valve_hz, color="tab:green", ls=":", label=f"valve {design.valve_hz:g} Hz")
    ax.axvline(design.oil_column_min_hz, color="tab:purple", ls=":",
               label=f"slowest oil column {design.oil_column_min_hz:.1f} Hz")
    ax.set_xscale("log")
    ax.set_xlim(left=1.0)
    ax.set_xlabel("mode frequency [Hz]")
    ax.set_ylabel("damping ratio [-]")
    ax.set_title(f"{name}: modes of the designed sampled loop (3 stroke points x 2 directions)",
                 fontsize=9)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110, metadata={"Software": None})
    plt.close(fig)
    return buffer.getvalue()
