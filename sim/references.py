"""Reference trajectories with analytic derivatives, and load-force profiles.

Every trajectory returns ``(x_d, dx_d, ddx_d)`` as arrays over a time grid
(m, m/s, m/s^2), differentiated by hand here and checked against finite
differences in the tests. Load profiles return the load cylinder's force
reference [N] (positive opposes positive motion).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def smooth_ramp(t, start: float, duration: float):
    """0 -> 1 ramp ``sin^2(pi/2 (t - start)/duration)`` and its two derivatives.

    Returns
    -------
    (value, d_value, dd_value) : tuple of ndarray
        Value [-], first [1/s] and second [1/s^2] time derivative.
    """
    t = np.asarray(t, dtype=float)
    phase = np.clip((t - start) / duration, 0.0, 1.0)
    inside = (t > start) & (t < start + duration)
    omega = np.pi / duration
    value = np.sin(0.5 * np.pi * phase) ** 2
    d_value = np.where(inside, 0.5 * omega * np.sin(np.pi * phase), 0.0)
    dd_value = np.where(inside, 0.5 * omega ** 2 * np.cos(np.pi * phase), 0.0)
    return value, d_value, dd_value


@dataclass(frozen=True)
class SineSquared:
    """Sine-squared move from ``start_position`` to ``end_position`` [m].

    ``x_d = x_0 + (x_1 - x_0) sin^2(pi/2 (t - t_0)/T)`` for ``t_0 <= t <= t_0 + T``;
    holds x_0 before and x_1 after. Velocity and acceleration are continuous
    at the start and the end of the move; the acceleration jumps there by
    ``pi^2 (x_1 - x_0)/(2 T^2)`` (finite: the controller feeds it forward).
    """

    start_position: float
    end_position: float
    start_time: float
    move_duration: float

    def __call__(self, t):
        value, d_value, dd_value = smooth_ramp(t, self.start_time, self.move_duration)
        span = self.end_position - self.start_position
        return self.start_position + span * value, span * d_value, span * dd_value


@dataclass(frozen=True)
class SumOfSines:
    """``offset + sum_i a_i sin(2 pi f_i (t - t_0))`` for t >= t_0, faded in.

    The sinusoids are multiplied by a sin^2 fade-in of length ``fade`` [s]
    starting at ``start_time``, so the reference starts at rest at the
    offset (no step in position or velocity when the loop closes). With
    ``fade = 0`` the sines start at t_0 without fade.
    """

    offset: float
    amplitudes: tuple
    frequencies_hz: tuple
    start_time: float = 0.0
    fade: float = 0.0

    def _sines(self, t):
        tau = np.asarray(t, dtype=float) - self.start_time
        s = np.zeros_like(tau)
        ds = np.zeros_like(tau)
        dds = np.zeros_like(tau)
        for amp, freq in zip(self.amplitudes, self.frequencies_hz, strict=True):
            w = 2 * np.pi * freq
            s += amp * np.sin(w * tau)
            ds += amp * w * np.cos(w * tau)
            dds -= amp * w ** 2 * np.sin(w * tau)
        active = tau >= 0
        return np.where(active, s, 0.0), np.where(active, ds, 0.0), np.where(active, dds, 0.0)

    def __call__(self, t):
        s, ds, dds = self._sines(t)
        if self.fade > 0:
            g, dg, ddg = smooth_ramp(t, self.start_time, self.fade)
        else:
            g, dg, ddg = np.ones_like(s), np.zeros_like(s), np.zeros_like(s)
        # product rule: (g s)' = g' s + g s',  (g s)'' = g'' s + 2 g' s' + g s''
        return (self.offset + g * s, dg * s + g * ds, ddg * s + 2 * dg * ds + g * dds)


@dataclass(frozen=True)
class LoadProfile:
    """``(F_mean + F_amp sin(2 pi f (t - t_0) + phi))`` faded in over ``fade`` from ``start_time``.

    Units: N, Hz, s, rad. With ``F_amp = 0`` a constant load.
    """

    mean: float = 0.0
    amplitude: float = 0.0
    frequency_hz: float = 0.0
    phase: float = 0.0
    start_time: float = 0.0
    fade: float = 0.5

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        gate = smooth_ramp(t, self.start_time, self.fade)[0] if self.fade > 0 else (
            (t >= self.start_time).astype(float))
        wave = self.amplitude * np.sin(2 * np.pi * self.frequency_hz * (t - self.start_time)
                                       + self.phase)
        return gate * (self.mean + wave)

    @property
    def peak(self) -> float:
        """Largest |force| the profile reaches [N]."""
        return abs(self.mean) + abs(self.amplitude)


@dataclass(frozen=True)
class Steps:
    """Position steps: from ``initial`` to ``positions[i]`` at ``times[i]`` [m, s].

    With ``rise_time = 0`` a pure step (x_d jumps, dx_d = ddx_d = 0: the
    controller sees the whole error at once); with ``rise_time > 0`` each
    step is a sine-squared transition of that length (:func:`smooth_ramp`),
    whose derivatives are fed forward.
    """

    initial: float
    times: tuple
    positions: tuple
    rise_time: float = 0.0

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        x = np.full_like(t, self.initial)
        dx, ddx = np.zeros_like(t), np.zeros_like(t)
        previous = self.initial
        for start, position in zip(self.times, self.positions, strict=True):
            span = position - previous
            if self.rise_time > 0:
                value, d_value, dd_value = smooth_ramp(t, start, self.rise_time)
                x, dx, ddx = x + span * value, dx + span * d_value, ddx + span * dd_value
            else:
                x = x + span * (t >= start)
            previous = position
        return x, dx, ddx


@dataclass(frozen=True)
class SampledTrajectory:
    """A reference given as samples ``(t_i, x_i)`` (e.g. from a CSV file) [s, m].

    Between the samples a cubic spline with zero velocity at both ends
    (scipy's clamped ``CubicSpline``) gives x_d and its two derivatives;
    before the first and after the last sample x_d holds that sample, at rest.
    """

    times: tuple
    positions: tuple

    def __call__(self, t):
        from scipy.interpolate import CubicSpline

        t = np.asarray(t, dtype=float)
        spline = CubicSpline(np.asarray(self.times), np.asarray(self.positions),
                             bc_type="clamped")
        inside = (t >= self.times[0]) & (t <= self.times[-1])
        clipped = np.clip(t, self.times[0], self.times[-1])
        return (spline(clipped), np.where(inside, spline(clipped, 1), 0.0),
                np.where(inside, spline(clipped, 2), 0.0))
