"""The PLC units on a Cortex-M4F (float) and a Cortex-M7 (double) under qemu.

What ``make target`` measures (reports/bench/target.py), asserted: no
writable data in any PLC object, the float build calls only correctly
rounded float functions, the replay of the recorded sequence (experiment 2
plus injected faults) is bit-identical to the host build on every board and
precision and with the riskiest common flags, and a step costs at most 1000
instructions on the M4F. Skipped, naming the Debian packages, when the ARM
toolchain or qemu is missing (`.ci/run` installs them).
"""
from __future__ import annotations

import json
import shutil
import subprocess

import pytest

from cbuild import target as tgt
from codegen.plcshape import FP_PRAGMA
from codegen.project import default_out_dir
from codegen.safety import RECOVERY_SAMPLES, STATUS_BITS
from reports.bench import target as bench_target
from support.codegen import PRECISIONS

pytestmark = [pytest.mark.slow, pytest.mark.skipif(bool(tgt.missing_tools()), reason=(
    "needs the ARM toolchain and qemu: " + tgt.install_hint()
    if tgt.missing_tools() else ""))]

#: What the float build may leave to the C library: IEEE 754 rounds these correctly.
CORRECTLY_ROUNDED_FLOAT = {"sqrtf", "fabsf", "fminf", "fmaxf", "copysignf"}
M4F_INSTRUCTION_BUDGET = 1000      # per hydrosmc_step, the embedded budget (docs/codegen.md)


@pytest.fixture(scope="module")
def build_root(tmp_path_factory):
    return tmp_path_factory.mktemp("target")


@pytest.fixture(scope="module")
def measured(build_root):
    """The ``target`` section ``make target`` writes, measured once."""
    return bench_target.measure_target(build_root)


@pytest.fixture(scope="module")
def inputs(build_root, measured):
    """The recorded inputs of each precision (each from its own closed loop)."""
    return {p: build_root / "runs" / bench_target.recorded_inputs_name(p) for p in PRECISIONS}


@pytest.fixture(scope="module")
def hosts(build_root, inputs):
    return {p: tgt.run_replay(tgt.build_replay(default_out_dir(p), None, build_root), inputs[p],
                              build_root / "runs") for p in PRECISIONS}


@pytest.mark.parametrize("board, precision", bench_target.CONFIGURATIONS[:2])
def test_plc_objects_have_no_writable_data(board, precision, build_root):
    """nm lists no b/B/d/D symbol and size shows data = bss = 0 in every PLC
    object: no static storage, so the units are re-entrant by construction."""
    build = tgt.build_replay(default_out_dir(precision), tgt.BOARDS[board], build_root)
    for name, entry in tgt.object_symbols(build.objects, build.board).items():
        assert entry["writable"] == [], name
        assert (entry["data"], entry["bss"]) == (0, 0), name
        assert entry["text"] > 0, name


def test_float_build_calls_only_correctly_rounded_float_functions(measured):
    """The M4F float objects need no powf, no double helper (__aeabi_d*), no
    double function: only correctly rounded float functions (sqrtf)."""
    undefined = set(measured["cortex-m4f"]["float"]["plc_objects"]["undefined"])
    assert undefined and undefined <= CORRECTLY_ROUNDED_FLOAT, undefined
    assert not any(name.startswith("__aeabi_d") for name in undefined)


@pytest.mark.parametrize("board, precision", bench_target.CONFIGURATIONS)
def test_target_replay_is_bit_identical_to_the_host(board, precision, measured):
    """Every output, status word and bit of controller memory of all 2300
    steps (2000 of experiment 2, 300 with injected faults) equal on qemu
    and on x86, also built with -std=gnu11 -ffp-contract=fast -fno-math-errno
    -O3; no fused multiply-add in the objects."""
    entry = measured[board][precision]
    assert entry["steps"] == bench_target.RECORDED_SAMPLES + bench_target.FAULT_SAMPLES
    assert entry["bit_identical"], entry["first_differing_step"]
    assert entry["risky_flags_bit_identical"]
    assert entry["fused_multiply_add"] == 0


def test_the_replay_exercises_the_guards(hosts):
    """The fault segment reaches the fault paths (so their bit-identity is
    tested too): error codes and several distinct fault bits."""
    records = hosts["float"].records
    faults = records[bench_target.RECORDED_SAMPLES:]
    # after the start-up hold (RECOVERING for the recovery samples) every normal sample is OK
    assert (records["code"][RECOVERY_SAMPLES:bench_target.RECORDED_SAMPLES] == 0).all()
    assert (faults["code"] != 0).sum() > 20
    bits = 0
    for status in faults["status"]:
        bits |= int(status)
    # the sensor and model fault bits 8..15 (the wrapper's layout: MASS_BALANCE_B is
    # 15), RECOVERING (14) aside: >= 4 kinds
    sensor_faults = 0xFF00 & ~(1 << STATUS_BITS["RECOVERING"][0])
    assert bin(bits & sensor_faults).count("1") >= 4


