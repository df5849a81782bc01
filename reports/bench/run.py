"""``hydrosmc bench``: the controller step and the closed loop, side by side with the alternatives.

One run measures everything on the same machine at the same time, because
these machines are noisy and only ratios travel. It prints a table
and writes ``out/bench.json``:

* ``controller_step_ns`` -- the generated step in a C harness (no Python),
  median per call over >= 10^6 calls cycling through inputs recorded from
  experiment 1 (double and float builds); ``plc_step_ns`` the same for the
  PLC wrapper ``hydrosmc_step``;
* ``controller_step_instructions`` -- x86 instructions per call (callgrind),
  ``controller_step_text_bytes`` (``size``/``nm``), ``controller_step_max_stack_bytes``
  (``-fstack-usage``), ``controller_step_operations`` (CasADi's operation count,
  the lower bound the time is held against);
* ``ctypes_call_ns`` / ``casadi_function_call_ns`` -- the same step from Python;
* ``closed_loop_realtime_factor`` -- experiment 1, 10 s simulated, truth plant
  with its RK4 substeps, all in C (:mod:`sim.c_loop`): simulated s per wall s;
* ``python_control_ratio`` / ``numpy_loop_ratio`` -- the identical loop in
  python-control (``nlsys`` + ``interconnect`` + ``input_output_response``) and
  in the plain numpy loop, their wall time per simulated second over ours;
  their trajectories are compared with the C loop's as well;
* ``codegen_seconds`` -- ``hydrosmc codegen`` (what ``make codegen`` runs) into
  a temporary folder, warm environment; ``generated_c/`` is not touched.

``BENCH_QUICK=1`` (or ``--quick``) shrinks every count so the test suite can
check that the file is written with every key in a few seconds.
"""
from __future__ import annotations

import dataclasses
import json
import logging
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cbuild.binding import ensure_fresh, load_library
from cbuild.compiler import CC
from codegen.emit import PRECISIONS
from codegen.manifest import MANIFEST_NAME, REPO_ROOT
from design.controller import VARIANT_MODES
from sim.c_loop import CLoop
from sim.experiments import experiment_spec, loop_inputs, make_setup
from sim.plant.integration import SCHEMES

from . import harness as harness_lib
from . import python_loops
from .schemes import compare_schemes
from .table import goals_and_notes, machine, operation_count

LOG = logging.getLogger(__name__)

QUICK_ENV = "BENCH_QUICK"
DEFAULT_OUT = REPO_ROOT / "out" / "bench.json"
DEFAULT_BUILD = REPO_ROOT / "build" / "bench"
EXPERIMENT = "sine-squared"     #: experiment 1
VARIANT = "proposed"
COMMAND = "make bench   (= .venv/bin/hydrosmc bench)"

#: Every key docs/benchmarks.md documents; tests/test_bench.py checks them.
REQUIRED_KEYS = (
    "controller_step_ns", "controller_step_instructions", "controller_step_text_bytes",
    "controller_step_max_stack_bytes", "ctypes_call_ns", "casadi_function_call_ns",
    "closed_loop_realtime_factor", "python_control_ratio", "numpy_loop_ratio", "codegen_seconds")


@dataclass(frozen=True)
class Budget:
    """How much of everything one run measures."""

    loop_seconds: float = 10.0         #: simulated time of experiment 1 in C [s]
    loop_repeats: int = 8              #: timed C loop runs (median), in 4 slots
    step_calls: int = 2_000_000        #: harness calls per build and mode
    step_batch: int = 1000             #: calls per clock reading
    callgrind_calls: int = 20_000      #: calls under callgrind
    callgrind_loop_samples: int = 500  #: loop samples under callgrind
    per_call_rows: int = 2000          #: Python calls per repeat
    per_call_repeats: int = 5
    python_seconds: float = 2.0        #: simulated time of the Python loops [s]
    codegen_runs: int = 2              #: measured codegen runs (after one warm-up)
    codegen_warmup: bool = True


FULL = Budget()
QUICK = Budget(loop_seconds=1.0, loop_repeats=4, step_calls=20_000, callgrind_calls=200,
               callgrind_loop_samples=20, per_call_rows=50, per_call_repeats=1,
               python_seconds=0.05, codegen_runs=1, codegen_warmup=False)


