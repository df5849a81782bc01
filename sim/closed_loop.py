"""The sampled closed loop: sensors, controller step, truth plant step, logging.

Per sample k (t_k = k tau):

1. the sensors read the truth state x(t_k): transducer, noise, ADC;
2. the controller step (generated C or the casadi.Function) returns u_k and
   its next memory;
3. the valve receives u_k over [t_k, t_k+1) (zero-order hold), or u_(k-1)
   with the optional one-sample computation delay;
4. the truth plant step integrates to x(t_k+1).

An optional :class:`GainAdapter` (on-line friction identification) sets
controller gains before step 2 and is updated after it.

Every signal is logged into numpy arrays of length N (one row per sample).
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np

from sim.plant import N_TRUTH, TruthParams, TruthPlant

LOG = logging.getLogger(__name__)


class ControllerBackend(Protocol):
    """One controller sample: the agreed ``controller_step`` signature, numpy in and out.

    The implementations are in :mod:`sim.controllers`.
    """

    name: str

    def __call__(self, meas, ref, state, gains, modes) -> tuple:
        """Return (u, state_next (6,), v_hat, F_ext_hat, F_r_hat, u_unsat)."""


class GainAdapter(Protocol):
    """An on-line estimator in the loop that sets some controller gains.

    Each sample: ``gains(base)`` gives the gain vector for this sample's
    controller call, then ``update(meas, outputs)`` feeds the estimator and
    returns the vector logged in :attr:`LoopLog.auxiliary`.
    """

    size: int

    def reset(self) -> None:
        """Forget everything (start of a run)."""

    def gains(self, base: np.ndarray) -> np.ndarray:
        """Controller gains (9,) to use at this sample."""

    def update(self, meas, controller_outputs) -> np.ndarray:
        """One estimator step; returns the estimate to log (size,)."""


@dataclass
class LoopInputs:
    """What one closed-loop run is fed (all arrays have one row per sample).

    Attributes
    ----------
    time : ndarray (N,)
        Sample instants [s].
    reference : ndarray (N, 3)
        x_d [m], dx_d [m/s], ddx_d [m/s^2] at the samples.
    load_reference : ndarray (N,)
        Force reference of the load cylinder [N].
    gains : ndarray (9,)
        Controller gain vector (design.controller.GAIN_NAMES).
    modes : ndarray (3,)
        Mode flags (design.controller.MODE_NAMES).
    x0 : ndarray (7,)
        Initial truth state.
    controller_state0 : ndarray (6,)
        Initial controller memory.
    sensor_noise : bool
        Add the truth file's transducer noise (volts, seeded).
    quantize : bool
        Pass the signals through the transducers and the ADC; False measures
        the truth state exactly (integration tests).
    computation_delay : bool or None
        Apply u one sample late; None takes the truth file's setting.
    truth : TruthParams or None
        The C loop's truth plant for this run (its run-time values and
        substeps, :class:`sim.c_loop.CLoop`); None: the loop's own. The
        Python loop runs the plant it is given.
    noise : ndarray (N, 3) or None
        Transducer noise [V] to add instead of drawing the truth's (a
        campaign's own seed, offsets).
    durations : ndarray (N,) or None
        Length of each sample [s] for the plant (sample-time jitter, C loop
        only); None: all tau.
    """

    time: np.ndarray
    reference: np.ndarray
    load_reference: np.ndarray
    gains: np.ndarray
    modes: np.ndarray
    x0: np.ndarray
    controller_state0: np.ndarray
    sensor_noise: bool = True
    quantize: bool = True
    computation_delay: bool | None = None
    truth: TruthParams | None = None
    noise: np.ndarray | None = None
    durations: np.ndarray | None = None


@dataclass
class LoopLog:
    """Every logged signal of a run, one row per sample k (before the plant step)."""

    time: np.ndarray            #: (N,) [s]
    x_truth: np.ndarray         #: (N, 7) truth state at t_k
    meas: np.ndarray            #: (N, 3) measured x_p [m], p_A, p_B [Pa]
    reference: np.ndarray       #: (N, 3) x_d, dx_d, ddx_d
    load_reference: np.ndarray  #: (N,) [N]
    u: np.ndarray               #: (N,) controller output (saturated)
    u_applied: np.ndarray       #: (N,) what the valve received over [t_k, t_k+1)
    u_unsat: np.ndarray         #: (N,) before saturation
    v_hat: np.ndarray           #: (N,) velocity the law used [m/s]
    f_ext_hat: np.ndarray       #: (N,) load estimate [N]
    f_r_hat: np.ndarray         #: (N,) friction compensation [N]
    controller_state: np.ndarray  #: (N, 6) memory at step k
    #: (N, m) estimates of the loop's GainAdapter (none without one)
    auxiliary: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    controller: str = ""

    @property
    def position(self) -> np.ndarray:
        """True piston position x_p [m]."""
        return self.x_truth[:, 0]

    @property
    def velocity(self) -> np.ndarray:
        """True piston velocity [m/s]."""
        return self.x_truth[:, 1]

    @property
    def load_force(self) -> np.ndarray:
        """Load force acting on the piston (what the load cell reads) [N]."""
        return self.x_truth[:, 6]

    @property
    def tracking_error(self) -> np.ndarray:
        """x_p - x_d [m]."""
        return self.x_truth[:, 0] - self.reference[:, 0]

    def arrays(self) -> dict[str, np.ndarray]:
        """All numeric signals by name (for NaN checks and saving)."""
        return {name: value for name, value in vars(self).items()
                if isinstance(value, np.ndarray)}


def run_closed_loop(plant: TruthPlant, controller: ControllerBackend, inputs: LoopInputs,
                    progress: Callable[[float], None] | None = None,
                    plant_step=None, sensors=None,
                    adapter: GainAdapter | None = None) -> LoopLog:
    """Simulate the sampled loop over ``inputs.time``.

    Parameters
    ----------
    plant : TruthPlant
        Truth plant functions (step and sensors are used).
    controller : ControllerBackend
        Generated C or symbolic controller step.
    inputs : LoopInputs
    progress : callable, optional
        Called with the completed fraction every 10 % of the run.
    plant_step : casadi.Function, optional
        Replaces ``plant.step`` (same signature), e.g. the CVODES reference
        or the plant step emitted as C.
    sensors : callable, optional
        Replaces ``plant.sensors`` (same signature).
    adapter : GainAdapter, optional
        On-line estimator that sets controller gains (friction identification
        with certainty-equivalent compensation); its estimates are logged.

    Returns
    -------
    LoopLog
    """
    truth = plant.truth
    n = len(inputs.time)
    delay = (truth.computation_delay if inputs.computation_delay is None
             else inputs.computation_delay)
    rng = np.random.default_rng(truth.noise_seed)
    noise_rms = np.array([truth.position_noise_volt, truth.pressure_noise_volt,
                          truth.pressure_noise_volt])
    noise = (rng.standard_normal((n, 3)) * noise_rms if inputs.sensor_noise
             else np.zeros((n, 3)))
    if inputs.noise is not None:
        noise = np.asarray(inputs.noise, dtype=float)
    if inputs.durations is not None:
        raise ValueError("sample-time jitter (durations) runs in the C loop only")
    gains = np.asarray(inputs.gains, dtype=float)
    modes = np.asarray(inputs.modes, dtype=float)

    log = LoopLog(
        time=np.asarray(inputs.time, dtype=float), x_truth=np.zeros((n, N_TRUTH)),
        meas=np.zeros((n, 3)), reference=np.asarray(inputs.reference, dtype=float),
        load_reference=np.asarray(inputs.load_reference, dtype=float),
        u=np.zeros(n), u_applied=np.zeros(n), u_unsat=np.zeros(n), v_hat=np.zeros(n),
        f_ext_hat=np.zeros(n), f_r_hat=np.zeros(n), controller_state=np.zeros((n, 6)),
        auxiliary=np.zeros((n, adapter.size if adapter is not None else 0)),
        controller=getattr(controller, "name", ""))
    x = np.asarray(inputs.x0, dtype=float).copy()
    state = np.asarray(inputs.controller_state0, dtype=float).copy()
    u_previous = 0.0
    if adapter is not None:
        adapter.reset()
    step = plant.step if plant_step is None else plant_step
    sensors = plant.sensors if sensors is None else sensors
    report_every = max(n // 10, 1)
    for k in range(n):
        log.x_truth[k] = x
        if inputs.quantize:
            meas = np.asarray(sensors(x, noise[k])).ravel()
        else:
            meas = x[[0, 2, 3]].copy()
        log.meas[k] = meas
        log.controller_state[k] = state
        sample_gains = gains if adapter is None else adapter.gains(gains)
        out = controller(meas, log.reference[k], state, sample_gains, modes)
        if adapter is not None:
            log.auxiliary[k] = adapter.update(meas, out)
        u, state = out[0], out[1]
        log.u[k], log.v_hat[k], log.f_ext_hat[k], log.f_r_hat[k], log.u_unsat[k] = (
            u, out[2], out[3], out[4], out[5])
        applied = u_previous if delay else u
        log.u_applied[k] = applied
        u_previous = u
        x = np.asarray(step(x, applied, log.load_reference[k])).ravel()
        if progress is not None and (k + 1) % report_every == 0:
            progress((k + 1) / n)
    return log


def sample_times(duration: float, sample_time: float) -> np.ndarray:
    """Sample instants 0, tau, ... below ``duration`` [s]."""
    return np.arange(int(round(duration / sample_time))) * sample_time
