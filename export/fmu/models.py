"""The two FMUs: the generated controller and the simulator's truth plant.

* :func:`controller_spec`: the files a PLC project compiles
  (``generated_c/<precision>/FILES``: the wrapper ``hydrosmc.c`` and the two
  units it calls), unchanged, behind the FMI glue. The C must be fresh
  (``cbuild.binding.ensure_fresh``) and generated from the parameter file
  it is exported for (``sim.setup.check_c_matches``).
  With the friction identification (``friction_id_step`` and
  ``hydraulic_force`` of the same folder) when the machine has a
  friction-id experiment.
* :func:`plant_spec`: ``truth_plant_step``, ``truth_sensors`` and the rest
  state ``sim.plant.equilibrium_state``, emitted as C by ``codegen.emit`` the
  way the C closed loop emits them, compiled with the loop's flags.
"""
from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np

from cbuild.binding import ensure_fresh
from cbuild.compiler import unit_flags
from codegen.emit import emit_sources
from codegen.manifest import relative_path
from codegen.project import FILE_LIST, default_out_dir
from codegen.wrapper import struct_layouts
from design import load_params
from design.friction_id import IDENTIFICATION_VELOCITY_NOISE
from design.machine import MachineFolder
from design.parameters import DEFAULT_PARAMS_FILE
from sim.c_loop import SIMULATION_FLAGS
from sim.closed_loop import sample_times
from sim.experiment_file import PAPER_EXPERIMENTS, identification_of, load_experiments
from sim.friction_id import identifier_gains
from sim.plant import (
    DEFAULT_TRUTH_FILE,
    N_TRUTH,
    TRUTH_STATE_NAMES,
    ShutoffValve,
    build_truth_plant,
    equilibrium_state,
    load_truth_params,
)
from sim.plant.integration import composed_step
from sim.plant.model import actuated_step_with_theta
from sim.setup import check_c_matches

from .csource import (
    IDENTIFIER_UNITS,
    controller_hooks,
    controller_private,
    plant_hooks,
    plant_private,
)
from .package import ModelSpec
from .variables import controller_variables, plant_variables

CONTROLLER_ID = "hydrosmc_controller"
PLANT_ID = "hydrosmc_plant"
#: Prefix of the plant's generated symbols inside the FMU.
PLANT_PREFIX = "fmu_plant_"


def machine_files(machine: str | Path | None, precision: str = "double"):
    """(parameter file, truth file or None, generated C folder) of a machine or the bench."""
    if machine is None:
        return DEFAULT_PARAMS_FILE, None, default_out_dir(precision)
    folder = MachineFolder.open(machine)
    return folder.params, folder.truth, folder.generated_c(precision)


def identification_start_gains(params, experiments: Path, sample_time: float
                               ) -> np.ndarray | None:
    """Estimator gains (7,) designed for the friction-id run of ``experiments``.

    ``sample_time`` [s] samples its reference (the truth plant's, as the run).

    The rule of the simulator's identification run
    (``sim.friction_id.identifier_gains`` on the sampled reference velocity,
    ``design.friction_id.IDENTIFICATION_VELOCITY_NOISE``); None if the file
    has no friction-id experiment.
    """
    spec = identification_of(load_experiments(experiments))
    if spec is None:
        return None
    reference = np.column_stack(spec.reference(sample_times(spec.duration, sample_time)))
    return identifier_gains(params, reference, IDENTIFICATION_VELOCITY_NOISE)


