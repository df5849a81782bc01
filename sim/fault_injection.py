"""What each fault of a scenario does to its target, sample by sample.

The closed loop of :mod:`sim.fault_loop` asks an :class:`Injector` at every
plant sample k (time ``t_k``):

* sensors (``x_p``, ``p_A``, ``p_B``): what the transducer's input is and
  what is added at its output, *before* the ADC, so a fault clips at the
  rails and is quantized like a real one: ``constant`` replaces the measured
  quantity by the value (the transducer's own noise stays: a broken wire
  reads 0 V plus noise), ``"hold"`` by its value at ``start_s`` (a sensing
  element that sticks while its electronics still add noise: the
  noisy-frozen sensor); ``offset``, ``drift``, ``noise``, ``jump``,
  ``square`` add to it; ``freeze`` holds the whole reading (the ADC value)
  bit for bit; a non-finite ``constant`` (``nan``, ``inf``) replaces the
  reading *after* the ADC: no transducer outputs NaN, a fieldbus or a
  failed conversion delivers it;
* ``spool``: the valve amplifier's output (what the spool follows) instead of
  the command, ``constant``/``stuck`` a fixed opening (``stuck = "hold"``:
  the spool jams where it is, :func:`sim.plant.build_actuated_step`'s
  ``spool_free = 0``), ``freeze`` the command of ``start_s`` held, the
  additive kinds on top of the command;
* ``reference``: the PLC's reference (x_d, dx_d, ddx_d) the controller
  receives: ``constant`` a step to the value (derivatives 0), ``freeze`` the
  reference held, ``drift`` a ramp (with its slope in dx_d), the additive
  kinds on x_d;
* ``cycle``: ``skip`` = the controller runs only every ``value`` plant
  samples (missed PLC cycles; its cycle counter says so), ``freeze`` = the
  counter stops, ``jump`` = the counter jumps ahead by ``value`` once.

A fault acts over ``[start_s, start_s + duration_s)``; ``jump`` without a
duration is a one-sample spike. Noise faults draw from their own generator
(the scenario's seed and the fault's index), so a scenario and its healthy
twin see the same sensor noise.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from design.parameters import Params

from .fault_scenario import SPIKE_SAMPLES, Fault, Scenario, si_value

SENSOR_CHANNEL = {"x_p": 0, "p_A": 1, "p_B": 2}


def fault_window(fault: Fault, tau: float) -> tuple[int, float]:
    """(first sample, sample after the last) of ``fault`` at sample time ``tau`` [s]
    (the end is inf for a fault to the end of the run; a jump without a
    duration is a one-sample spike)."""
    start = int(round(fault.start_s / tau))
    if fault.duration_s is not None:
        return start, start + max(1, int(round(fault.duration_s / tau)))
    if fault.kind == "jump":
        return start, start + SPIKE_SAMPLES
    return start, math.inf


class Injector:
    """The faults of one scenario, evaluated per plant sample (see the module docstring)."""

    def __init__(self, scenario: Scenario, params: Params):
        self.faults = scenario.faults
        self.params = params
        self.tau = params.sample_time
        self.values = [si_value(f, params) if isinstance(f.value, float) else None
                       for f in self.faults]
        self.rngs = [np.random.default_rng([scenario.seed, i]) for i in range(len(self.faults))]
        self.held: dict[int, Any] = {}     # a frozen value per fault: reading, command or counter

    def _window(self, index: int, k: int) -> bool:
        start, end = fault_window(self.faults[index], self.tau)
        return start <= k < end

    def _additive(self, index: int, k: int) -> float:
        """The additive part of an offset/drift/noise/jump/square fault at sample k."""
        fault, value = self.faults[index], self.values[index]
        assert value is not None
        if fault.kind in ("offset", "jump"):
            return value
        if fault.kind == "drift":
            return value * (k * self.tau - fault.start_s)
        if fault.kind == "noise":
            return value * float(self.rngs[index].standard_normal())
        if fault.kind == "square":
            assert fault.period_s is not None
            phase = ((k * self.tau - fault.start_s) / fault.period_s) % 1.0
            return value if phase < 0.5 else 0.0
        raise ValueError(f"{fault.kind} is not additive")

    def active(self, target: str, k: int):
        """(index, fault) of the faults on ``target`` acting at sample k."""
        return [(i, f) for i, f in enumerate(self.faults)
                if f.target == target and self._window(i, k)]

    # ---------------------------------------------------------------- sensors
    def transducer_inputs(self, k: int, truth_values: np.ndarray) -> np.ndarray:
        """What the three transducers measure at sample k (x_p, p_A, p_B) [SI]."""
        values = np.array(truth_values, dtype=float)
        for target, channel in SENSOR_CHANNEL.items():
            for index, fault in self.active(target, k):
                if fault.kind == "constant":
                    if fault.value == "hold":
                        values[channel] = self.held.setdefault(index, values[channel])
                    elif math.isfinite(self.values[index]):
                        values[channel] = self.values[index]
                    # non-finite: the ADC converts the true value, readings() replaces it
                elif fault.kind != "freeze":
                    values[channel] += self._additive(index, k)
        return values

    def readings(self, k: int, readings: np.ndarray) -> np.ndarray:
        """The ADC readings at sample k after ``freeze`` faults (held bit for bit)
        and non-finite ``constant`` ones (what the fieldbus delivers)."""
        readings = np.array(readings, dtype=float)
        for target, channel in SENSOR_CHANNEL.items():
            for index, fault in self.active(target, k):
                if fault.kind == "freeze":
                    readings[channel] = self.held.setdefault(index, readings[channel])
                elif (fault.kind == "constant" and fault.value != "hold"
                      and not math.isfinite(self.values[index])):
                    readings[channel] = self.values[index]
        return readings

    # ---------------------------------------------------------------- valve
    def valve(self, k: int, command: float) -> tuple[float, float]:
        """(amplifier output the spool follows, spool_free) at sample k for ``command``."""
        out, free = command, 1.0
        for index, fault in self.active("spool", k):
            if fault.kind in ("constant", "stuck"):
                if fault.value == "hold":
                    free = 0.0
                else:
                    out = float(self.values[index])
            elif fault.kind == "freeze":
                out = float(self.held.setdefault(index, command))
            else:
                out += self._additive(index, k)
        return out, free

    # ---------------------------------------------------------------- reference
    def reference(self, k: int, ref: np.ndarray) -> np.ndarray:
        """The reference (x_d, dx_d, ddx_d) the controller receives at sample k."""
        ref = np.array(ref, dtype=float)
        for index, fault in self.active("reference", k):
            value = self.values[index]
            if fault.kind == "constant":
                ref[:] = (value, 0.0, 0.0)
            elif fault.kind == "freeze":
                held = self.held.setdefault(index, float(ref[0]))
                ref[:] = (held, 0.0, 0.0)
            elif fault.kind == "drift":
                assert value is not None
                ref[0] += self._additive(index, k)
                ref[1] += value
            else:
                ref[0] += self._additive(index, k)
        return ref

    # ---------------------------------------------------------------- timing
    def call_period(self, k: int) -> int:
        """Plant samples per controller call at sample k (1 unless a skip fault acts)."""
        period = 1
        for index, fault in self.active("cycle", k):
            if fault.kind == "skip":
                period = max(period, int(self.values[index]))
        return period

    def skip_start(self, k: int) -> int | None:
        """First sample of the skip fault acting at k (calls are counted from it)."""
        starts = [int(round(f.start_s / self.tau)) for _, f in self.active("cycle", k)
                  if f.kind == "skip"]
        return min(starts) if starts else None

    def counter(self, k: int, counter: int) -> int:
        """The cycle counter the controller receives at sample k (true count ``counter``)."""
        value = counter
        for index, fault in self.active("cycle", k):
            if fault.kind == "freeze":
                value = int(self.held.setdefault(index, counter))
            elif fault.kind == "jump":
                value = counter + int(self.values[index])
        return value % (1 << 32)
