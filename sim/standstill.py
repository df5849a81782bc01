"""Standstill runs on the truth plant and the damping of their noise-driven oscillation.

At rest the loop is driven by the sensor noise alone, so the spectrum of the
piston's velocity shows the closed loop's lightly damped modes as peaks. A
second-order resonance fitted to a peak gives the mode's frequency and
damping, which tests/test_sampled_loop.py compares with what the linearized
sampled loop (design.analysis.sampled_loop) predicts.

* :func:`standstill_inputs` -- constant reference and load, the observer
  started at the load (as after a move);
* :func:`viscous_truth` -- the truth plant with its friction replaced by a
  pure viscous slope b (the friction parameter of the linear analysis);
* :func:`fit_resonance` -- frequency and damping of a PSD peak.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy import optimize, signal

from design.controller import VARIANT_MODES, initial_state

from .closed_loop import LoopInputs, sample_times
from .plant import TruthParams, equilibrium_state

#: Welch segment length of the standstill spectra [samples]: 0.5 Hz bins at 1 kHz.
PSD_SEGMENT = 2048


def viscous_truth(truth: TruthParams, slope: float) -> TruthParams:
    """``truth`` whose friction is ``slope`` [N s/m] times v and nothing else.

    The truth plant scales the design file's nu and F_c0 (``friction_factor``);
    here its copy of the design values gets nu = slope, F_c0 = 0 (no Coulomb,
    no Stribeck: both are multiples of F_c0). The controller keeps its own
    design values.
    """
    design = replace(truth.design, friction_viscous=float(slope), friction_coulomb=0.0)
    return truth.with_overrides(design=design, friction_factor=1.0)


def standstill_inputs(truth: TruthParams, gains, duration: float, position: float,
                      load: float, modes=VARIANT_MODES["proposed"]) -> LoopInputs:
    """A run at rest: reference ``position`` [m], load ``load`` [N] from the start.

    The plant starts in equilibrium under the load and the observer with its
    load estimate at it (z_2 = -F/m_k), so what remains is the loop's
    noise-driven motion around the equilibrium.
    """
    params = truth.design
    time = sample_times(duration, truth.sample_time)
    state0 = np.asarray(initial_state(params, position), dtype=float)
    state0[2] = -load / params.moving_mass
    return LoopInputs(
        time=time, reference=np.column_stack([np.full_like(time, position),
                                              np.zeros_like(time), np.zeros_like(time)]),
        load_reference=np.full_like(time, load), gains=np.asarray(gains, dtype=float),
        modes=np.asarray(modes, dtype=float),
        x0=np.asarray(equilibrium_state(truth, position, load)), controller_state0=state0)


@dataclass(frozen=True)
class Resonance:
    """A fitted PSD peak."""

    frequency_hz: float           #: natural frequency of the fitted second-order mode [Hz]
    damping: float                #: its damping ratio [-]


def velocity_psd(values, sample_time: float, segment: int = PSD_SEGMENT):
    """(frequencies [Hz], one-sided Welch PSD) of ``values`` (mean removed)."""
    return signal.welch(np.asarray(values) - np.mean(values), fs=1.0 / sample_time,
                        nperseg=segment)


def fit_resonance(values, sample_time: float, near_hz: float, span: float = 0.35) -> Resonance:
    """:func:`fit_resonance_psd` of the Welch PSD of ``values``."""
    freq, psd = velocity_psd(values, sample_time)
    return fit_resonance_psd(freq, psd, near_hz, span)


def fit_resonance_psd(freq, psd, near_hz: float, span: float = 0.35) -> Resonance:
    """Second-order resonance fitted to a PSD around ``near_hz``.

    The model ``A / ((w_n^2 - w^2)^2 + (2 zeta w_n w)^2) + c`` (a mode driven
    by white noise, on a white floor c) is fitted in log-PSD over
    ``near_hz (1 +- span)``, started from the highest bin and several damping
    guesses; the best fit wins. The same estimator applied to a predicted
    PSD (design.analysis.sampled_loop.LoopAnalysis.psd) and to a simulated one
    compares like with like.
    """
    freq, psd = np.asarray(freq), np.asarray(psd)
    window = (freq > near_hz * (1 - span)) & (freq < near_hz * (1 + span))
    f, p = freq[window], psd[window]
    omega = 2 * math.pi * f

    def residual(q):
        amplitude, f_n, zeta, floor = q
        w_n = 2 * math.pi * f_n
        model = amplitude / ((w_n ** 2 - omega ** 2) ** 2 + (2 * zeta * w_n * omega) ** 2)
        return np.log(model + floor) - np.log(p)

    peak = f[np.argmax(p)]
    best = None
    for zeta in (0.01, 0.03, 0.1, 0.3):
        w_n = 2 * math.pi * peak
        start = [(p.max() - p.min()) * (2 * zeta * w_n * w_n) ** 2, peak, zeta, p.min()]
        fit = optimize.least_squares(residual, start, bounds=([0, f[0], 1e-4, 0],
                                                              [np.inf, f[-1], 2.0, np.inf]))
        if best is None or fit.cost < best.cost:
            best = fit
    if best is None:
        raise ValueError(f"no PSD bins within {span:.0%} of {near_hz} Hz")
    return Resonance(float(best.x[1]), float(best.x[2]))
