"""The C benchmark harness: controller step timing, callgrind counts, code size, stack.

:func:`build_harness` links ``reports/bench/templates/bench_harness.c`` with the
objects of ``generated_c/<precision>`` (compiled here with the strict flags
of :mod:`cbuild.binding` plus ``-fstack-usage``) and, for double, with the C
closed loop of :mod:`sim.c_loop`. No Python runs between the timed calls.

* :func:`time_step` -- median ns per call over batches (``clock_gettime``);
* :func:`callgrind_counts` -- instructions per call (``valgrind --tool=callgrind``,
  inclusive counts per function from ``callgrind_annotate``), repeatable
  where time is not;
* :func:`text_bytes`, :func:`max_stack_bytes` -- from ``size -A`` / ``nm -S``
  and gcc's call graph with frame sizes (``-fcallgraph-info=su``).
"""
from __future__ import annotations

import logging
import re
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cbuild.binding import plc_sources
from cbuild.compiler import (
    STRICT_FLAGS,
    Unit,
    build_once,
    compile_units,
    content_digest,
    link_executable,
    unit_flags,
)
from cbuild.stack import worst_stack
from sim.c_loop import LOOP_HEADER, N_MEAS, N_REF, N_STATE, CLoopBuild, render_loop_header

LOG = logging.getLogger(__name__)

HARNESS_SOURCE = Path(__file__).with_name("templates") / "bench_harness.c"
STEP_SYMBOL = "hydrosmc_controller_step"
#: Frame sizes and the call graph of every PLC object (cbuild.stack).
STACK_FLAGS = ("-fstack-usage", "-fcallgraph-info=su")
PLC_SYMBOL = "hydrosmc_step"


@dataclass(frozen=True)
class Harness:
    """One built harness program and the controller objects it contains."""

    precision: str
    executable: Path
    objects: dict          #: unit file name -> object path (with a .su beside it)
    with_loop: bool


def build_harness(controller_dir: Path, precision: str, build_root: Path,
                  loop: CLoopBuild | None = None) -> Harness:
    """Compile the harness for ``generated_c/<precision>`` under ``build_root`` (once).

    ``loop`` (double only) links the C closed loop's truth-plant and loop
    objects too, enabling the harness's ``loop`` mode. The build folder is
    named by a digest of the sources, flags and loop build, so it is reused
    only for the same inputs.
    """
    controller_dir = Path(controller_dir)
    units = [Unit(source, (*unit_flags(source, precision), *STACK_FLAGS), (controller_dir,))
             for source in plc_sources(controller_dir)]
    header = ((loop.folder / LOOP_HEADER).read_text(encoding="utf-8") if loop
              else render_loop_header())
    harness_flags = (*STRICT_FLAGS, *(("-DHARNESS_WITH_LOOP",) if loop else ()))
    extra = [*loop.truth_objects, loop.call_object, loop.loop_object] if loop else []
    digest = content_digest(
        [*((u.source.name, u.source.read_bytes()) for u in units),
         *((h.name, h.read_bytes()) for h in sorted(controller_dir.glob("*.h"))),
         (HARNESS_SOURCE.name, HARNESS_SOURCE.read_bytes()), (LOOP_HEADER, header.encode()),
         *((str(path), b"") for path in extra)],
        (*harness_flags, *(flag for u in units for flag in u.flags)))
    executable_name = f"bench_harness_{precision}"

    def populate(scratch: Path) -> None:
        (scratch / LOOP_HEADER).write_text(header, encoding="utf-8")
        harness = Unit(HARNESS_SOURCE, harness_flags, (controller_dir, scratch))
        objects = compile_units([*units, harness], scratch)
        link_executable([*objects, *extra], scratch / executable_name)

    folder = build_once(Path(build_root) / f"harness-{precision}-{digest[:16]}", populate)
    return Harness(precision=precision, executable=folder / executable_name,
                   objects={u.source.name: folder / (u.source.stem + ".o") for u in units},
                   with_loop=bool(loop))


