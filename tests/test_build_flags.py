"""The controller's results do not depend on the build flags, on the host (x86-64).

The generated sources pin floating-point contraction off themselves
(codegen.plcshape.FP_PRAGMA). Built with the flags a careless project might
use -- GNU C mode, -ffp-contract=fast, -fno-math-errno, -O3, and
-march=haswell, whose FMA instructions are what contraction would use --
the PLC objects contain no fused multiply-add, and on a CPU with FMA the
replay of the recorded sequence gives the same bits as the default build.
(The Cortex-M side of the same property is in tests/test_target.py.)
"""
from __future__ import annotations

import platform
import shutil
from pathlib import Path

import pytest

from cbuild import target as tgt
from codegen.plcshape import FP_PRAGMA
from codegen.project import default_out_dir
from reports.bench.target import RISKY_FLAGS, record_inputs
from support.codegen import PRECISIONS

HASWELL = ("-march=haswell",)

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(platform.machine() != "x86_64",
                                 reason="-march=haswell (FMA) is an x86-64 flag")]


def _cpu_has_fma() -> bool:
    try:
        return " fma " in f" {Path('/proc/cpuinfo').read_text()} ".replace("\n", " ")
    except OSError:
        return False


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    rows, modes = record_inputs()
    return tgt.write_inputs(tmp_path_factory.mktemp("flags") / "inputs.bin", rows, modes)


@pytest.mark.parametrize("precision", PRECISIONS)
def test_risky_flags_leave_no_fused_operation_and_the_same_bits(precision, inputs, tmp_path):
    """No vfmadd/vfmsub in the objects built with the risky flags and
    -march=haswell; on an FMA CPU every bit of the 2300-step replay equal to
    the default build's."""
    source_dir = default_out_dir(precision)
    risky = tgt.build_replay(source_dir, None, tmp_path, (*RISKY_FLAGS, *HASWELL))
    assert tgt.fused_operations(risky.objects, None) == 0
    if not _cpu_has_fma():
        pytest.skip("this CPU has no FMA: the objects were checked, not run")
    plain = tgt.build_replay(source_dir, None, tmp_path)
    reference = tgt.run_replay(plain, inputs, tmp_path / "runs").records
    replay = tgt.run_replay(risky, inputs, tmp_path / "runs").records
    assert len(tgt.differing_steps(reference, replay)) == 0


def test_without_the_pragma_the_compiler_fuses(tmp_path):
    """Control: the same units without the pragma, same flags, get fused
    multiply-adds: the flags are risky, and the pragma is what holds."""
    folder = tmp_path / "no_pragma"
    shutil.copytree(default_out_dir("double"), folder)
    for path in folder.glob("*.c"):
        path.write_text(path.read_text(encoding="utf-8").replace(FP_PRAGMA, ""),
                        encoding="utf-8")
    build = tgt.build_replay(folder, None, tmp_path, (*RISKY_FLAGS, *HASWELL))
    assert tgt.fused_operations(build.objects, None) > 0


def test_a_header_only_change_is_another_replay_build(tmp_path):
    """The replay build's folder is named by a digest of the headers too: a
    changed macro of hydrosmc.h (a bound, a size) must not reuse the build of
    the old one (it once did, and make target measured a stale program)."""
    folder = tmp_path / "src"
    shutil.copytree(default_out_dir("float"), folder)
    before = tgt.build_replay(folder, None, tmp_path / "builds")
    header = folder / "hydrosmc.h"
    header.write_text(header.read_text(encoding="utf-8") + "/* changed */\n", encoding="utf-8")
    after = tgt.build_replay(folder, None, tmp_path / "builds")
    assert after.executable.parent != before.executable.parent
