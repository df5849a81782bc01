"""The truth plant of the fault campaign in C: the actuated step and the transducers.

The campaign's loop (:mod:`sim.fault_loop`) runs in Python, because faults
are injected between the plant, the transducers and the controller; the
plant's two functions it calls every sample are emitted as C and called
through ctypes (4x faster than the casadi.Functions):

* ``truth_plant_actuated_step(x, u, F_load_ref, shutoff_opening, spool_free)``
  (:func:`sim.plant.build_actuated_step`), emitted with the truth values
  theta and the substep h as run-time inputs
  (:func:`sim.plant.model.actuated_step_with_theta`, so its products round
  as the healthy step's) and bound with those of ``truth``;
* ``truth_transducers(values, noise_volt)``: the readings of three
  transducer inputs (x_p, p_A, p_B) with noise at their outputs
  (:func:`sim.plant.equations.sensor_reading_expr`), so a fault can replace
  what a transducer measures.

Built once per digest of the emitted sources into ``build/fault_plant/``,
with the C loop's simulation flags (:data:`sim.c_loop.SIMULATION_FLAGS`).
"""
from __future__ import annotations

import ctypes
import functools
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from cbuild.binding import CFunction
from cbuild.compiler import Unit, build_once, compile_units, content_digest, link_shared, unit_flags
from codegen.emit import emit_sources, generate
from codegen.manifest import REPO_ROOT, function_record
from sim.plant import TruthParams
from sim.plant.equations import sensor_reading_expr
from sim.plant.model import actuated_step_with_theta

from .c_loop import SIMULATION_FLAGS

BUILD_ROOT = REPO_ROOT / "build" / "fault_plant"
PREFIX = "fault_"
LIBRARY_NAME = "libfault_plant.so"


def transducer_function(truth: TruthParams) -> ca.Function:
    """``truth_transducers(values[3], noise_volt[3]) -> meas[3]`` (SI in, SI readings out)."""
    values, noise = ca.SX.sym("values", 3), ca.SX.sym("noise_volt", 3)
    return ca.Function("truth_transducers", [values, noise],
                       [sensor_reading_expr(truth, [values[i] for i in range(3)], noise)],
                       ["values", "noise_volt"], ["meas"])


@dataclass(frozen=True)
class ActuatedStep:
    """The compiled actuated step with the truth's theta and h bound (5 inputs)."""

    function: CFunction      #: truth_plant_actuated_step(x, u, F, opening, free, theta, h)
    theta: np.ndarray        #: the truth values (sim.plant.runtime)
    h: float                 #: substep [s]

    def __call__(self, x, u, f_load_ref, shutoff_opening, spool_free):
        return self.function(x, u, f_load_ref, shutoff_opening, spool_free, self.theta, self.h)


@dataclass(frozen=True)
class FaultPlant:
    """The campaign's plant functions, compiled (call them like casadi.Functions)."""

    step: ActuatedStep       #: truth_plant_actuated_step
    transducers: CFunction   #: truth_transducers
    truth: TruthParams


def build_fault_plant(truth: TruthParams, build_root: Path | None = None) -> FaultPlant:
    """Emit, compile (once per digest) and load the plant functions of ``truth``."""
    return _build(truth, Path(build_root) if build_root is not None else BUILD_ROOT)


@functools.lru_cache(maxsize=8)
def _build(truth: TruthParams, root: Path) -> FaultPlant:
    actuated, theta, h = actuated_step_with_theta(truth)
    functions = [actuated, transducer_function(truth)]
    files = emit_sources(functions, "double", PREFIX)
    sources = sorted(name for name in files if name.endswith(".c"))
    flags = (*unit_flags(Path(sources[0]), "double"), *SIMULATION_FLAGS)
    digest = content_digest(sorted(files.items()), flags)

    def populate(scratch: Path) -> None:
        generate(functions, scratch / "c", "double", PREFIX)
        units = [Unit(scratch / "c" / name, flags, (scratch / "c",)) for name in sources]
        (scratch / "obj").mkdir()
        link_shared(compile_units(units, scratch / "obj"), scratch / LIBRARY_NAME)

    folder = build_once(root / f"fault_plant-{digest[:16]}", populate)
    library = ctypes.CDLL(str(folder / LIBRARY_NAME))
    bound = [CFunction(library, f.name(), function_record(f, PREFIX + f.name()), ctypes.c_double)
             for f in functions]
    return FaultPlant(step=ActuatedStep(bound[0], np.asarray(theta, dtype=float), h),
                      transducers=bound[1], truth=truth)