#: Sections of out/bench.json written by another command (``make target``):
#: a new ``make bench`` keeps them from the file it replaces.
KEPT_SECTIONS = ("target",)


def write_result(result: dict, path: Path) -> None:
    """Write ``result`` as JSON (numpy scalars converted), keeping the
    :data:`KEPT_SECTIONS` of an existing file that ``result`` lacks."""
    path = Path(path)
    if path.is_file():
        try:
            existing = json.loads(path.read_text(encoding="utf-8"))
        except ValueError:
            existing = {}
        for key in KEPT_SECTIONS:
            if key in existing and key not in result:
                result = {**result, key: existing[key]}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result, indent=2, default=_json_default) + "\n", encoding="utf-8")


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serializable: {type(value)}")


def _time_c_loop(loop: CLoop, arrays, repeats: int) -> list[float]:
    walls = []
    for _ in range(repeats):
        start = time.perf_counter()
        loop.run_arrays(arrays)
        walls.append(time.perf_counter() - start)
    return walls


def _head(arrays, samples: int):
    """The first ``samples`` samples of a :class:`sim.c_loop.LoopArrays`."""
    cut = {name: getattr(arrays, name)[:samples] for name in (
        "reference", "load_reference", "noise", "log_x", "log_meas", "log_state", "log_out")}
    return dataclasses.replace(arrays, **cut)


def _max_difference(a, b) -> float:
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b)))) if np.size(a) else 0.0


def time_codegen(runs: int, warmup: bool, work_dir: Path, committed: Path) -> dict:
    """Wall seconds of ``hydrosmc codegen`` into a temporary folder; does it match ``committed``?"""
    script = Path(sys.executable).with_name("hydrosmc")
    command = [str(script)] if script.exists() else [sys.executable, "-m", "hydrosmc.cli"]
    out = Path(work_dir) / "double"
    full = [*command, "codegen", "--precision", "double", "--out", str(out)]
    if warmup:
        subprocess.run(full, capture_output=True, check=True)
    walls = []
    for _ in range(runs):
        shutil.rmtree(out, ignore_errors=True)
        start = time.perf_counter()
        subprocess.run(full, capture_output=True, check=True)
        walls.append(time.perf_counter() - start)
    matches = all((committed / p.name).is_file()
                  and (committed / p.name).read_bytes() == p.read_bytes()
                  for p in out.iterdir()) and (out / MANIFEST_NAME).is_file()
    return {"double": float(np.median(walls)), "runs": walls, "command": " ".join(full[:-2]),
            "matches_generated_c": bool(matches)}


