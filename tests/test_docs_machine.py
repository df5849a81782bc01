"""docs/your-machine.md says what the code does: its key table is design.datasheet.KEYS,
its derived-numbers table is what the example datasheets give."""
from __future__ import annotations

import math
from pathlib import Path

import pytest

from design.datasheet import KEYS, read_datasheet
from design.derived import machine_numbers
from design.machine_gains import design_gains
from design.machine_params import params_from_datasheet

ROOT = Path(__file__).resolve().parent.parent
PAGE = (ROOT / "docs" / "your-machine.md").read_text(encoding="utf-8")


def test_key_table_is_the_datasheet_schema():
    for key in KEYS:
        default = "required" if key.default is None else repr(key.default)
        row = (f"| `{key.section}` | `{key.key}` | {key.unit} | {default} | "
               f"{key.low:g} .. {key.high:g} | {key.text} |")
        assert row in PAGE, row
    sections = {key.section for key in KEYS}
    rows = [line for line in PAGE.splitlines()
            if line.startswith("| `") and line[3:].split("`")[0] in sections]
    assert len(rows) == len(KEYS)                 # no row for a key that does not exist


@pytest.mark.parametrize("folder", ["paper_bench", "servo_press", "mobile_boom",
                                    "excavator_boom"])
def test_example_row_is_what_the_datasheet_gives(folder):
    ds = read_datasheet(ROOT / "examples" / folder / "datasheet.toml")
    params = params_from_datasheet(ds)
    n = machine_numbers(params)
    gains = design_gains(params, 2 * math.pi * ds["valve.bandwidth_hz"])
    row = next(line for line in PAGE.splitlines() if line.startswith(f"| {ds.name} ("))
    cells = [c.strip() for c in row.split("|")[2:-1]]
    push, pull = (float(v) for v in cells[0].split("/"))
    out, back = (float(v) for v in cells[1].split("/"))
    low, high = (float(v) for v in cells[2].split(".."))
    # the table shows 3-4 significant digits: 0.5 % covers the rounding
    for shown, value in ((push, n.push_force / 1e3), (pull, n.pull_force / 1e3),
                         (out, n.extend_speed), (back, n.retract_speed),
                         (low, n.natural_frequency_min / (2 * math.pi)),
                         (high, n.natural_frequency_max / (2 * math.pi)),
                         (float(cells[5]), gains.force_gain),
                         (float(cells[6]), gains.position_gain),
                         (float(cells[7]), gains.velocity_gain),
                         (float(cells[8]), gains.lipschitz)):
        assert shown == pytest.approx(value, rel=5e-3), (folder, shown, value)