def controller_spec(precision: str = "double", machine: str | Path | None = None) -> ModelSpec:
    """The controller FMU of the bench's (or a machine folder's) generated C.

    With the friction identification of :func:`identification_start_gains`
    when the machine's experiments have a friction-id run.
    """
    params_path, truth_path, c_dir = machine_files(machine, precision)
    check_c_matches(c_dir, params_path)
    manifest = ensure_fresh(c_dir)
    if manifest["precision"] != precision:
        raise ValueError(f"{c_dir} is a {manifest['precision']} build, not {precision}")
    params = load_params(params_path)
    truth = load_truth_params(truth_path, design=params)
    outputs = [o["name"] for o in manifest["functions"]["controller_step"]["outputs"]]
    experiments = (PAPER_EXPERIMENTS if machine is None
                   else MachineFolder.open(machine).experiments)
    estimator_gains = identification_start_gains(params, experiments, truth.sample_time)
    variables = controller_variables(struct_layouts(outputs), params, truth, estimator_gains)
    names = (c_dir / FILE_LIST).read_text(encoding="utf-8").split()
    if estimator_gains is not None:
        names += [f"{unit}{ext}" for unit in IDENTIFIER_UNITS for ext in (".h", ".c")]
    sources = {name: (c_dir / name).read_bytes() for name in names}
    c_file = next(c_dir / n for n in names if n.endswith(".c"))
    return ModelSpec(
        identifier=CONTROLLER_ID, name="hydrosmc controller",
        description=(f"Observer-based sliding-mode position controller of a hydraulic cylinder, "
                     f"the generated C ({precision}) of {relative_path(params_path)}; one "
                     f"hydrosmc_step per {params.sample_time!r} s"),
        sample_time=params.sample_time, variables=variables, sources=sources,
        source_flags=unit_flags(c_file, precision), hooks=controller_hooks(variables),
        private=controller_private(estimator_gains is not None),
        includes=("hydrosmc.h", *(f"{unit}.h" for unit in IDENTIFIER_UNITS
                                  if estimator_gains is not None)))


def plant_spec(machine: str | Path | None = None) -> ModelSpec:
    """The truth plant FMU of the bench's (or a machine folder's) truth file."""
    params_path, truth_path, _ = machine_files(machine)
    params = load_params(params_path)
    truth = load_truth_params(truth_path, design=params)
    plant = build_truth_plant(truth)
    x_p0, f_load0 = ca.SX.sym("x_p0"), ca.SX.sym("F_load0")
    equilibrium = ca.Function("truth_equilibrium", [x_p0, f_load0],
                              [ca.vertcat(*equilibrium_state(truth, x_p0, f_load0))],
                              ["x_p0", "F_load0"], ["x_truth"])
    # one plain SX unit of the step: the C loop's pieces, theta and h as inputs
    step = composed_step(plant.pieces, plant.truth)
    # the step with the load-holding shut-off valve's opening (spool free):
    # used while the valve is not fully open (enable dropped), the step above
    # while it is, so a healthy run stays the C loop's bit for bit
    actuated, _, _ = actuated_step_with_theta(plant.truth)
    functions = (step, plant.sensors, equilibrium, actuated)
    sources = {n: c for n, c in emit_sources(functions, "double", PLANT_PREFIX).items()
               if n.endswith((".c", ".h"))}
    symbols = {key: PLANT_PREFIX + f.name()
               for key, f in zip(("step", "sensors", "equilibrium", "actuated"), functions,
                                 strict=True)}
    variables = plant_variables(params, truth, step.name_in()[1:3],
                                plant.sensors.name_in()[1])
    c_file = Path(next(n for n in sources if n.endswith(".c")))
    return ModelSpec(
        identifier=PLANT_ID, name="hydrosmc truth plant",
        description=("Truth plant of the hydrosmc simulator (servo valve, chambers, friction, "
                     "end stops, load cylinder, load-holding shut-off valve, transducers and "
                     "ADC) of "
                     f"{relative_path(truth_path or DEFAULT_TRUTH_FILE)}; RK4 substeps inside "
                     f"each {truth.sample_time!r} s sample"),
        sample_time=truth.sample_time, variables=variables, sources=sources,
        source_flags=(*unit_flags(c_file, "double"), *SIMULATION_FLAGS),
        hooks=plant_hooks(variables, symbols, N_TRUTH, TRUTH_STATE_NAMES, plant.theta,
                          int(plant.truth.substeps or 0), ShutoffValve(plant.truth).rate),
        private=plant_private(tuple(symbols.values()), N_TRUTH),
        includes=tuple(f"{symbol}.h" for symbol in symbols.values()))