def run_bench(budget: Budget, quick: bool, build_dir: Path, controller_root: Path) -> dict:
    """Measure everything once; returns the result dict (see the module docstring)."""
    build_dir = Path(build_dir)
    build_dir.mkdir(parents=True, exist_ok=True)
    controller_dirs = {p: Path(controller_root) / p for p in PRECISIONS}
    for folder in controller_dirs.values():
        ensure_fresh(folder)            # StaleCodeError: run make codegen
    info = machine(CC)
    setup = make_setup("symbolic")
    plant, design = setup.plant, setup.design
    modes = np.asarray(VARIANT_MODES[VARIANT], dtype=float)
    spec = dataclasses.replace(experiment_spec(EXPERIMENT, setup.params.stroke),
                               duration=budget.loop_seconds)

    LOG.info("closed loop in C: %g s of experiment 1, %d runs", budget.loop_seconds,
             budget.loop_repeats)
    loop = CLoop.build(plant, controller_dirs["double"], build_dir / "c_loop")
    arrays = loop.prepare(loop_inputs(setup, spec, setup.gains, modes))
    # The C loop is timed in slots before, between and after the Python
    # loops, so a load change on the machine hits both sides of the ratios.
    slots = 4
    per_slot = [budget.loop_repeats // slots + (i < budget.loop_repeats % slots)
                for i in range(slots)]
    loop.run_arrays(arrays)                   # warm-up: page in logs and code
    walls = _time_c_loop(loop, arrays, per_slot[0])

    LOG.info("C harness: %d calls per build and mode", budget.step_calls)
    work = build_dir / "harness"
    work.mkdir(parents=True, exist_ok=True)
    step_inputs = harness_lib.write_step_inputs(work / "step_inputs.bin", arrays.log_meas,
                                                arrays.reference, arrays.log_state,
                                                arrays.gains, arrays.modes)
    loop_file = harness_lib.write_loop_inputs(work / "loop_inputs.bin",
                                              _head(arrays, budget.callgrind_loop_samples))
    step_ns, step_spread, plc_ns, text, stack = {}, {}, {}, {}, {}
    instructions, plc_instructions = {}, {}
    loop_profile = None
    valgrind = harness_lib.valgrind_available()
    for precision in PRECISIONS:
        harness = harness_lib.build_harness(controller_dirs[precision], precision, work / precision,
                                            loop.build_info if precision == "double" else None)
        timed = harness_lib.time_step(harness, step_inputs, "step", budget.step_calls,
                                      budget.step_batch)
        step_ns[precision], step_spread[precision] = timed["median"], timed
        plc_ns[precision] = harness_lib.time_step(harness, step_inputs, "plc", budget.step_calls,
                                                  budget.step_batch)["median"]
        step_object = harness.objects["hydrosmc_controller_step.c"]
        text[precision] = {
            "object": harness_lib.text_bytes(step_object),
            "function": harness_lib.text_bytes(step_object, harness_lib.STEP_SYMBOL),
            "plc_objects": sum(harness_lib.text_bytes(o) for o in harness.objects.values())}
        stack[precision] = harness_lib.max_stack_bytes(harness)
        if valgrind:
            counts = harness_lib.callgrind_counts(harness, step_inputs, budget.callgrind_calls,
                                                  work)
            instructions[precision] = counts["controller_step"]
            plc_instructions[precision] = counts["plc_step"]
            if harness.with_loop:
                loop_profile = harness_lib.callgrind_loop(
                    harness, loop_file, budget.callgrind_loop_samples, work,
                    "hydrosmc_truth_sample", "sim_" + plant.sensors.name())

    LOG.info("truth plant schemes side by side: %s", ", ".join(SCHEMES))
    truth_schemes = compare_schemes(setup, spec, modes, controller_dirs["double"], build_dir,
                                    max(budget.loop_repeats // 2, 1))

    LOG.info("Python-side calls: %d rows x %d", budget.per_call_rows, budget.per_call_repeats)
    library = load_library(controller_dirs["double"], build_dir / "clib")
    rows = [(arrays.log_meas[k], arrays.reference[k], arrays.log_state[k], arrays.gains,
             arrays.modes) for k in range(min(budget.per_call_rows, arrays.samples))]
    calls = python_loops.per_call_ns(design, library, rows, budget.per_call_repeats)
    casadi_calls = max(budget.per_call_rows // 10, 10)
    x0, ref0 = arrays.x0, arrays.reference[0]
    casadi_us = {
        "truth_plant_step": python_loops.casadi_call_us(plant.step, (x0, 0.1, 100.0),
                                                        casadi_calls),
        "truth_sensors": python_loops.casadi_call_us(plant.sensors, (x0, np.zeros(3)),
                                                     casadi_calls),
        "controller_step": python_loops.casadi_call_us(
            design.controller_step, (x0[[0, 2, 3]], ref0, arrays.state0, arrays.gains, modes),
            casadi_calls)}

    python_seconds = min(budget.python_seconds, budget.loop_seconds)
    py_inputs = loop_inputs(setup, dataclasses.replace(spec, duration=python_seconds),
                            setup.gains, modes)
    n_py = len(py_inputs.time)
    reference_x = arrays.log_x[:n_py]
    LOG.info("python-control loop: %g s simulated", python_seconds)
    walls += _time_c_loop(loop, arrays, per_slot[1])
    pc_loop = python_loops.python_control_loop(plant, design.controller_step, py_inputs)
    pc_wall, pc = python_loops.run_python_control(pc_loop, py_inputs.time)
    walls += _time_c_loop(loop, arrays, per_slot[2])
    combined_loop = python_loops.python_control_combined_loop(plant, design.controller_step,
                                                              py_inputs)
    combined_wall, combined = python_loops.run_python_control(combined_loop, py_inputs.time)
    pc_calls = pc["calls_per_sample"]
    function_us = (casadi_us["truth_plant_step"] * pc_calls["plant_update"]
                   + casadi_us["truth_sensors"] * pc_calls["plant_output"]
                   + casadi_us["controller_step"] * (pc_calls["controller_update"]
                                                     + pc_calls["controller_output"]))
    LOG.info("numpy loop: %g s simulated", python_seconds)
    np_wall, np_log = python_loops.numpy_loop(plant, design.controller_step, py_inputs)
    walls += _time_c_loop(loop, arrays, per_slot[3])
    c_per_second = float(np.median(walls)) / budget.loop_seconds

    LOG.info("codegen timing")
    with tempfile.TemporaryDirectory(prefix="hydrosmc-bench-codegen-") as scratch:
        codegen = time_codegen(budget.codegen_runs, budget.codegen_warmup, Path(scratch),
                               controller_dirs["double"])

    scaled = python_seconds < budget.loop_seconds
    result = {
        "command": COMMAND, "quick": quick, "budget": dataclasses.asdict(budget), "machine": info,
        "controller_step_ns": step_ns, "controller_step_ns_spread": step_spread,
        "plc_step_ns": plc_ns,
        "controller_step_instructions": instructions or None,
        "plc_step_instructions": plc_instructions or None,
        "controller_step_text_bytes": text, "controller_step_max_stack_bytes": stack,
        "controller_step_operations": operation_count(design.controller_step),
        "ctypes_call_ns": {k: calls[k] for k in ("ctypes_cfunction", "ctypes_bare")},
        "casadi_function_call_ns": calls["casadi_function"],
        "casadi_calls_us": casadi_us,
        "closed_loop_realtime_factor": budget.loop_seconds / float(np.median(walls)),
        "closed_loop": {
            "experiment": EXPERIMENT, "variant": VARIANT, "simulated_seconds": budget.loop_seconds,
            "samples": arrays.samples, "sample_time": setup.truth.sample_time,
            "substeps": setup.truth.substeps, "wall_seconds_median": float(np.median(walls)),
            "wall_seconds_min": min(walls), "wall_seconds": walls,
            "realtime_factor_best": budget.loop_seconds / min(walls)},
        "closed_loop_instructions_per_sample": loop_profile,
        "truth_schemes": truth_schemes,
        "python_control_ratio": (pc_wall / python_seconds) / c_per_second,
        "python_control": {
            "simulated_seconds": python_seconds, "wall_seconds": pc_wall, "scaled": scaled,
            "per_sample_us": pc_wall / n_py * 1e6, "calls_per_sample": pc_calls,
            "function_us_per_sample": function_us,
            "max_state_difference_vs_c": _max_difference(pc["states"][:7].T, reference_x),
            "max_u_difference_vs_c": _max_difference(pc["u"], arrays.log_out[:n_py, 0])},
        "python_control_combined_ratio": (combined_wall / python_seconds) / c_per_second,
        "python_control_combined": {
            "simulated_seconds": python_seconds, "wall_seconds": combined_wall, "scaled": scaled,
            "per_sample_us": combined_wall / n_py * 1e6,
            "calls_per_sample": combined["calls_per_sample"],
            "max_state_difference_vs_c": _max_difference(combined["states"][:7].T, reference_x)},
        "numpy_loop_ratio": (np_wall / python_seconds) / c_per_second,
        "numpy_loop": {
            "simulated_seconds": python_seconds, "wall_seconds": np_wall, "scaled": scaled,
            "per_sample_us": np_wall / n_py * 1e6,
            "max_state_difference_vs_c": _max_difference(np_log.x_truth, reference_x)},
        "codegen_seconds": codegen["double"], "codegen": codegen,
    }
    result["machine"]["load_average_end"] = list(os.getloadavg())
    result["goals"], result["notes"] = goals_and_notes(result)
    missing = [k for k in REQUIRED_KEYS if k not in result]
    if missing:
        raise AssertionError(f"bench result lacks {missing}")
    bad = [k for k in ("closed_loop_realtime_factor", "python_control_ratio", "numpy_loop_ratio",
                       "codegen_seconds") if not math.isfinite(result[k])]
    if bad:
        raise RuntimeError(f"non-finite results: {bad}")
    return result
