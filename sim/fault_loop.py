"""The closed loop of the fault campaign: PLC wrapper, injected faults, actuated truth plant.

Per plant sample k (t_k = k tau), as :func:`sim.closed_loop.run_closed_loop`
plus what the faults need (:mod:`sim.fault_injection`):

1. log the truth state x(t_k);
2. if the PLC runs this cycle (always, unless a ``cycle skip`` fault makes it
   run every n-th sample): the transducers read what the faults let them
   (:meth:`Injector.transducer_inputs`, noise, ADC, :meth:`Injector.readings`),
   the controller gets them with the (faulted) reference and its cycle
   counter, and returns u and enable; otherwise the outputs are held, as a
   PLC's outputs are between two runs of its task;
3. the valve amplifier passes u (or what a spool fault makes of it) to the
   spool, the shut-off valve ramps towards enable (:class:`sim.plant.ShutoffValve`);
4. the actuated plant step (:mod:`sim.fault_plant`) integrates to x(t_k+1).

The sensor noise is drawn exactly as :func:`sim.closed_loop.run_closed_loop`
draws it (the truth file's seed, or ``noise_seed``), so a scenario and its
healthy twin see the same noise.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from sim.plant import N_TRUTH, ShutoffValve, TruthParams

from .closed_loop import LoopInputs
from .fault_injection import Injector
from .fault_plant import FaultPlant

LOG = logging.getLogger(__name__)


class CampaignController(Protocol):
    """One PLC cycle of a controller with a cycle counter and a drive enable."""

    name: str

    def step(self, meas, ref, modes, cycle: int) -> tuple[int, dict]:
        """(return code, outputs: ``u``, ``enable``, ``status``, estimates ...)."""

    @property
    def state(self) -> np.ndarray:
        """The controller memory (6,) after the last step."""


@dataclass
class FaultLog:
    """Every sample of a campaign run (one row per plant sample k)."""

    time: np.ndarray           #: (N,) [s]
    x_truth: np.ndarray        #: (N, 7) truth state at t_k
    meas: np.ndarray           #: (N, 3) what the controller read (NaN: it did not run)
    reference: np.ndarray      #: (N, 3) the PLC's reference (as the controller received it)
    reference_nominal: np.ndarray  #: (N, 3) the experiment's reference, no fault
    u: np.ndarray              #: (N,) controller output held over the sample
    u_valve: np.ndarray        #: (N,) what the spool followed (after valve faults)
    enable: np.ndarray         #: (N,) drive enable held over the sample
    opening: np.ndarray        #: (N,) shut-off valve opening over the sample
    status: np.ndarray         #: (N,) status word of the call at k (0: no call)
    code: np.ndarray           #: (N,) return code of the call at k (0: no call)
    called: np.ndarray         #: (N,) bool, the controller ran at k
    controller_state: np.ndarray  #: (N, 6) memory after the call (held between calls)
    load_reference: np.ndarray  #: (N,) [N]

    @property
    def position(self) -> np.ndarray:
        return self.x_truth[:, 0]

    @property
    def velocity(self) -> np.ndarray:
        return self.x_truth[:, 1]


def run_fault_loop(plant: FaultPlant, truth: TruthParams, controller: CampaignController,
                   inputs: LoopInputs, injector: Injector, noise_seed: int | None = None,
                   first_cycle: int = 0) -> FaultLog:
    """Simulate ``inputs`` with the faults of ``injector`` (see the module docstring).

    Parameters
    ----------
    plant : FaultPlant
        The actuated step and the transducers (compiled).
    truth : TruthParams
        Noise levels, seed, computation delay, the shut-off valve's switching time.
    controller : CampaignController
        The generated wrapper (:class:`sim.controllers.WrapperController`) or a
        stand-in with the same interface.
    inputs : LoopInputs
        Time grid, reference, load, initial truth state, modes.
    injector : Injector
        The scenario's faults (none: the healthy run).
    noise_seed : int, optional
        Seed of the sensor noise instead of the truth file's.
    first_cycle : int
        Cycle counter of sample 0 (the PLC's counter need not start at 0).
    """
    n = len(inputs.time)
    seed = truth.noise_seed if noise_seed is None else noise_seed
    rng = np.random.default_rng(seed)
    rms = np.array([truth.position_noise_volt, truth.pressure_noise_volt,
                    truth.pressure_noise_volt])
    noise = rng.standard_normal((n, 3)) * rms if inputs.sensor_noise else np.zeros((n, 3))
    delay = (truth.computation_delay if inputs.computation_delay is None
             else inputs.computation_delay)
    nominal = np.asarray(inputs.reference, dtype=float)
    log = FaultLog(
        time=np.asarray(inputs.time, dtype=float), x_truth=np.zeros((n, N_TRUTH)),
        meas=np.full((n, 3), np.nan), reference=np.full((n, 3), np.nan),
        reference_nominal=nominal, u=np.zeros(n), u_valve=np.zeros(n), enable=np.zeros(n),
        opening=np.zeros(n), status=np.zeros(n, dtype=np.uint32), code=np.zeros(n, dtype=int),
        called=np.zeros(n, dtype=bool), controller_state=np.zeros((n, 6)),
        load_reference=np.asarray(inputs.load_reference, dtype=float))
    modes = np.asarray(inputs.modes, dtype=float)
    valve = ShutoffValve(truth)
    x = np.asarray(inputs.x0, dtype=float).copy()
    u_held, enable_held, u_previous = 0.0, 1, 0.0
    state = controller.state
    for k in range(n):
        log.x_truth[k] = x
        period = injector.call_period(k)
        start = injector.skip_start(k)
        runs = period == 1 or (k - (start or 0)) % period == 0
        if runs:
            values = injector.transducer_inputs(k, x[[0, 2, 3]])
            meas = injector.readings(k, plant.transducers(values, noise[k])[0])
            ref = injector.reference(k, nominal[k])
            code, out = controller.step(meas, ref, modes, injector.counter(k, first_cycle + k))
            u_held, enable_held = float(out["u"]), int(out["enable"])
            state = controller.state
            log.meas[k], log.reference[k] = meas, ref
            log.status[k], log.code[k], log.called[k] = int(out["status"]), int(code), True
        log.controller_state[k] = state
        command = u_previous if delay else u_held
        u_previous = u_held
        u_valve, spool_free = injector.valve(k, command)
        opening = valve(enable_held)
        log.u[k], log.u_valve[k], log.enable[k], log.opening[k] = (u_held, u_valve, enable_held,
                                                                   opening)
        x = plant.step(x, u_valve, log.load_reference[k], opening, spool_free)[0]
    return log
