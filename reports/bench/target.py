"""``make target``: the PLC units on a Cortex-M4F and a Cortex-M7 under qemu, measured.

For each configuration of :data:`CONFIGURATIONS` (board, precision) the
committed ``generated_c/<precision>`` PLC units are cross-compiled with the
generated files' flags (:mod:`cbuild.target`), a recorded input sequence is
replayed through ``hydrosmc_step`` on qemu and on the host, and the results
go into ``out/bench.json`` under ``target.<board>.<precision>``:

* ``instructions_per_step`` -- mean over the recorded normal operation
  (``-icount`` + SysTick, exact to about 2 instructions of call overhead);
* ``flash_bytes``, ``ram_bytes`` -- what the PLC units add to the smallest
  program with one controller (``cbuild.target.footprint``), with the
  generated files' flags, and ``..._no_math_errno`` with ``-fno-math-errno``
  (newlib's ``sqrtf`` then never sets errno, whose 1 KiB block goes);
  ``controller_bytes`` -- ``sizeof(hydrosmc_controller)``, the RAM of one more axis;
* ``stack_bytes`` -- deepest stack measured below the replay loop (painted,
  libm included); ``stack_bytes_bound`` the worst case of the PLC code from
  gcc's call graph (every path, libm's frames excluded);
* ``bit_identical`` -- every output and every bit of the controller memory
  equal to the host build's, over all steps (normal and faults);
* ``risky_flags_bit_identical`` -- the same with ``-std=gnu11
  -ffp-contract=fast -fno-math-errno -O3`` (the source pins contraction off);
* ``plc_objects`` -- text/data/bss, writable data symbols, undefined symbols
  of the three objects; ``fused_multiply_add`` -- fused instructions in them.

The input (:func:`record_inputs`): what the wrapper saw in the first
:data:`RECORDED_SAMPLES` samples of experiment 2 (sinusoidal, proposed
variant, truth plant with sensor noise and ADC, the double wrapper in the
fault campaign's closed loop on the host, so the recorded readings follow
the wrapper's own commands and its model checks hold), then
:data:`FAULT_SAMPLES` more samples of the same run with sensor and reference
faults injected, so the guards' branches run on the target too. Replayed
open loop, one cycle per row: a difference between targets cannot feed back.
"""
from __future__ import annotations

import argparse
import json
import logging
import subprocess
import sys
from pathlib import Path

import numpy as np

from cbuild import target as tgt
from cbuild.binding import load_library
from cbuild.stack import worst_stack
from codegen.manifest import REPO_ROOT
from codegen.project import default_out_dir
from design.controller import VARIANT_MODES
from sim.controllers import WrapperController
from sim.experiments import experiment_spec, loop_inputs, make_setup
from sim.fault_injection import Injector
from sim.fault_loop import run_fault_loop
from sim.fault_plant import build_fault_plant
from sim.fault_scenario import Scenario

from .run import DEFAULT_OUT, write_result

LOG = logging.getLogger(__name__)

DEFAULT_BUILD = REPO_ROOT / "build" / "target"
COMMAND = "make target   (= .venv/bin/python -m reports.bench.target)"
EXPERIMENT, VARIANT = "sinusoidal", "proposed"
RECORDED_SAMPLES = 2000        #: normal operation, the instruction counts' basis
FAULT_SAMPLES = 300            #: then faults injected (see :func:`inject_faults`)
#: (board, precision), the two of the acceptance first.
CONFIGURATIONS = (("cortex-m4f", "float"), ("cortex-m7", "double"),
                  ("cortex-m7", "float"), ("cortex-m4f", "double"))
#: Flags a careless build might use; the results must not change.
RISKY_FLAGS = ("-std=gnu11", "-ffp-contract=fast", "-fno-math-errno", "-O3")
NO_MATH_ERRNO = ("-fno-math-errno",)
#: Columns of the recorded rows (hydrosmc_input's reals, in order).
COLUMNS = ("x_p", "p_A", "p_B", "x_d", "dx_d", "ddx_d")