def test_m4f_float_step_within_the_instruction_budget(measured):
    """At most 1000 instructions per hydrosmc_step on the M4F (mean over the
    normal samples; the maximum within 10 % of it: straight-line code)."""
    entry = measured["cortex-m4f"]["float"]
    assert 300 < entry["instructions_per_step"] <= M4F_INSTRUCTION_BUDGET
    assert entry["instructions_per_step_max"] <= 1.1 * entry["instructions_per_step"]


def test_m4f_float_footprint_and_stack(measured):
    """RAM per controller without errno: the controller object alone (under
    256 B); the measured stack never exceeds gcc's bound by more than libm's
    frame (sqrtf's NaN path, 64 B) and stays under 1 KiB."""
    entry = measured["cortex-m4f"]["float"]
    assert entry["ram_bytes_no_math_errno"] <= entry["controller_bytes"] <= 256
    assert entry["ram_bytes"] >= entry["ram_bytes_no_math_errno"]
    assert entry["stack_bytes"] <= entry["stack_bytes_bound"] + 64 <= 1024 + 64


@pytest.mark.parametrize("flags", [("-O0",), ("-Os",), ("-std=gnu11", "-O1")])
def test_m4f_results_do_not_depend_on_the_optimization_level(flags, build_root, inputs, hosts):
    """The same bits at -O0, -Os and in GNU mode at -O1."""
    build = tgt.build_replay(default_out_dir("float"), tgt.BOARDS["cortex-m4f"], build_root,
                             flags)
    replay = tgt.run_replay(build, inputs["float"], build_root / "runs")
    assert len(tgt.differing_steps(hosts["float"].records, replay.records)) == 0


def test_without_the_pragma_the_risky_flags_change_the_results(build_root, inputs, hosts):
    """Control: the same float units with the floating-point pragma removed,
    built with -std=gnu11 -ffp-contract=fast, get fused multiply-adds and
    other results; so it is the pragma that keeps them identical."""
    folder = build_root / "no_pragma"
    shutil.copytree(default_out_dir("float"), folder)
    for path in folder.glob("*.c"):
        text = path.read_text(encoding="utf-8")
        assert FP_PRAGMA in text
        path.write_text(text.replace(FP_PRAGMA, ""), encoding="utf-8")
    build = tgt.build_replay(folder, tgt.BOARDS["cortex-m4f"], build_root,
                             bench_target.RISKY_FLAGS)
    assert tgt.fused_operations(build.objects, build.board) > 0
    replay = tgt.run_replay(build, inputs["float"], build_root / "runs")
    assert len(tgt.differing_steps(hosts["float"].records, replay.records)) > 0


def test_make_target_writes_the_bench_sections(build_root, tmp_path):
    """`make target` merges target.cortex-m4f.float and target.cortex-m7.double
    (and the other precisions) into out/bench.json, keeping its other keys."""
    out = tmp_path / "bench.json"
    out.write_text(json.dumps({"controller_step_ns": {"double": 1.0}}))
    assert bench_target.main(["--out", str(out), "--build-dir", str(build_root)]) == 0
    result = json.loads(out.read_text())
    assert result["controller_step_ns"] == {"double": 1.0}
    for board, precision in bench_target.CONFIGURATIONS:
        entry = result["target"][board][precision]
        for key in ("instructions_per_step", "flash_bytes", "ram_bytes", "stack_bytes"):
            assert entry[key] > 0, (board, precision, key)
        assert entry["bit_identical"] is True


def test_a_failing_replay_fails_the_qemu_run(build_root, tmp_path):
    """A replay that cannot run (here: no input file) ends qemu with its
    non-zero exit status: run_replay can never take a failed run for a
    finished one."""
    build = tgt.build_replay(default_out_dir("float"), tgt.BOARDS["cortex-m4f"], build_root)
    done = subprocess.run([tgt.QEMU, "-M", "mps2-an386", "-nographic", "-monitor", "none",
                           "-serial", "none", "-semihosting-config",
                           "enable=on,target=native,arg=replay,arg=missing.bin,arg=out.bin",
                           "-kernel", str(build.executable)], cwd=tmp_path, capture_output=True,
                          text=True, timeout=60, check=False)
    assert done.returncode != 0