def write_step_inputs(path: Path, meas, reference, state, gains, modes) -> Path:
    """The harness's INPUTS file: rows, gains, modes, rows x (meas, ref, state)."""
    rows = np.hstack([np.asarray(meas), np.asarray(reference), np.asarray(state)])
    width = N_MEAS + N_REF + N_STATE
    if rows.shape[1] != width:
        raise ValueError(f"rows must be (n, {width}), got {rows.shape}")
    data = np.concatenate([[len(rows)], np.ravel(gains), np.ravel(modes), rows.ravel()])
    data.astype("<f8").tofile(path)
    return Path(path)


def write_loop_inputs(path: Path, arrays) -> Path:
    """The harness's LOOP file from :class:`sim.c_loop.LoopArrays`."""
    a = arrays
    rows = np.column_stack([a.reference, a.load_reference, a.noise])
    if a.durations is not None:
        raise ValueError("the harness runs samples of the nominal length only")
    data = np.concatenate([[a.samples, float(a.quantize), float(a.delay)], a.x0, a.state0,
                           a.gains, a.modes, [float(a.substeps)], a.theta, rows.ravel()])
    data.astype("<f8").tofile(path)
    return Path(path)


_FIELD = re.compile(r"(\w+)=(-?[\d.eE+-]+)")


def _run(command: list[str]) -> str:
    LOG.debug("%s", " ".join(command))
    result = subprocess.run(command, capture_output=True, text=True, check=False)
    if result.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} exited with {result.returncode}:\n"
                           f"{result.stderr.strip() or result.stdout.strip()}")
    return result.stdout


def time_step(harness: Harness, inputs: Path, mode: str, calls: int, batch: int) -> dict:
    """Per-call ns of ``mode`` ("step" or "plc"): median, p10, p90, min over batches."""
    line = _run([str(harness.executable), mode, str(inputs), str(calls), str(batch)])
    values = {k: float(v) for k, v in _FIELD.findall(line)}
    if values.get("status", 1) != 0:
        raise RuntimeError(f"harness {mode}: a generated function failed: {line}")
    return {"median": values["median_ns"], "p10": values["p10_ns"], "p90": values["p90_ns"],
            "min": values["min_ns"], "calls": int(values["calls"]), "batch": int(values["batch"])}


def valgrind_available() -> bool:
    return bool(shutil.which("valgrind") and shutil.which("callgrind_annotate"))


_ANNOTATE_LINE = re.compile(r"^\s*([\d,]+)\s+\(\s*[\d.]+%\)\s+(.*?):(\S+?)(?:\s+\[(.*)\])?\s*$")


def _annotate(out_file: Path, inclusive: bool) -> list[tuple[int, str, str]]:
    """``(Ir, function, object)`` rows of ``callgrind_annotate``."""
    text = _run(["callgrind_annotate", f"--inclusive={'yes' if inclusive else 'no'}",
                 "--threshold=100", str(out_file)])
    rows = []
    for line in text.splitlines():
        match = _ANNOTATE_LINE.match(line)
        if match:
            rows.append((int(match.group(1).replace(",", "")), match.group(3),
                         match.group(4) or match.group(2)))
    return rows


def _callgrind(harness: Harness, arguments: list[str], out_file: Path) -> Path:
    _run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out_file}",
          str(harness.executable), *arguments])
    return out_file


def _inclusive(rows, symbol: str) -> int:
    """Largest inclusive count listed for ``symbol`` (it appears once per file/object)."""
    counts = [ir for ir, function, _ in rows if function == symbol]
    if not counts:
        raise RuntimeError(f"callgrind_annotate lists no {symbol}")
    return max(counts)


