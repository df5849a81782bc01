"""The machine description, the speed goals, the notes on what bounds a result, the table.

Nothing here measures; it turns the numbers of :mod:`reports.bench.run` into the
``goals`` and ``notes`` of ``out/bench.json`` and into the printed table.
"""
from __future__ import annotations

import collections
import os
import platform
import subprocess
import sys

import casadi as ca

from codegen.manifest import CASADI_VERSION

from .schemes import scheme_rows

#: Speed goals of the benchmark (docs/benchmarks.md).
STEP_GOAL_NS = 1000.0            #: controller step at most 1 us
REALTIME_GOAL = 500.0            #: experiment 1 at least 500x faster than real time
PYTHON_CONTROL_GOAL = 50.0       #: at least 50x faster than python-control

_OP_NAMES = {getattr(ca, n): n[3:].lower() for n in dir(ca) if n.startswith("OP_")}
_NOT_ARITHMETIC = {"input", "output", "const", "parameter"}


def operation_count(function: ca.Function) -> dict:
    """SX operations of ``function``: total, arithmetic, and by kind (its lower bound)."""
    kinds = collections.Counter(_OP_NAMES.get(function.instruction_id(k), "other")
                                for k in range(function.n_instructions()))
    arithmetic = sum(v for k, v in kinds.items() if k not in _NOT_ARITHMETIC)
    return {"n_instructions": int(function.n_instructions()), "arithmetic": int(arithmetic),
            "by_kind": dict(kinds.most_common())}


def _cpuinfo() -> dict:
    info = {}
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as stream:
            for line in stream:
                key, _, value = line.partition(":")
                key = key.strip()
                if key in ("model name", "cpu MHz", "cache size") and key not in info:
                    info[key] = value.strip()
    except OSError:
        pass
    return info


def _first_line(command: list[str]) -> str:
    try:
        result = subprocess.run(command, capture_output=True, text=True, check=False)
    except FileNotFoundError:
        return "not found"
    text = result.stdout or result.stderr
    return text.splitlines()[0] if text else ""


def machine(cc: str) -> dict:
    """What the numbers were measured on."""
    import control
    import numpy
    cpu = _cpuinfo()
    return {
        "nproc": os.cpu_count(),
        "usable_cpus": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "cpu_model": cpu.get("model name", platform.processor()),
        "cpu_mhz": cpu.get("cpu MHz"), "cache": cpu.get("cache size"),
        "compiler": _first_line([cc, "--version"]),
        "valgrind": _first_line(["valgrind", "--version"]),
        "kernel": platform.release(), "python": sys.version.split()[0],
        "casadi": CASADI_VERSION, "control": control.__version__, "numpy": numpy.__version__,
        "load_average_start": list(os.getloadavg()),
        "openblas_env": {k: v for k, v in os.environ.items() if k.startswith("OPENBLAS_")},
    }


