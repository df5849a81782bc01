"""Re-entrancy of the generated controller: two controllers interleaved at every instruction.

tests/support/interleave.c steps controller A with the x86 trap flag set;
at every instruction of A's hydrosmc_step a forked copy of the process runs
a whole step of controller B inside A's step (as an interrupt or a higher
priority task would) and checks that both results equal the runs apart, bit
for bit. With static work memory shared by the two (the wrapper before
the re-entrant rewrite) most interleavings corrupt both. x86-64 Linux only (the trap flag
and the signal context are machine specific).
"""
from __future__ import annotations

import platform
import subprocess
import sys
from pathlib import Path

import pytest

from cbuild import target as tgt
from cbuild.binding import plc_sources
from cbuild.compiler import Unit, build_once, compile_units, link_executable, unit_flags
from codegen.project import default_out_dir
from reports.bench.target import RECORDED_SAMPLES, record_inputs
from support.codegen import PRECISIONS

pytestmark = [pytest.mark.slow, pytest.mark.skipif(
    not (sys.platform == "linux" and platform.machine() == "x86_64"),
    reason="the interleaving test single-steps with the x86-64 trap flag (Linux only)")]

SOURCE = "interleave.c"
#: A at standstill with B moving; A moving with B recovering from a NaN
#: reading (B runs 700 samples on); A recovering with B at standstill.
SAMPLES = (400, RECORDED_SAMPLES + 12 - 700, RECORDED_SAMPLES + 12)


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    """Each precision's own closed-loop recording (the model checks hold on it)."""
    folder = tmp_path_factory.mktemp("interleave")
    return {p: tgt.write_inputs(folder / f"inputs_{p}.bin", *record_inputs(precision=p))
            for p in PRECISIONS}


def build_interleave(precision: str, root) -> str:
    source_dir = default_out_dir(precision)
    program = Path(__file__).parent / "support" / SOURCE

    def populate(scratch):
        units = [Unit(s, unit_flags(s, precision), (source_dir,)) for s in plc_sources(source_dir)]
        units.append(Unit(program, ("-std=gnu99", "-O2", "-Wall", "-Wextra", "-Werror"),
                          (source_dir,)))
        link_executable(compile_units(units, scratch, position_independent=False),
                        scratch / "interleave")

    return str(build_once(root / f"interleave-{precision}", populate) / "interleave")


@pytest.mark.parametrize("precision", PRECISIONS)
def test_a_step_of_another_controller_inside_every_instruction_changes_nothing(
        precision, inputs, tmp_path):
    """At every instruction of A's step (several hundred points per sample,
    three samples: standstill, motion, fault recovery), B's step run inside
    it leaves A's and B's outputs and memory bit-identical to the runs apart."""
    program = build_interleave(precision, tmp_path)
    done = subprocess.run([program, str(inputs[precision]), *map(str, SAMPLES)],
                          capture_output=True,
                          text=True, timeout=600, check=False)
    report = done.stdout + done.stderr
    assert done.returncode == 0, report
    lines = [line for line in done.stdout.splitlines() if line.startswith("sample")]
    assert len(lines) == len(SAMPLES), report
    for line in lines:
        points = int(line.split(", ")[1].split()[0])
        assert points > 200, line                   # really every instruction of a step
        assert " 0 differing, 0 lost" in line, line
