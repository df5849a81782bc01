"""The closed loop of :mod:`sim.closed_loop` entirely in C: controller, sensors, truth plant.

The Python loop calls three CasADi functions per sample from Python; this
module runs the same sample sequence inside one C function, so a 10 s
experiment takes a fraction of a second::

    loop = CLoop.build(plant)                 # emit, compile (once), dlopen
    log = loop.run(inputs)                    # sim.closed_loop.LoopInputs -> LoopLog

What is linked (``build/c_loop/c_loop-<digest>/``):

* the committed controller ``generated_c/<precision>/hydrosmc_controller_step.c``
  (or ``hydrosmc_controller_step_paper.c``, the paper's law; manifest checked
  first: a stale folder raises ``cbuild.binding.StaleCodeError``);
* the truth plant's one-sample step and sensors, emitted by
  :func:`codegen.emit.generate` with the prefix :data:`TRUTH_PREFIX`;
* ``hydrosmc_loop.c`` and ``hydrosmc_loop.h`` rendered from
  ``sim/templates/c_loop.{c,h}.in`` (the sizes substituted from Python), and
  ``hydrosmc_loop_controller.c`` (``c_loop_controller.c.in``): the one call
  of the controller, compiled in the controller's precision, so a float
  build runs against the double plant as a single-precision PLC would.

Everything is compiled by :mod:`cbuild.compiler` with its strict flags (``-O2``,
warnings as errors); the truth plant's units add :data:`SIMULATION_FLAGS`
(simulation only, the controller keeps the PLC's flags). The folder is named
by a digest of every source and flag, so it is built once and never reused
for other sources.

Sensor noise is drawn in Python exactly as ``run_closed_loop`` draws it and
handed to C as an array; the ADC quantization runs in C (the generated
``truth_sensors``). Auxiliary estimators (friction identification) are not
supported here.
"""
from __future__ import annotations

import ctypes
import logging
from dataclasses import dataclass
from pathlib import Path
from string import Template

import numpy as np

from cbuild.binding import CFunction, ensure_fresh
from cbuild.compiler import (
    STRICT_FLAGS,
    Unit,
    build_once,
    compile_units,
    content_digest,
    link_shared,
    unit_flags,
)
from codegen.emit import emit_sources, generate
from codegen.manifest import REPO_ROOT, function_record
from codegen.project import PREFIX as CONTROLLER_PREFIX
from codegen.project import default_out_dir
from design.controller import CONTROLLER_STATE_NAMES, GAIN_NAMES, MEAS_NAMES, MODE_NAMES, REF_NAMES
from sim.plant import N_TRUTH, TruthParams, TruthPlant
from sim.plant.integration import StepPieces
from sim.plant.stiffness import resolve_substeps

from .closed_loop import LoopInputs, LoopLog

LOG = logging.getLogger(__name__)

TEMPLATE = Path(__file__).with_name("templates") / "c_loop.c.in"
HEADER_TEMPLATE = Path(__file__).with_name("templates") / "c_loop.h.in"
CALL_TEMPLATE = Path(__file__).with_name("templates") / "c_loop_controller.c.in"
BUILD_ROOT = REPO_ROOT / "build" / "c_loop"
#: Prefix of the truth plant's generated symbols (``sim_truth_plant_step``, ...).
TRUTH_PREFIX = "sim_"
LOOP_SOURCE = "hydrosmc_loop.c"
LOOP_HEADER = "hydrosmc_loop.h"
CALL_SOURCE = "hydrosmc_loop_controller.c"
LOOP_SYMBOL = "hydrosmc_loop_run"
LIBRARY_NAME = "libhydrosmc_loop.so"
CONTROLLER_FUNCTION = "controller_step"
#: Columns of the C loop's output log, in order.
OUT_COLUMNS = ("u", "u_applied", "u_unsat", "v_hat", "f_ext_hat", "f_r_hat")
N_MEAS, N_REF, N_STATE = len(MEAS_NAMES), len(REF_NAMES), len(CONTROLLER_STATE_NAMES)
N_GAINS, N_MODES = len(GAIN_NAMES), len(MODE_NAMES)
#: Added for the truth plant's units only (never the controller: it is compiled
#: as the PLC gets it). No errno from libm lets gcc inline sqrt as one
#: instruction; finite-math-only lets it inline fmax/fmin (their NaN rules are
#: all that keeps them calls). Neither changes a finite result: both are
#: IEEE-exact operations either way, no reassociation or contraction is
#: allowed (no -ffast-math), and the plant never produces NaN or Inf
#: (tests/test_experiments.py checks every logged value).
SIMULATION_FLAGS = ("-fno-math-errno", "-ffinite-math-only", "-fno-semantic-interposition")