def callgrind_counts(harness: Harness, inputs: Path, calls: int, work_dir: Path) -> dict:
    """Instructions per call of the controller step and of the PLC wrapper (callgrind)."""
    out = _callgrind(harness, ["profile", str(inputs), str(calls)],
                     Path(work_dir) / f"callgrind.step.{harness.precision}")
    rows = _annotate(out, inclusive=True)
    # profile mode calls the step `calls` times directly and `calls` times
    # inside hydrosmc_step, so its inclusive count covers 2 * calls calls.
    return {"controller_step": _inclusive(rows, STEP_SYMBOL) / (2 * calls),
            "plc_step": _inclusive(rows, PLC_SYMBOL) / calls, "calls": calls}


#: libm routines by what they compute (glibc's tanh runs on expm1).
_LIBM_GROUPS = (("expm1", "tanh"), ("tanh", "tanh"), ("pow", "pow"), ("exp", "exp"),
                ("fmax", "fmax"), ("fmin", "fmin"), ("sqrt", "sqrt"), ("floor", "floor"))


def libm_group(function: str) -> str | None:
    """The libm routine a callgrind function row belongs to; None for our own code."""
    if function.startswith(("sim_", "hydrosmc_")):
        return None          # generated helpers (sim_truth_plant_step_fmax, ...)
    base = function.split("@")[0].lstrip("_")
    for needle, group in _LIBM_GROUPS:
        if base == needle or base.startswith((f"{needle}_", f"ieee754_{needle}")):
            return group
    return None


def callgrind_loop(harness: Harness, loop_inputs: Path, samples: int, work_dir: Path,
                   plant_symbol: str, sensors_symbol: str) -> dict:
    """Instructions per sample of the C closed loop, split by function and by libm call."""
    out = _callgrind(harness, ["loop", str(loop_inputs)], Path(work_dir) / "callgrind.loop")
    inclusive = _annotate(out, inclusive=True)
    per_sample: dict[str, object] = {name: _inclusive(inclusive, symbol) / samples
                                     for name, symbol in (
        ("total", "hydrosmc_loop_run"), ("truth_plant_step", plant_symbol),
        ("truth_sensors", sensors_symbol), ("controller_step", STEP_SYMBOL))}
    libm: dict[str, float] = {}
    for ir, function, _ in _annotate(out, inclusive=False):
        group = libm_group(function)
        if group is not None:
            libm[group] = libm.get(group, 0.0) + ir / samples
    per_sample["libm"] = dict(sorted(libm.items(), key=lambda item: -item[1]))
    per_sample["samples"] = samples
    return per_sample


def text_bytes(obj: Path, symbol: str | None = None) -> int:
    """``.text`` bytes of an object (``size -A``), or of one symbol in it (``nm -S``)."""
    if symbol is None:
        for line in _run(["size", "-A", str(obj)]).splitlines():
            parts = line.split()
            if parts and parts[0] == ".text":
                return int(parts[1])
        raise RuntimeError(f"size -A {obj}: no .text section")
    for line in _run(["nm", "-S", str(obj)]).splitlines():
        parts = line.split()
        if len(parts) == 4 and parts[3] == symbol and parts[2] in "Tt":
            return int(parts[1], 16)
    raise RuntimeError(f"nm -S {obj}: no symbol {symbol}")


def max_stack_bytes(harness: Harness) -> dict:
    """Deepest stack of one ``hydrosmc_step`` (and of the controller step
    alone) in our code, from gcc's call graph with frame sizes
    (:func:`cbuild.stack.worst_stack`); libm's own frames (sqrt) are not
    included. ``frames`` are the frames along the deepest chain;
    ``all_static`` means every frame is fixed at compile time (exact)."""
    objects = list(harness.objects.values())
    plc = worst_stack(objects, PLC_SYMBOL)
    step = worst_stack(objects, STEP_SYMBOL)
    return {"plc_step": plc["bytes"], "controller_step": step["bytes"],
            "frames": plc["frames"], "all_static": plc["all_static"]}
