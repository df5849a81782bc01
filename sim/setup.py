"""What a run needs, built once: the design, the truth plant, the controller and its C.

:func:`make_setup` pairs a parameter file with the generated C of exactly
that file. It finds the C by itself: the paper's bench uses
``generated_c/<precision>``, a machine folder its ``DIR/generated_c/<precision>``;
a C folder whose manifest records another parameter file (by sha256) is an
error, not a run (:class:`ParameterMismatch`), and the message names the
command that generates the right C (``codegen.project.codegen_command_for``).
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cbuild.binding import StaleCodeError
from codegen.manifest import sha256_file
from codegen.project import default_out_dir, params_mismatch
from design import load_params
from design.build import Design, build_design
from design.controller import DEFAULT_LAW, default_gains
from design.machine import MachineFolder
from design.parameters import DEFAULT_PARAMS_FILE
from sim.plant import TruthParams, TruthPlant, build_truth_plant, load_truth_params

from .c_loop import CLoop
from .closed_loop import ControllerBackend, LoopInputs, LoopLog, run_closed_loop
from .controllers import CController, SymbolicController

LOG = logging.getLogger(__name__)

#: The machine name of the paper's bench (``design/params/paper_bench.toml``).
PAPER_MACHINE = "paper-bench"


class ParameterMismatch(StaleCodeError):
    """Generated C whose recorded parameter file is not the one simulated."""


@dataclass
class Setup:
    """Everything a run needs, built once and shared by experiments.

    Attributes
    ----------
    design : Design
        Symbolic design (params, controller_step, friction_id_step, ...).
    truth : TruthParams
    plant : TruthPlant
    controller : ControllerBackend
        One controller sample of the default law: the generated C through
        ctypes (``"c"``) or the casadi.Function (``"symbolic"``).
    gains : ndarray (9,)
        Default controller gains (design.controller.default_gains).
    c_source : str or path
        Generated folder of the C controller.
    machine : str
        Name of the machine (the datasheet's, ``paper-bench`` for the paper's file).
    params_path : Path or None
        The design parameter file simulated.
    machine_folder : MachineFolder or None
        The machine folder the files came from.

    Runs go through :meth:`run`, with the default law or the paper's
    (``law``): with the C controller the whole loop runs in C (sim.c_loop: the
    generated controller with the truth plant and sensors emitted as C, built
    once per law on first use), which tests/test_c_loop_matches_python_loop.py
    holds equal, bit for bit, to the Python loop with the same controller.
    """

    design: Design
    truth: TruthParams
    plant: TruthPlant
    controller: ControllerBackend
    gains: np.ndarray
    c_source: str | Path = "double"
    _c_loops: dict = field(default_factory=dict)
    machine: str = PAPER_MACHINE
    params_path: Path | None = None
    machine_folder: MachineFolder | None = None

    @property
    def params(self):
        return self.design.params

    @property
    def controller_kind(self) -> str:
        return self.controller.name

    @property
    def c_dir(self) -> Path | None:
        """The generated C folder of a ``"c"`` setup (None for the symbolic controller)."""
        if self.controller.name != "c":
            return None
        source = self.c_source
        return default_out_dir(source) if source in ("double", "float") else Path(source)

    @property
    def params_sha256(self) -> str | None:
        return sha256_file(self.params_path) if self.params_path is not None else None

    @property
    def c_sha256(self) -> str | None:
        """sha256 of the C folder's manifest.json (it lists every file's hash)."""
        folder = self.c_dir
        return sha256_file(folder / "manifest.json") if folder is not None else None

    def _loop(self, law: str = DEFAULT_LAW) -> CLoop:
        if law not in self._c_loops:       # compiled once per digest
            self._c_loops[law] = CLoop.build(self.plant, self.c_source, function=law)
        return self._c_loops[law]

    def controller_for(self, law: str) -> ControllerBackend:
        """This setup's controller backend for ``law`` (a design function name)."""
        if law == DEFAULT_LAW:
            return self.controller
        if isinstance(self.controller, CController):
            return self.controller.with_function(law)
        return SymbolicController(self.design.functions()[law])

    def run(self, inputs: LoopInputs, adapter=None, law: str = DEFAULT_LAW) -> LoopLog:
        """One closed-loop run of ``inputs`` with this setup's controller of ``law``.

        With an ``adapter`` (on-line estimator changing gains every sample)
        the loop runs in Python; with the C controller it then calls the
        generated controller and the emitted plant step and sensors through
        ctypes, otherwise all casadi.Functions.
        """
        controller = self.controller_for(law)
        if self.controller.name != "c":
            return run_closed_loop(self.plant, controller, inputs, adapter=adapter)
        if adapter is None:
            log = self._loop(law).run(inputs)
        else:
            step, sensors = self.c_plant_functions()
            log = run_closed_loop(self.plant, controller, inputs, plant_step=step,
                                  sensors=sensors, adapter=adapter)
        log.controller = "c"
        return log

    def c_plant_functions(self):
        """(truth_plant_step, truth_sensors) of the C loop's library, callable via ctypes."""
        return self._loop().truth_functions()

    def generated(self, name: str):
        """Generated C function ``name`` of the controller's library (``"c"`` only)."""
        if not isinstance(self.controller, CController):
            raise TypeError(f"the {self.controller.name} controller has no generated library")
        return self.controller.generated(name)