def _max_macro(symbols: list[str], size: str) -> str:
    """``LOOP_MAX(a_SZ_W, LOOP_MAX(b_SZ_W, ...))`` over the generated units' macros."""
    expression = f"{symbols[-1]}_SZ_{size}"
    for symbol in reversed(symbols[:-1]):
        expression = f"LOOP_MAX({symbol}_SZ_{size}, {expression})"
    return expression


def render_loop_source(sensors_symbol: str, plant: TruthPlant) -> str:
    """C source of the loop calling the controller's call, the sensors and the plant's pieces."""
    symbols = [sensors_symbol, *(TRUTH_PREFIX + f.name() for f in plant.pieces.functions())]
    return Template(TEMPLATE.read_text(encoding="utf-8")).substitute(
        sensors=sensors_symbol, prefix=TRUTH_PREFIX,
        **{f"sz_{size.lower()}": _max_macro(symbols, size) for size in ("ARG", "RES", "W", "IW")})


def render_controller_call(controller_symbol: str, precision: str) -> str:
    """C source of ``hydrosmc_loop_controller``: the controller on the loop's double arrays."""
    return Template(CALL_TEMPLATE.read_text(encoding="utf-8")).substitute(
        controller=controller_symbol, precision=precision)


def render_loop_header(plant: TruthPlant | None = None) -> str:
    """``hydrosmc_loop.h``: the loop's sizes (from the Python definitions) and prototypes.

    Without a ``plant`` the truth plant's sizes are 0 (for a program that
    calls the controller only, like the benchmark harness without the loop).
    """
    return Template(HEADER_TEMPLATE.read_text(encoding="utf-8")).substitute(
        n_truth=N_TRUTH, n_meas=N_MEAS, n_ref=N_REF, n_state=N_STATE, n_gains=N_GAINS,
        n_modes=N_MODES, n_out=len(OUT_COLUMNS), out_columns=", ".join(OUT_COLUMNS),
        n_theta=plant.pieces.theta_size if plant is not None else 0,
        two_regime=int(plant is not None and plant.pieces.coarse_sample is not None),
        stick=int(plant is not None and plant.pieces.stick_index is not None),
        stick_index=(plant.pieces.stick_index if plant is not None
                     and plant.pieces.stick_index is not None else 0),
        sample_time=repr(float(plant.truth.sample_time)) if plant is not None else "0.0")


@dataclass(frozen=True)
class CLoopBuild:
    """Where one build of the C loop lives.

    Attributes
    ----------
    folder : Path
        ``build/c_loop/c_loop-<digest>``.
    library : Path
        The shared library exporting :data:`LOOP_SYMBOL`.
    controller_dir, truth_dir : Path
        Source folders of the controller (committed) and of the truth plant (emitted).
    loop_source : Path
        The rendered ``hydrosmc_loop.c``.
    truth_objects, loop_object, call_object : list of Path, Path, Path
        Objects a C program can link together with its own controller objects
        (``call_object``: ``hydrosmc_loop_controller``, which the loop calls).
    precision : str
        The controller's precision (``"double"`` or ``"float"``).
    """

    folder: Path
    library: Path
    controller_dir: Path
    truth_dir: Path
    loop_source: Path
    truth_objects: list
    loop_object: Path
    call_object: Path
    controller_object: Path
    precision: str = "double"


def _layout(folder: Path, controller_dir: Path, truth_names: list[str],
            function: str = CONTROLLER_FUNCTION, precision: str = "double") -> CLoopBuild:
    objects = folder / "obj"
    return CLoopBuild(
        folder=folder, library=folder / LIBRARY_NAME, controller_dir=controller_dir,
        truth_dir=folder / "truth_c", loop_source=folder / LOOP_SOURCE,
        truth_objects=[objects / (Path(n).stem + ".o") for n in truth_names],
        loop_object=objects / (Path(LOOP_SOURCE).stem + ".o"),
        call_object=objects / (Path(CALL_SOURCE).stem + ".o"),
        controller_object=objects / f"{CONTROLLER_PREFIX}{function}.o", precision=precision)