def goals_and_notes(result: dict) -> tuple[dict, list[str]]:
    """Goal verdicts and the notes explaining each miss from the profile numbers."""
    notes = []
    if result["quick"]:
        notes.append("BENCH_QUICK: reduced counts and durations; these numbers only show "
                     "that the benchmark runs, they are not measurements.")
    step_ns = result["controller_step_ns"]["double"]
    ops = result["controller_step_operations"]
    instructions = (result["controller_step_instructions"] or {}).get("double")
    goals = {"controller_step_le_1us": step_ns <= STEP_GOAL_NS,
             "realtime_factor_ge_500": result["closed_loop_realtime_factor"] >= REALTIME_GOAL,
             "python_control_ratio_ge_50": result["python_control_ratio"] >= PYTHON_CONTROL_GOAL}
    if instructions is None:
        notes.append("valgrind is not installed: instruction counts are missing "
                     "(apt-get install valgrind).")
    kinds = ops["by_kind"]
    slow = ", ".join(f"{kinds[k]} {k}" for k in ("div", "sqrt", "constpow", "pow", "exp", "tanh")
                     if kinds.get(k))
    notes.append(
        f"controller step: {step_ns:.0f} ns (double) against its operation count, "
        f"{ops['arithmetic']} arithmetic SX operations ({slow}) of {ops['n_instructions']} "
        f"CasADi instructions"
        + (f", {instructions:.0f} x86 instructions per call (callgrind)" if instructions else "")
        + f"; {step_ns / ops['arithmetic']:.2f} ns per operation.")
    loop = result["closed_loop"]
    profile = result["closed_loop_instructions_per_sample"]
    if not goals["realtime_factor_ge_500"]:
        per_sample_ns = loop["wall_seconds_median"] / loop["samples"] * 1e9
        budget_ns = loop["sample_time"] / REALTIME_GOAL * 1e9
        text = (f"realtime factor {result['closed_loop_realtime_factor']:.0f} < "
                f"{REALTIME_GOAL:.0f}: {per_sample_ns:.0f} ns per sample against a budget of "
                f"{budget_ns:.0f} ns.")
        if profile:
            total = profile["total"]
            libm = sum(profile["libm"].values())
            top = ", ".join(f"{k} {v / total:.0%}" for k, v in list(profile["libm"].items())[:4])
            ns_per_instruction = per_sample_ns / total
            budget_instructions = budget_ns / ns_per_instruction
            text += (f" Profile (callgrind, {profile['samples']} samples): "
                     f"{total:.0f} instructions per sample, of which the truth plant step "
                     f"{profile['truth_plant_step'] / total:.1%} "
                     f"({loop['substeps']} RK4 substeps = "
                     f"{4 * loop['substeps']} right-hand sides per sample), the controller step "
                     f"{profile['controller_step'] / total:.1%}, the sensors "
                     f"{profile['truth_sensors'] / total:.1%}; libm calls inside the plant "
                     f"{libm / total:.0%} ({top}). At the measured {ns_per_instruction:.2f} ns "
                     f"per instruction the budget is ~{budget_instructions:.0f} "
                     f"instructions per sample: the truth plant alone is "
                     f"{profile['truth_plant_step'] / budget_instructions:.1f}x over "
                     f"it, and without any libm call its own arithmetic "
                     f"({profile['truth_plant_step'] - libm:.0f} instructions) would still be "
                     f"{(profile['truth_plant_step'] - libm) / budget_instructions:.1f}x. "
                     f"The bound is the truth plant's integration (substeps x right-hand side "
                     f"with its transcendental calls), not the controller or the loop.")
        else:
            text += " valgrind is not installed: no instruction profile."
        notes.append(text)
    pc = result["python_control"]
    if not goals["python_control_ratio_ge_50"]:
        text = (f"python-control ratio {result['python_control_ratio']:.0f} < "
                f"{PYTHON_CONTROL_GOAL:.0f}: python-control takes {pc['per_sample_us']:.0f} us "
                f"per sample; it calls the user functions "
                + ", ".join(f"{k} {v:.1f}x" for k, v in pc["calls_per_sample"].items())
                + f" per sample (interconnect re-solves the block outputs for every update), "
                f"~{pc['function_us_per_sample']:.0f} us of them in the CasADi functions "
                f"(plant step {result['casadi_calls_us']['truth_plant_step']:.0f} us, "
                f"controller {result['casadi_calls_us']['controller_step']:.0f} us per call), "
                f"the rest in python-control. Our side of the ratio is bounded by the truth "
                f"plant (note above): at the 500x goal the ratio would be "
                f"{pc['per_sample_us'] * 1e-6 / (loop['sample_time'] / REALTIME_GOAL):.0f}.")
        notes.append(text)
    combined = result["python_control_combined"]
    notes.append(
        f"python_control_ratio is the documented block-diagram build (two discrete nlsys + "
        f"interconnect). Written as one combined nlsys (sensors, controller and plant in one "
        f"update function, output = state) python-control takes {combined['per_sample_us']:.0f} "
        f"us per sample, ratio {result['python_control_combined_ratio']:.0f}x; the plain numpy "
        f"loop {result['numpy_loop']['per_sample_us']:.0f} us, ratio "
        f"{result['numpy_loop_ratio']:.0f}x. Those two are bounded by the CasADi calls "
        f"themselves (plant step {result['casadi_calls_us']['truth_plant_step']:.0f} us, "
        f"sensors {result['casadi_calls_us']['truth_sensors']:.0f} us, controller "
        f"{result['casadi_calls_us']['controller_step']:.0f} us per call from Python).")
    if pc.get("scaled"):
        notes.append(f"python-control and the numpy loop ran {pc['simulated_seconds']:g} s of "
                     f"experiment 1 (not {loop['simulated_seconds']:g} s) and were compared per "
                     f"simulated second; their cost per sample is constant (a fixed "
                     f"instruction list every sample), so the ratio does not depend on the cut.")
    return goals, notes


def _fmt(value, unit="", digits=3) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, float):
        return f"{value:.{digits}g}{unit}"
    return f"{value}{unit}"


