"""The truth plant's integration schemes side by side (``make bench``).

For each scheme of :data:`sim.plant.integration.SCHEMES` the same closed
loop (experiment 1, the default law, the bench's loop length) is built in C
and measured: x86 instructions per sample of the truth plant's sample
function (``hydrosmc_truth_sample``) and of the whole loop, under callgrind
over the *whole* run (the first 500 samples are the standstill before the
move, where the two-regime scheme runs RK4 only and stick-slide its stick
steps), against :data:`BASELINE_PLANT_INSTRUCTIONS` too, and the C loop's wall
time (median). The accuracy of each scheme against CVODES is a test
(tests/test_truth_plant.py, ``*_agrees_with_cvodes_on_experiment_1``).
"""
from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np

from sim.c_loop import CLoop
from sim.experiments import loop_inputs
from sim.plant import build_truth_plant
from sim.plant.integration import SCHEMES

from . import harness as harness_lib

LOG = logging.getLogger(__name__)

#: The truth plant's instructions per sample the cheaper scheme is held against:
#: 12 RK4 substeps with compiled-in constants (commit c6f2703, docs/benchmarks.md);
#: the goal is at most half of it, at the same accuracy against CVODES.
BASELINE_PLANT_INSTRUCTIONS = 12075


def compare_schemes(setup, spec, modes, controller_dir: Path, build_dir: Path,
                    repeats: int) -> dict:
    """scheme -> {instructions per sample (plant, loop), wall seconds, substeps, ...}."""
    results: dict[str, dict] = {}
    valgrind = harness_lib.valgrind_available()
    reference = None
    built = {}
    for scheme in SCHEMES:
        plant = build_truth_plant(setup.truth.with_overrides(scheme=scheme))
        loop = CLoop.build(plant, controller_dir, build_dir / f"c_loop_{scheme}")
        arrays = loop.prepare(loop_inputs(setup, spec, setup.gains, modes))
        loop.run_arrays(arrays)
        built[scheme] = (plant, loop, arrays)
    # timed in turns, so a load change on this shared machine hits every scheme
    # alike (one after the other, the ratios scattered 0.4-1.1x under load)
    wall_lists: dict[str, list[float]] = {scheme: [] for scheme in SCHEMES}
    for _ in range(repeats):
        for scheme, (_, loop, arrays) in built.items():
            start = time.perf_counter()
            loop.run_arrays(arrays)
            wall_lists[scheme].append(time.perf_counter() - start)
    for scheme, (plant, loop, arrays) in built.items():
        walls = wall_lists[scheme]
        entry: dict = {"substeps": plant.truth.substeps, "samples": arrays.samples,
                       "wall_seconds_median": float(np.median(walls)),
                       "wall_seconds_min": min(walls)}
        if plant.pieces.stick_index is not None:
            entry["stick_substeps"] = plant.pieces.stick_substeps(plant.truth)
        if reference is None:
            reference = arrays.log_x[:, 0].copy()
        entry["max_position_difference_vs_rk4_m"] = float(
            np.abs(arrays.log_x[:, 0] - reference).max())
        if valgrind:
            work = build_dir / "harness_schemes" / scheme
            work.mkdir(parents=True, exist_ok=True)
            harness = harness_lib.build_harness(controller_dir, "double", work, loop.build_info)
            loop_file = harness_lib.write_loop_inputs(work / "loop_inputs.bin", arrays)
            LOG.info("callgrind: the whole %d-sample loop with the %s truth plant",
                     arrays.samples, scheme)
            profile = harness_lib.callgrind_loop(harness, loop_file, arrays.samples, work,
                                                 "hydrosmc_truth_sample",
                                                 "sim_" + plant.sensors.name())
            entry["plant_instructions_per_sample"] = profile["truth_plant_step"]
            entry["loop_instructions_per_sample"] = profile["total"]
        results[scheme] = entry
    base = results[SCHEMES[0]]
    for entry in results.values():
        if "plant_instructions_per_sample" in base and "plant_instructions_per_sample" in entry:
            entry["plant_instructions_vs_rk4"] = (entry["plant_instructions_per_sample"]
                                                  / base["plant_instructions_per_sample"])
            entry["plant_instructions_vs_baseline"] = (entry["plant_instructions_per_sample"]
                                                       / BASELINE_PLANT_INSTRUCTIONS)
        entry["wall_vs_rk4"] = entry["wall_seconds_median"] / base["wall_seconds_median"]
    return results


def scheme_rows(schemes: dict | None) -> list[tuple[str, str, str]]:
    """Rows of the bench table: one per scheme."""
    rows = []
    for name, entry in (schemes or {}).items():
        plant = entry.get("plant_instructions_per_sample")
        value = (f"{plant:.0f} instr./sample (plant), "
                 f"{entry['loop_instructions_per_sample']:.0f} (loop), "
                 f"{entry.get('plant_instructions_vs_rk4', 1.0):.1%} of rk4, "
                 f"{entry['plant_instructions_vs_baseline']:.1%} of "
                 f"{BASELINE_PLANT_INSTRUCTIONS:,}; "
                 if plant is not None else "")
        value += f"{entry['wall_seconds_median'] * 1e3:.1f} ms ({entry['wall_vs_rk4']:.2f}x)"
        goal = (f"<= 50 % of {BASELINE_PLANT_INSTRUCTIONS:,} (12 RK4 substeps, constants)"
                if name != "rk4" else "today's scheme")
        steps = f"{entry['substeps']} RK4 substeps"
        if "stick_substeps" in entry:
            steps += f", {entry['stick_substeps']} while stuck"
        rows.append((f"truth plant {name} ({steps})", value, goal))
    return rows
