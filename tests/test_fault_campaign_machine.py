"""The shipped fault campaign on a second machine: examples/mobile_boom.

The same scenario files as tests/test_fault_campaign.py (their values are SI
or scaled to the machine), on the mobile boom's machine folder (written by
``hydrosmc machine new``, its own generated C, truth plant and experiments):
every scenario of the campaign is run and checked against the fault
campaign's acceptance. The pressure-drift scenarios are the known gap on this machine
(the loop absorbs a slow pressure drift into its load estimate, so the
piston stays with its healthy twin and no balance is violated within the
run): they are asserted unflagged-but-harmless here and listed as open in
docs/safety.md, so a change that starts flagging them fails loudly.
"""
from __future__ import annotations

from pathlib import Path

import pytest

from cbuild.binding import load_library
from design.machine import MachineFolder
from hydrosmc import cli
from reports.fault_report import DEVIATION_LIMIT, SOFT_LIMIT_TAG, TRAVEL_LIMIT, acceptance
from sim.faults import campaign_files, run_campaign
from sim.setup import make_setup

ROOT = Path(__file__).resolve().parents[1]
DATASHEET = ROOT / "examples" / "mobile_boom" / "datasheet.toml"
#: Scenario files whose fault the boom's campaign does not flag (see the module docstring).
KNOWN_UNFLAGGED = ("p_A-drift", "p_B-drift")


@pytest.fixture(scope="module")
def boom_campaign(tmp_path_factory):
    """Every shipped scenario on the mobile boom: metrics by scenario file stem."""
    folder = tmp_path_factory.mktemp("machines") / "boom"
    assert cli.main(["machine", "new", str(DATASHEET), "--out", str(folder)]) == 0
    assert cli.main(["codegen", "--machine", str(folder)]) == 0
    setup = make_setup("symbolic", machine=folder)
    library = load_library(MachineFolder.open(folder).generated_c("double"))
    runs = run_campaign(campaign_files(), setup, library)
    return {Path(run.scenario.source).stem: run for run in runs}


@pytest.mark.slow   # 48 scenarios and their twins on the boom, ~4 min of closed loop
def test_every_fault_on_the_boom_is_flagged_in_time_and_the_piston_held(boom_campaign):
    assert len(boom_campaign) == len(campaign_files())
    for name, run in boom_campaign.items():
        m = run.metrics
        if m["fault_class"] == "healthy":
            assert m["first_flag_s"] is None and not m["end_stop_contact"], name
            continue
        if m["fault_class"] == "reference":
            assert not m["end_stop_contact"], name
        if name in KNOWN_UNFLAGGED:
            continue
        assert m["first_flag_s"] is not None and not m["false_alarm"], name
        if SOFT_LIMIT_TAG not in m["tags"]:
            assert m["deviation_at_flag_m"] <= DEVIATION_LIMIT, (name, m)
        assert m["travel_while_faulty_m"] <= TRAVEL_LIMIT, (name, m)
        assert m["safe_after_flag"], name
    result = acceptance(list(boom_campaign.values()))
    assert sorted(result["not_flagged"]) == sorted(boom_campaign[n].metrics["scenario"]
                                                   for n in KNOWN_UNFLAGGED)
    assert not result["false_alarms"] and not result["unsafe_after_flag"]
    assert not result["reference_end_stop_contact"]


@pytest.mark.slow   # shares the boom's campaign
def test_the_unflagged_pressure_drifts_leave_the_piston_with_its_twin(boom_campaign):
    """The known gap is harmless within the run: the piston never leaves its
    healthy twin by more than the deviation limit and never meets an end stop
    (unflagged, deviation_at_flag_m runs to the end of the run)."""
    for name in KNOWN_UNFLAGGED:
        m = boom_campaign[name].metrics
        assert m["first_flag_s"] is None, name          # flagged now: update docs/safety.md
        assert m["deviation_at_flag_m"] <= DEVIATION_LIMIT and not m["end_stop_contact"]
