"""``make fuzz``: the generated C under ASan + UBSan, fuzzed through ctypes with hypothesis.

Each precision runs ``sanitized_driver.py`` in its own Python process:
a shared library built with ``-fsanitize=address,undefined`` needs the ASan
runtime loaded before anything else, which for a ctypes-loaded library means
``LD_PRELOAD`` of gcc's ``libasan.so`` (and ``libstdc++.so``, else ASan's
``__cxa_throw`` interceptor finds no real function when a C++ extension
module throws). ``UBSAN_OPTIONS=halt_on_error=1`` and
``-fno-sanitize-recover=all`` turn every report into a non-zero exit.
Leak detection is off: Python's own allocations at exit are not ours.

The libraries are checked (the staleness check renders the project with
CasADi, which cannot run under ASan) and built here, in the unsanitized
test process, with the compiler units in parallel; then both precisions'
drivers run at the same time, one process per core, each writing to its own
files (no pipe can fill up and stall a process).

``FUZZ_QUICK=1`` runs 1 000 examples per property and precision (under
2 minutes on 2 cores, builds included), the default 15 000.
"""
from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from cbuild.binding import CC

HERE = Path(__file__).resolve().parent
DRIVER = HERE / "sanitized_driver.py"
EXAMPLES = 1_000 if os.environ.get("FUZZ_QUICK") else 15_000
#: Status bits the sequences must reach, so the fuzz demonstrably exercises
#: every input guard, the model checks (jump, both mass balances), the cycle
#: counter (a fault and a bridged missed cycle), the soft limits, the
#: recovery, the parameter and the memory checks. (STATE_LIMITED and
#: FORCE_LIMIT need sustained physical inputs and are pinned by
#: tests/test_safety.py; EVALUATION and NUMERIC must never occur.)
MUST_REACH = ("SATURATED", "NOT_INITIALIZED", "REFERENCE", "MEMORY", "SENSOR_NOT_FINITE",
              "POSITION_RANGE", "PRESSURE_A_RANGE", "PRESSURE_B_RANGE", "POSITION_JUMP",
              "MASS_BALANCE_A", "MASS_BALANCE_B", "RECOVERING", "PARAMS_REJECTED",
              "PARAMS_INVALID", "TIMING", "CYCLE_BRIDGED")
MUST_NOT_REACH = ("EVALUATION", "NUMERIC")


def sanitizer_env() -> dict:
    """Environment of a Python process that loads an ASan/UBSan-built library."""
    runtime = [subprocess.run([CC, f"-print-file-name={name}"], capture_output=True, text=True,
                              check=True).stdout.strip() for name in ("libasan.so", "libstdc++.so")]
    for path in runtime:
        if not Path(path).is_file():
            pytest.skip(f"{CC} has no {path}")
    return {**os.environ, "LD_PRELOAD": " ".join(runtime),
            "ASAN_OPTIONS": "detect_leaks=0:abort_on_error=0",
            "UBSAN_OPTIONS": "halt_on_error=1:print_stacktrace=1"}


PRECISIONS = ("double", "float")


@dataclass
class DriverRun:
    """What one sanitized driver process left: exit status, stdout, stderr."""

    returncode: int
    stdout: str
    stderr: str


@pytest.fixture(scope="module")
def driver_runs(tmp_path_factory) -> dict[str, DriverRun]:
    """Both precisions fuzzed at once, each in its own sanitized process."""
    from sanitized_driver import build_sanitized
    env = sanitizer_env()
    for precision in PRECISIONS:        # freshness check and build, not under ASan
        build_sanitized(precision)
    folder = tmp_path_factory.mktemp("fuzz")
    started = {}
    for precision in PRECISIONS:
        out, err = (open(folder / f"{precision}.{kind}", "w", encoding="utf-8")
                    for kind in ("out", "err"))
        started[precision] = (subprocess.Popen(
            [sys.executable, str(DRIVER), precision, str(EXAMPLES)], stdout=out, stderr=err,
            text=True, env=env), out, err)
    runs = {}
    for precision, (process, out, err) in started.items():
        returncode = process.wait()
        out.close()
        err.close()
        runs[precision] = DriverRun(returncode, (folder / f"{precision}.out").read_text(),
                                    (folder / f"{precision}.err").read_text())
    return runs


@pytest.mark.parametrize("precision", PRECISIONS)
def test_fuzzed_wrapper_holds_every_property_without_sanitizer_reports(driver_runs, precision):
    result = driver_runs[precision]
    report = result.stderr[-6000:]
    assert "runtime error" not in result.stderr, report          # UBSan
    assert "AddressSanitizer" not in result.stderr, report       # ASan
    assert result.returncode == 0, report
    assert result.stdout.count("every property held") == 3, result.stdout
    reached = next(line for line in result.stdout.splitlines() if "bits reached" in line).split()
    for name in MUST_REACH:
        assert name in reached, (name, reached)
    for name in MUST_NOT_REACH:
        assert name not in reached, (name, reached)


CANARY = r"""
#include <stdlib.h>
int canary_overflow(int n) { int x = 2147483600; return x + n; }          /* UB for n > 47 */
int canary_heap(int i) {
  int *a = malloc(4 * sizeof(int)); int v; a[i] = 1; v = a[0]; free(a); return v;
}
"""


@pytest.mark.parametrize("call, report", [("canary_overflow(100)", "runtime error"),
                                          ("canary_heap(4)", "heap-buffer-overflow")])
def test_the_sanitizer_setup_reports_a_planted_bug(tmp_path, call, report):
    """The same flags and environment do catch undefined behaviour and an
    out-of-bounds write in a ctypes-loaded library (so a clean fuzz run means
    something)."""
    from sanitized_driver import SANITIZER_FLAGS
    source = tmp_path / "canary.c"
    source.write_text(CANARY)
    library = tmp_path / "libcanary.so"
    subprocess.run([CC, "-shared", "-fPIC", *SANITIZER_FLAGS, str(source), "-o", str(library)],
                   check=True)
    script = (f"import ctypes; lib = ctypes.CDLL({str(library)!r}); "
              f"print(lib.{call})")
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                            env=sanitizer_env(), check=False)
    assert result.returncode != 0
    assert report in result.stderr, result.stderr[-3000:]
