"""The exported FMUs run by FMPy: the controller on recorded inputs, and two FMUs in a loop.

FMPy (2-Clause BSD) simulates one FMU (``fmpy.simulate_fmu``) but has no
master for several; :func:`closed_loop` is that master, a few calls per
sample on FMPy's ``FMU3Slave`` / ``FMU2Slave``. The ordering is a choice of
the master, and it changes the loop:

* ``"gauss-seidel"`` (controller first): the plant's readings at t_k go to
  the controller, its ``doStep`` computes u_k, the plant integrates u_k over
  [t_k, t_k+1). That is the sampled loop the design assumes
  (``sim.closed_loop`` with ``computation_delay = false``).
* ``"jacobi"`` (both from the previous outputs): the plant integrates
  u_(k-1) over [t_k, t_k+1), a one-sample computation delay
  (``computation_delay = true``).

The controller's ``enable`` goes to the plant's ``enable`` input (its
load-holding shut-off valve) in the same ordering as u. Both are held bit
for bit against the project's C loop in ``tests/test_export_fmu.py``.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from design.controller import GAIN_NAMES, MODE_NAMES
from sim.closed_loop import LoopInputs, LoopLog
from sim.plant import SENSED_STATES, TRUTH_STATE_NAMES

from .variables import ENABLE_INPUT, NOISE_PREFIX, RETURN_CODE

ORDERINGS = ("gauss-seidel", "jacobi")
#: Controller outputs logged by :func:`closed_loop`, as LoopLog fields.
_ESTIMATES = {"u_unsat": "u_unsat", "v_hat": "v_hat", "F_ext_hat": "f_ext_hat",
              "F_r_hat": "f_r_hat"}


#: The controller FMU's cycle-counter input (the wrapper's ``hydrosmc_input.cycle``).
CYCLE_INPUT = "cycle"


class Slave:
    """One FMU instance (FMI 3 or 2) with name-based access; needs FMPy."""

    def __init__(self, path: str | Path, instance_name: str):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave
        from fmpy.fmi3 import FMU3Slave

        self.description = read_model_description(str(path))
        self.fmi = int(self.description.fmiVersion[0])
        self.unzipped = extract(str(path))
        cls = FMU3Slave if self.fmi == 3 else FMU2Slave
        self.fmu = cls(guid=self.description.guid, unzipDirectory=self.unzipped,
                       modelIdentifier=self.description.coSimulation.modelIdentifier,
                       instanceName=instance_name)
        self.variables = {v.name: v for v in self.description.modelVariables}
        self.fmu.instantiate()
        if self.fmi == 3:
            self.fmu.enterInitializationMode(startTime=0.0)
        else:
            self.fmu.setupExperiment(startTime=0.0)
            self.fmu.enterInitializationMode()

    def refs(self, names) -> list[int]:
        return [self.variables[n].valueReference for n in names]

    def set_real(self, refs, values) -> None:
        setter = self.fmu.setFloat64 if self.fmi == 3 else self.fmu.setReal
        setter(refs, [float(v) for v in values])

    def get_real(self, refs) -> list[float]:
        return (self.fmu.getFloat64 if self.fmi == 3 else self.fmu.getReal)(refs)

    def get_integer(self, name: str) -> int:
        variable = self.variables[name]
        if self.fmi == 2:
            return int(self.fmu.getInteger([variable.valueReference])[0])
        getter = self.fmu.getUInt32 if variable.type == "UInt32" else self.fmu.getInt32
        return int(getter([variable.valueReference])[0])

    def set_integer(self, name: str, value: int) -> None:
        """Set one integer variable (UInt32 / Int32; Integer in FMI 2)."""
        variable = self.variables[name]
        if self.fmi == 2:
            self.fmu.setInteger([variable.valueReference], [int(value)])
        else:
            setter = self.fmu.setUInt32 if variable.type == "UInt32" else self.fmu.setInt32
            setter([variable.valueReference], [int(value)])

    def set_boolean(self, names, values) -> None:
        self.fmu.setBoolean(self.refs(names), [bool(v) for v in values])

    def start(self) -> None:
        self.fmu.exitInitializationMode()

    def step(self, time: float, step: float) -> None:
        self.fmu.doStep(time, step)

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


@dataclass
class CosimLog:
    """A :class:`sim.closed_loop.LoopLog` of the FMU loop, and the status words."""

    log: LoopLog
    status: np.ndarray          #: (N,) controller status word after each sample
    return_code: np.ndarray     #: (N,) hydrosmc_step's return value
    enable: np.ndarray | None = None    #: (N,) the controller's drive enable (1 = open)


def closed_loop(controller_fmu: str | Path, plant_fmu: str | Path, inputs: LoopInputs,
                noise: np.ndarray, sample_time: float,
                ordering: str = "gauss-seidel") -> CosimLog:
    """Run ``inputs`` with the controller FMU and the plant FMU stepped by FMPy.

    Parameters
    ----------
    controller_fmu, plant_fmu : path
        ``hydrosmc export fmu`` and ``hydrosmc export fmu --plant`` (same FMI version).
    inputs : LoopInputs
        Reference, load, gains, modes; ``x0`` must be a rest state (its
        position and load become the plant's ``x_p0``, ``F_load0``).
    noise : ndarray (N, 3)
        Transducer noise [V] per sample (``sim.c_loop.sensor_noise``).
    sample_time : float
        Communication step [s] (the FMUs' sample time).
    ordering : {"gauss-seidel", "jacobi"}
        See the module docstring.
    """
    if ordering not in ORDERINGS:
        raise ValueError(f"ordering must be one of {ORDERINGS}, got {ordering!r}")
    n = len(inputs.time)
    ctl, plant = Slave(controller_fmu, "controller"), Slave(plant_fmu, "plant")
    try:
        ctl.set_real(ctl.refs(["x_p0", *GAIN_NAMES]), [inputs.x0[0], *inputs.gains])
        ctl.set_boolean(MODE_NAMES, inputs.modes)
        plant.set_real(plant.refs(["x_p0", "F_load0"]),
                       [inputs.x0[0], inputs.x0[TRUTH_STATE_NAMES.index("F_load")]])
        ctl.start()
        plant.start()
        vr_noise = plant.refs([NOISE_PREFIX + s for s in SENSED_STATES])
        vr_meas = plant.refs([f"{s}_meas" for s in SENSED_STATES])
        vr_true = plant.refs([f"{s}_true" for s in TRUTH_STATE_NAMES])
        vr_plant_in = plant.refs(["u", "F_load_ref"])
        vr_ctl_in = ctl.refs([*SENSED_STATES, "x_d", "dx_d", "ddx_d"])
        vr_u, vr_estimates = ctl.refs(["u"]), ctl.refs(list(_ESTIMATES))
        x, meas = np.zeros((n, len(TRUTH_STATE_NAMES))), np.zeros((n, len(SENSED_STATES)))
        u, applied = np.zeros(n), np.zeros(n)
        estimates = np.zeros((n, len(_ESTIMATES)))
        status, codes = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
        counter = CYCLE_INPUT in ctl.variables      # the PLC's cycle counter
        # the drive enable: the controller's output into the plant's shut-off valve
        drives = ENABLE_INPUT in ctl.variables and ENABLE_INPUT in plant.variables
        enable = np.ones(n, dtype=np.int64)
        for k in range(n):
            t = k * sample_time
            if counter:
                ctl.set_integer(CYCLE_INPUT, k % (1 << 31))   # one cycle per sample
            plant.set_real(vr_noise, noise[k])
            meas[k] = plant.get_real(vr_meas)
            x[k] = plant.get_real(vr_true)
            previous = ctl.get_real(vr_u)[0]        # the output of sample k-1 (0 before)
            # enable of sample k-1; before the first step the valve is open, as in the C loop
            previous_enable = enable[k - 1] if k else 1
            ctl.set_real(vr_ctl_in, [*meas[k], *inputs.reference[k]])
            ctl.step(t, sample_time)
            u[k] = ctl.get_real(vr_u)[0]
            applied[k] = u[k] if ordering == "gauss-seidel" else previous
            plant.set_real(vr_plant_in, [applied[k], inputs.load_reference[k]])
            if drives:
                enable[k] = ctl.get_integer(ENABLE_INPUT)
                plant.set_integer(ENABLE_INPUT, int(enable[k]) if ordering == "gauss-seidel"
                                  else int(previous_enable))
            plant.step(t, sample_time)
            estimates[k] = ctl.get_real(vr_estimates)
            status[k], codes[k] = ctl.get_integer("status"), ctl.get_integer(RETURN_CODE)
    finally:
        ctl.close()
        plant.close()
    log = LoopLog(time=np.asarray(inputs.time, dtype=float), x_truth=x, meas=meas,
                  reference=np.asarray(inputs.reference, dtype=float),
                  load_reference=np.asarray(inputs.load_reference, dtype=float), u=u,
                  u_applied=applied,
                  **{field: estimates[:, i] for i, field in enumerate(_ESTIMATES.values())},
                  controller_state=np.zeros((n, 0)), controller=f"fmu-{ordering}")
    return CosimLog(log, status, codes, enable)