def build_c_loop(plant: TruthPlant, controller_source: str | Path = "double",
                 build_root: Path | None = None,
                 function: str = CONTROLLER_FUNCTION) -> CLoopBuild:
    """Emit the truth plant, render the loop and compile everything into one library (once).

    Parameters
    ----------
    plant : TruthPlant
        Its ``step`` and ``sensors`` are emitted as C.
    controller_source : "double", "float" or path
        Folder of the generated controller (either precision: the plant is
        always double, the controller runs in its own).
    build_root : path, optional
        Default ``build/c_loop``.
    function : str
        The generated controller function the loop calls: ``controller_step``
        (default law) or ``controller_step_paper`` (the paper's law); both have
        the same signature.
    """
    controller_dir = (default_out_dir(controller_source) if controller_source in ("double", "float")
                      else Path(controller_source))
    manifest = ensure_fresh(controller_dir)
    precision = manifest["precision"]
    controller_symbol = manifest["functions"][function]["symbol"]
    controller_files = [controller_dir / f"{controller_symbol}{suffix}" for suffix in (".c", ".h")]
    functions = [*plant.pieces.functions(), plant.sensors]
    truth_files = emit_sources(functions, "double", TRUTH_PREFIX)
    loop_text = render_loop_source(TRUTH_PREFIX + plant.sensors.name(), plant)
    call_text = render_controller_call(controller_symbol, precision)
    header_text = render_loop_header(plant)
    flags = unit_flags(controller_files[0], precision)
    truth_flags = (*unit_flags(controller_files[0], "double"), *SIMULATION_FLAGS)
    digest = content_digest(
        [*((p.name, p.read_bytes()) for p in controller_files), *sorted(truth_files.items()),
         (LOOP_SOURCE, loop_text.encode()), (CALL_SOURCE, call_text.encode()),
         (LOOP_HEADER, header_text.encode())],
        (*flags, "|", *truth_flags))
    root = Path(build_root) if build_root is not None else BUILD_ROOT
    truth_sources = sorted(n for n in truth_files if n.endswith(".c"))

    def populate(scratch: Path) -> None:
        (scratch / "obj").mkdir()
        truth_dir = scratch / "truth_c"
        generate(functions, truth_dir, "double", TRUTH_PREFIX)
        (scratch / LOOP_SOURCE).write_text(loop_text, encoding="utf-8")
        (scratch / CALL_SOURCE).write_text(call_text, encoding="utf-8")
        (scratch / LOOP_HEADER).write_text(header_text, encoding="utf-8")
        units = [Unit(controller_files[0], flags, (controller_dir,)),
                 *(Unit(truth_dir / name, truth_flags, (truth_dir,)) for name in truth_sources),
                 Unit(scratch / CALL_SOURCE, flags, (scratch, controller_dir)),
                 Unit(scratch / LOOP_SOURCE, STRICT_FLAGS, (scratch, truth_dir))]
        link_shared(compile_units(units, scratch / "obj"), scratch / LIBRARY_NAME)

    folder = build_once(root / f"c_loop-{digest[:16]}", populate)
    return _layout(folder, controller_dir, truth_sources, function, precision)


def sensor_noise(plant: TruthPlant, samples: int, enabled: bool = True,
                 truth: TruthParams | None = None) -> np.ndarray:
    """(samples, 3) transducer noise [V], drawn exactly as ``run_closed_loop`` draws it.

    ``truth`` (default the plant's) supplies the seed and the RMS values.
    """
    truth = plant.truth if truth is None else truth
    if not enabled:
        return np.zeros((samples, 3))
    rng = np.random.default_rng(truth.noise_seed)
    rms = np.array([truth.position_noise_volt, truth.pressure_noise_volt,
                    truth.pressure_noise_volt])
    return rng.standard_normal((samples, 3)) * rms


_DOUBLE_P = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
_MAYBE_DOUBLE_P = ctypes.POINTER(ctypes.c_double)


@dataclass
class LoopArrays:
    """Preallocated inputs and logs of one C loop run (all C-contiguous float64)."""

    x0: np.ndarray              #: (7,)
    state0: np.ndarray          #: (6,)
    gains: np.ndarray           #: (9,)
    modes: np.ndarray           #: (3,)
    reference: np.ndarray       #: (N, 3)
    load_reference: np.ndarray  #: (N,)
    noise: np.ndarray           #: (N, 3) [V]
    quantize: bool
    delay: bool
    theta: np.ndarray           #: the truth plant's run-time values (sim/plant/runtime.py)
    substeps: int               #: its RK4 substeps
    durations: np.ndarray | None  #: (N,) sample lengths [s], None: all tau
    log_x: np.ndarray           #: (N, 7)
    log_meas: np.ndarray        #: (N, 3)
    log_state: np.ndarray       #: (N, 6)
    log_out: np.ndarray         #: (N, 6), columns OUT_COLUMNS

    @property
    def samples(self) -> int:
        return len(self.load_reference)