def _target_rows(target: dict | None) -> list[tuple[str, str, str]]:
    """Rows of the ``target`` section (``make target``), if it was measured."""
    if not target or "cortex-m4f" not in target or "cortex-m7" not in target:
        return []
    m4f, m7 = target["cortex-m4f"]["float"], target["cortex-m7"]["double"]
    return [("hydrosmc_step instructions Cortex-M4F float / M7 double (make target)",
             f"{m4f['instructions_per_step']:.0f} / {m7['instructions_per_step']:.0f}",
             f"<= 1000 on M4F: {'met' if m4f['instructions_per_step'] <= 1000 else 'MISSED'}"),
            ("bit-identical to x86: M4F float / M7 double",
             f"{'yes' if m4f['bit_identical'] else 'NO'} / "
             f"{'yes' if m7['bit_identical'] else 'NO'}", "")]


def table_rows(result: dict) -> list[tuple[str, str, str]]:
    """(quantity, value, goal) rows of the printed and documented table."""
    ns, ins = result["controller_step_ns"], result["controller_step_instructions"] or {}
    text, stack = result["controller_step_text_bytes"], result["controller_step_max_stack_bytes"]
    plc, plc_ins = result["plc_step_ns"], result.get("plc_step_instructions") or {}
    calls = result["ctypes_call_ns"]
    pc, npl = result["python_control"], result["numpy_loop"]
    goals = result["goals"]

    def verdict(name):
        return "met" if goals[name] else "MISSED"

    return [
        ("controller_step_ns double (C harness, median)", _fmt(ns["double"], " ns"),
         f"<= 1000 ns: {verdict('controller_step_le_1us')}"),
        ("controller_step_ns float", _fmt(ns["float"], " ns"), ""),
        ("hydrosmc_step (PLC wrapper) double / float",
         f"{_fmt(plc['double'], ' ns')} / {_fmt(plc['float'], ' ns')}", ""),
        ("controller_step_instructions double / float (callgrind)",
         f"{_fmt(ins.get('double'), '', 4)} / {_fmt(ins.get('float'), '', 4)}", ""),
        ("hydrosmc_step instructions double / float (callgrind)",
         f"{_fmt(plc_ins.get('double'), '', 4)} / {_fmt(plc_ins.get('float'), '', 4)}", ""),
        *_target_rows(result.get("target")),
        ("SX operations of controller_step (arithmetic)",
         _fmt(result["controller_step_operations"]["arithmetic"]), "lower bound"),
        (".text bytes controller_step.o double / float",
         f"{text['double']['object']} / {text['float']['object']}", ""),
        ("max stack hydrosmc_step double / float",
         f"{stack['double']['plc_step']} B / {stack['float']['plc_step']} B", ""),
        ("controller step via ctypes (CFunction / bare)",
         f"{_fmt(calls['ctypes_cfunction'] / 1e3, ' us')} / "
         f"{_fmt(calls['ctypes_bare'] / 1e3, ' us')}",
         ""),
        ("controller step via casadi.Function",
         _fmt(result["casadi_function_call_ns"] / 1e3, " us"),
         ""),
        (f"closed_loop_realtime_factor (exp. 1, {result['closed_loop']['simulated_seconds']:g} s)",
         _fmt(result["closed_loop_realtime_factor"], "x"),
         f">= 500x: {verdict('realtime_factor_ge_500')}"),
        ("closed loop wall time (C, median)",
         _fmt(result["closed_loop"]["wall_seconds_median"] * 1e3, " ms"), "<= 20 ms"),
        *scheme_rows(result.get("truth_schemes")),
        ("python_control_ratio", _fmt(result["python_control_ratio"], "x"),
         f">= 50x: {verdict('python_control_ratio_ge_50')}"),
        ("python-control per sample", _fmt(pc["per_sample_us"], " us"), ""),
        ("python_control_combined_ratio (one nlsys, reference)",
         _fmt(result["python_control_combined_ratio"], "x"), ""),
        ("numpy_loop_ratio", _fmt(result["numpy_loop_ratio"], "x"), ""),
        ("numpy loop per sample", _fmt(npl["per_sample_us"], " us"), ""),
        ("codegen_seconds (hydrosmc codegen, double)", _fmt(result["codegen_seconds"], " s"), ""),
    ]


def render_table(result: dict) -> str:
    """The table as aligned plain text (what ``hydrosmc bench`` prints)."""
    rows = [("quantity", "value", "goal"), *table_rows(result)]
    widths = [max(len(r[i]) for r in rows) for i in range(3)]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)).rstrip()
             for row in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def render_markdown(result: dict) -> str:
    """The table as Markdown (for docs/benchmarks.md)."""
    lines = ["| quantity | value | goal |", "|---|---|---|"]
    lines += [f"| {q} | {v} | {g} |" for q, v, g in table_rows(result)]
    return "\n".join(lines)