def inject_faults(rows: np.ndarray) -> np.ndarray:
    """A copy of ``rows`` [SI] with one fault of each kind the guards detect
    (offsets in samples): NaN position (10), infinite p_A (40), p_B above
    the sensor band (70..75), a 5 mm position jump (110), a stuck position
    reading (150..229), NaN and too fast references (250, 260), a position
    outside the stroke (280)."""
    rows = np.array(rows, dtype=float)
    column = {name: i for i, name in enumerate(COLUMNS)}
    rows[10, column["x_p"]] = np.nan
    rows[40, column["p_A"]] = np.inf
    rows[70:76, column["p_B"]] = 2e7
    rows[110, column["x_p"]] += 5e-3
    rows[150:230, column["x_p"]] = rows[150, column["x_p"]]
    rows[250, column["x_d"]] = np.nan
    rows[260, column["dx_d"]] = 1e3
    rows[280, column["x_p"]] = -1.0
    return rows


def record_inputs(samples: int = RECORDED_SAMPLES, faults: int = FAULT_SAMPLES,
                  build_root: Path | None = None,
                  precision: str = "double") -> tuple[np.ndarray, np.ndarray]:
    """``(rows, modes)``: what the ``precision`` wrapper saw in experiment 2 (see
    the module docstring); rows ``(samples + faults, 6)`` in :data:`COLUMNS` order.

    Each precision records its own run: replayed open loop, the other
    precision's commands would differ from the recorded motion by their
    rounding, and the mass balances would see it."""
    setup = make_setup("symbolic")
    modes = np.asarray(VARIANT_MODES[VARIANT], dtype=float)
    spec = experiment_spec(EXPERIMENT, setup.params.stroke)
    inputs = loop_inputs(setup, spec, setup.gains, modes)
    log = run_fault_loop(build_fault_plant(setup.truth, build_root), setup.truth,
                         WrapperController(load_library(precision), setup.gains,
                                           spec.start_position),
                         inputs, Injector(Scenario(name="recorded", experiment=EXPERIMENT),
                                          setup.params))
    rows = np.hstack([log.meas, log.reference])[:samples + faults]
    if len(rows) < samples + faults:
        raise ValueError(f"experiment {EXPERIMENT} has only {len(rows)} samples")
    rows[samples:] = inject_faults(rows[samples:])
    return rows, modes


def recorded_inputs_name(precision: str) -> str:
    """File name of the recorded inputs of ``precision`` in the runs folder."""
    return f"recorded_inputs_{precision}.bin"


def _versions() -> dict:
    def first_line(command):
        done = subprocess.run(command, capture_output=True, text=True, check=False)
        return done.stdout.splitlines()[0] if done.returncode == 0 and done.stdout else None
    return {"gcc": first_line([tgt.tool("gcc"), "--version"]),
            "qemu": first_line([tgt.QEMU, "--version"])}


def measure_configuration(board: tgt.Board, precision: str, inputs: Path, host: tgt.Replay,
                          build_root: Path, work: Path) -> dict:
    """Every number of one ``target.<board>.<precision>`` entry."""
    source_dir = default_out_dir(precision)
    build = tgt.build_replay(source_dir, board, build_root)
    replay = tgt.run_replay(build, inputs, work)
    differing = tgt.differing_steps(host.records, replay.records)
    risky = tgt.build_replay(source_dir, board, build_root, RISKY_FLAGS)
    risky_differing = tgt.differing_steps(host.records, tgt.run_replay(risky, inputs, work).records)
    normal = replay.instructions()[:RECORDED_SAMPLES]
    image = tgt.footprint(source_dir, board, build_root)
    lean = tgt.footprint(source_dir, board, build_root, NO_MATH_ERRNO)
    symbols = tgt.object_symbols(build.objects, board)
    return {
        "instructions_per_step": float(np.mean(normal)),
        "instructions_per_step_max": float(np.max(normal)),
        "instructions_per_step_faults_max": float(np.max(replay.instructions()[RECORDED_SAMPLES:])),
        "flash_bytes": image["flash_bytes"], "ram_bytes": image["ram_bytes"],
        "flash_bytes_no_math_errno": lean["flash_bytes"],
        "ram_bytes_no_math_errno": lean["ram_bytes"],
        "controller_bytes": image["controller_bytes"],
        "stack_bytes": replay.stack_bytes,
        "stack_bytes_bound": worst_stack(build.objects.values(), "hydrosmc_step")["bytes"],
        "bit_identical": len(differing) == 0, "differing_steps": int(len(differing)),
        "first_differing_step": int(differing[0]) if len(differing) else None,
        "risky_flags_bit_identical": len(risky_differing) == 0,
        "steps": int(len(replay.records)),
        "plc_objects": {
            "text": sum(s["text"] for s in symbols.values()),
            "data": sum(s["data"] for s in symbols.values()),
            "bss": sum(s["bss"] for s in symbols.values()),
            "writable_symbols": sorted(w for s in symbols.values() for w in s["writable"]),
            "undefined": sorted({u for s in symbols.values() for u in s["undefined"]
                                 if not u.startswith("hydrosmc_")})},
        "fused_multiply_add": tgt.fused_operations(build.objects, board),
        "flags": [*board.cpu_flags, "(generated-file flags of cbuild.compiler.unit_flags)"],
    }