class TruthSample:
    """``step(x, u, F_load_ref) -> x_next`` of one truth plant, by the loop library's C.

    Calls ``hydrosmc_truth_sample`` with the run-time values and substeps of
    ``truth``: the C the loop runs, for a Python loop (with an on-line
    estimator in it) on any truth plant of the library's structure.
    """

    def __init__(self, cdll, truth: TruthParams, pieces: StepPieces):
        if truth.substeps is None:
            raise ValueError("the truth's substeps must be resolved (sim.plant.stiffness)")
        self._function = cdll.hydrosmc_truth_sample
        self._function.argtypes = [_DOUBLE_P, ctypes.c_double, ctypes.c_double, _DOUBLE_P,
                                   ctypes.c_int, ctypes.c_double, ctypes.c_int, _DOUBLE_P]
        self._function.restype = ctypes.c_int
        self.truth = truth
        self.theta = np.ascontiguousarray(pieces.theta(truth))
        self.substeps = int(truth.substeps)

    def __call__(self, x, u, f_load_ref) -> np.ndarray:
        start = np.ascontiguousarray(np.asarray(x, dtype=np.float64).ravel())
        x_next = np.empty(N_TRUTH)
        status = self._function(start, float(u), float(f_load_ref), self.theta, self.substeps,
                                float(self.truth.sample_time), 1, x_next)
        if status != 0:
            raise RuntimeError(f"hydrosmc_truth_sample returned {status}")
        return x_next