def make_controller(kind: str, design: Design, c_source="double") -> ControllerBackend:
    """The controller backend ``"c"`` (generated C via ctypes) or ``"symbolic"``.

    ``c_source`` is ``"double"``/``"float"`` (``generated_c/<precision>``) or a
    folder; a folder that does not match the current sources raises
    ``cbuild.binding.StaleCodeError`` naming the command that regenerates it.
    """
    if kind == "symbolic":
        return SymbolicController(design.controller_step)
    if kind == "c":
        return CController.load(c_source)
    raise ValueError(f"unknown controller {kind!r}: use 'c' or 'symbolic'")


def check_c_matches(c_source, params_path: Path) -> None:
    """:class:`ParameterMismatch` unless the C in ``c_source`` was made from ``params_path``."""
    folder = default_out_dir(c_source) if c_source in ("double", "float") else Path(c_source)
    if not (folder / "manifest.json").is_file():
        return          # missing C: the staleness check names the command that writes it
    problem = params_mismatch(folder, params_path)
    if problem is not None:
        raise ParameterMismatch(problem)


def resolve_inputs(controller: str = "c", params_path=None, truth_path=None, c_source=None,
                   machine: str | Path | MachineFolder | None = None):
    """The files a run uses, checked before anything is built or run.

    Returns ``(machine folder or None, parameter file, truth file or None,
    C folder or precision or None)``: a machine's files where the arguments
    give none. The parameter file is loaded (a bad file fails with its own
    :class:`ParameterError`), and for the C controller the C must have been
    generated from exactly that file (:func:`check_c_matches`).

    Raises
    ------
    ParameterMismatch
        The C was generated from other parameters (or none is known for them).
    """
    folder = MachineFolder.open(machine) if isinstance(machine, (str, Path)) else machine
    if folder is not None:
        params_path = folder.params if params_path is None else params_path
        truth_path = folder.truth if truth_path is None else truth_path
        if c_source is None:
            c_source = folder.generated_c("double")
    params_path = Path(params_path) if params_path is not None else DEFAULT_PARAMS_FILE
    load_params(params_path)            # a bad file first, with its own message
    if controller == "c":
        if c_source is None:
            if params_path.resolve() != DEFAULT_PARAMS_FILE.resolve():
                check_c_matches("double", params_path)      # raises, naming the command
            c_source = "double"
        check_c_matches(c_source, params_path)
    return folder, params_path, truth_path, c_source


def make_setup(controller: str = "c", params_path=None, truth_path=None,
               truth: TruthParams | None = None, c_source=None,
               machine: str | Path | MachineFolder | None = None) -> Setup:
    """Build the design, the truth plant and the controller backend once.

    Parameters
    ----------
    controller : "c" or "symbolic"
    params_path, truth_path : path, optional
        Parameter files (default the machine's, else the repository's).
    truth : TruthParams, optional
        Use these truth parameters instead of reading ``truth_path``.
    c_source : "double", "float" or path, optional
        Generated controller folder for ``"c"``. Default: the machine's
        ``generated_c/double``, else ``generated_c/double`` for the paper's
        parameter file; another parameter file must name its C.
    machine : path or MachineFolder, optional
        A machine folder (``hydrosmc machine new``): its parameter, truth and C files.

    Raises
    ------
    ParameterMismatch
        The C was generated from other parameters (or none is known for them).
    """
    folder, params_path, truth_path, c_source = resolve_inputs(
        controller, params_path, truth_path if truth is None else None, c_source, machine)
    params = load_params(params_path)
    design = build_design(params)
    truth = load_truth_params(truth_path, design=params) if truth is None else truth
    name = folder.name if folder is not None else (
        PAPER_MACHINE if params_path.resolve() == DEFAULT_PARAMS_FILE.resolve()
        else params_path.stem)
    plant = build_truth_plant(truth)            # picks the substeps: plant.truth has them
    return Setup(design=design, truth=plant.truth, plant=plant,
                 controller=make_controller(controller, design, c_source or "double"),
                 gains=np.asarray(default_gains(params), dtype=float),
                 c_source=c_source or "double", machine=name, params_path=params_path,
                 machine_folder=folder)