def measure_target(build_root: Path = DEFAULT_BUILD,
                   configurations=CONFIGURATIONS) -> dict:
    """The ``target`` section of out/bench.json (see the module docstring)."""
    build_root = Path(build_root)
    work = build_root / "runs"
    work.mkdir(parents=True, exist_ok=True)
    precisions = sorted({p for _, p in configurations})
    inputs = {p: tgt.write_inputs(work / recorded_inputs_name(p), *record_inputs(precision=p))
              for p in precisions}
    hosts = {p: tgt.run_replay(tgt.build_replay(default_out_dir(p), None, build_root), inputs[p],
                               work) for p in precisions}
    result: dict = {"command": COMMAND, "toolchain": _versions(), "inputs": {
        "experiment": EXPERIMENT, "variant": VARIANT, "normal_samples": RECORDED_SAMPLES,
        "fault_samples": FAULT_SAMPLES, "icount_shift": tgt.ICOUNT_SHIFT}}
    for board_name, precision in configurations:
        LOG.info("target %s %s", board_name, precision)
        entry = measure_configuration(tgt.BOARDS[board_name], precision, inputs[precision],
                                      hosts[precision], build_root, work)
        result.setdefault(board_name, {})[precision] = entry
    return result


def render_table(target: dict) -> str:
    """The printed summary of a ``target`` section."""
    header = ("board / precision", "insns/step", "flash B", "RAM B", "stack B", "bit-identical",
              "risky flags")
    lines = [" | ".join(header), " | ".join("---" for _ in header)]
    for board_name, precision in CONFIGURATIONS:
        entry = target.get(board_name, {}).get(precision)
        if entry is None:
            continue
        lines.append(" | ".join([
            f"{board_name} {precision}", f"{entry['instructions_per_step']:.0f}",
            f"{entry['flash_bytes']} ({entry['flash_bytes_no_math_errno']})",
            f"{entry['ram_bytes']} ({entry['ram_bytes_no_math_errno']})",
            f"{entry['stack_bytes']} (bound {entry['stack_bytes_bound']})",
            "yes" if entry["bit_identical"] else f"NO ({entry['differing_steps']} steps)",
            "same" if entry["risky_flags_bit_identical"] else "DIFFER"]))
    lines.append("(flash/RAM in parentheses: with -fno-math-errno; stack: painted below the "
                 "loop, bound from gcc's call graph without libm)")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """``python -m reports.bench.target``: measure and merge into out/bench.json."""
    parser = argparse.ArgumentParser(prog="python -m reports.bench.target",
                                     description=main.__doc__)
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    parser.add_argument("--build-dir", type=Path, default=DEFAULT_BUILD)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    if tgt.missing_tools():
        LOG.error("make target needs the ARM toolchain and qemu: %s", tgt.install_hint())
        return 1
    target = measure_target(args.build_dir)
    out = Path(args.out)
    result = json.loads(out.read_text(encoding="utf-8")) if out.is_file() else {}
    result["target"] = target
    write_result(result, out)
    print(render_table(target))
    LOG.info("written: %s (target)", out)
    bad = [f"{b} {p}" for b, p in CONFIGURATIONS
           if not (target[b][p]["bit_identical"] and target[b][p]["risky_flags_bit_identical"])]
    if bad:
        LOG.error("results differ from the host on %s", ", ".join(bad))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