class CLoop:
    """The compiled loop, called through ctypes (one call per run).

    One library serves every truth plant of its plant's structure (load
    source, scheme, sample time): a run's :attr:`LoopInputs.truth` gives its
    own values and substeps.
    """

    def __init__(self, build: CLoopBuild, plant: TruthPlant):
        self.build_info, self.plant = build, plant
        self._cdll = ctypes.CDLL(str(build.library))
        self._run = getattr(self._cdll, LOOP_SYMBOL)
        self._run.argtypes = [ctypes.c_long, *[_DOUBLE_P] * 7, ctypes.c_int, ctypes.c_int,
                              _DOUBLE_P, ctypes.c_int, _MAYBE_DOUBLE_P, *[_DOUBLE_P] * 4]
        self._run.restype = ctypes.c_int

    def truth_functions(self, truth: TruthParams | None = None) -> tuple[TruthSample, CFunction]:
        """(truth plant step, truth sensors) of the loaded library, callable through ctypes.

        The step is ``hydrosmc_truth_sample`` with the values of ``truth``
        (default the loop's plant, resolved); the sensors are the generated
        ``truth_sensors``. A Python loop (with an on-line estimator in it)
        calls exactly the C the loop runs.
        """
        record = function_record(self.plant.sensors, TRUTH_PREFIX + self.plant.sensors.name())
        sensors = CFunction(self._cdll, self.plant.sensors.name(), record, ctypes.c_double)
        truth = self.plant.truth if truth is None else self.check_structure(truth)
        return TruthSample(self._cdll, truth, self.plant.pieces), sensors

    def check_structure(self, truth: TruthParams) -> TruthParams:
        """``truth`` with its substeps resolved, if this library can run it (else ValueError)."""
        mine = self.plant.truth
        if truth.substeps is None:
            truth = resolve_substeps(truth)
        problems = [name for name, a, b in (
            ("sample time", truth.sample_time, mine.sample_time),
            ("load source", truth.load_time_constant == 0, mine.load_time_constant == 0),
            ("load time constant", truth.load_time_constant, mine.load_time_constant),
            ("scheme", truth.scheme, mine.scheme),
            ("geometry", (truth.plant.piston_area, truth.plant.area_ratio, truth.plant.stroke),
             (mine.plant.piston_area, mine.plant.area_ratio, mine.plant.stroke)),
            ("sensors", (truth.adc_bits, truth.design.pressure_sensor_max,
                         truth.design.full_scale_voltage),
             (mine.adc_bits, mine.design.pressure_sensor_max, mine.design.full_scale_voltage)))
            if a != b]
        if problems:
            raise ValueError(f"this C loop was built for another truth plant structure "
                             f"({', '.join(problems)} differ): build one for it")
        return truth

    @classmethod
    def build(cls, plant: TruthPlant, controller_source: str | Path = "double",
              build_root: Path | None = None, function: str = CONTROLLER_FUNCTION) -> "CLoop":
        """Build (once) and load the loop for ``plant`` and the committed controller
        ``function`` (see :func:`build_c_loop`)."""
        return cls(build_c_loop(plant, controller_source, build_root, function), plant)

    def prepare(self, inputs: LoopInputs) -> LoopArrays:
        """Inputs converted and logs allocated for :meth:`run_arrays` (not timed by the bench).

        The truth plant is ``inputs.truth`` (its run-time values and substeps;
        default the loop's plant), its noise ``inputs.noise`` or drawn from
        that truth's seed.
        """
        n = len(inputs.time)

        def vector(value, size, name):
            array = np.ascontiguousarray(value, dtype=np.float64).reshape(-1)
            if array.size != size:
                raise ValueError(f"{name} must have {size} entries, got {array.size}")
            return array

        reference = np.ascontiguousarray(inputs.reference, dtype=np.float64)
        if reference.shape != (n, N_REF):
            raise ValueError(f"reference must be ({n}, {N_REF}), got {reference.shape}")
        truth = (self.plant.truth if inputs.truth is None
                 else self.check_structure(inputs.truth))
        delay = truth.computation_delay if inputs.computation_delay is None \
            else inputs.computation_delay
        if inputs.noise is not None:
            noise = np.ascontiguousarray(inputs.noise, dtype=np.float64)
            if noise.shape != (n, N_MEAS):
                raise ValueError(f"noise must be ({n}, {N_MEAS}), got {noise.shape}")
        else:
            noise = np.ascontiguousarray(sensor_noise(self.plant, n, inputs.sensor_noise, truth))
        durations = (None if inputs.durations is None
                     else vector(inputs.durations, n, "durations"))
        return LoopArrays(
            x0=vector(inputs.x0, N_TRUTH, "x0"),
            state0=vector(inputs.controller_state0, N_STATE, "controller_state0"),
            gains=vector(inputs.gains, N_GAINS, "gains"),
            modes=vector(inputs.modes, N_MODES, "modes"),
            reference=reference, load_reference=vector(inputs.load_reference, n, "load_reference"),
            noise=noise, quantize=bool(inputs.quantize), delay=bool(delay),
            theta=np.ascontiguousarray(self.plant.pieces.theta(truth)),
            substeps=int(truth.substeps or 0), durations=durations,
            log_x=np.zeros((n, N_TRUTH)), log_meas=np.zeros((n, N_MEAS)),
            log_state=np.zeros((n, N_STATE)), log_out=np.zeros((n, len(OUT_COLUMNS))))

    def run_arrays(self, arrays: LoopArrays) -> None:
        """One call of the C loop over ``arrays`` (fills its logs in place)."""
        a = arrays
        durations = (None if a.durations is None
                     else a.durations.ctypes.data_as(_MAYBE_DOUBLE_P))
        status = self._run(a.samples, a.x0, a.state0, a.gains, a.modes, a.reference,
                           a.load_reference, a.noise, int(a.quantize), int(a.delay),
                           a.theta, a.substeps, durations,
                           a.log_x, a.log_meas, a.log_state, a.log_out)
        if status != 0:
            raise RuntimeError(f"{LOOP_SYMBOL} returned {status} (1 sensors, 2 controller, "
                               f"3 plant failed; -1 NULL array)")

    def run(self, inputs: LoopInputs) -> LoopLog:
        """Simulate ``inputs`` like ``run_closed_loop(plant, C controller, inputs)``."""
        arrays = self.prepare(inputs)
        self.run_arrays(arrays)
        return to_log(inputs, arrays)


def to_log(inputs: LoopInputs, arrays: LoopArrays) -> LoopLog:
    """The C loop's logs as a :class:`sim.closed_loop.LoopLog`."""
    out = {name: arrays.log_out[:, i].copy() for i, name in enumerate(OUT_COLUMNS)}
    return LoopLog(
        time=np.asarray(inputs.time, dtype=float), x_truth=arrays.log_x.copy(),
        meas=arrays.log_meas.copy(), reference=arrays.reference.copy(),
        load_reference=arrays.load_reference.copy(), u=out["u"], u_applied=out["u_applied"],
        u_unsat=out["u_unsat"], v_hat=out["v_hat"], f_ext_hat=out["f_ext_hat"],
        f_r_hat=out["f_r_hat"], controller_state=arrays.log_state.copy(),
        auxiliary=np.zeros((len(inputs.time), 0)), controller="c-loop")
