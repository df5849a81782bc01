"""The shipped fault campaign on a second machine: examples/mobile_boom.

The same scenario files as tests/test_fault_campaign.py (their values are SI
or scaled to the machine), on the mobile boom's machine folder (written by
``hydrosmc machine new``, its own generated C, truth plant and experiments):
every scenario of the campaign is run and checked against the fault
campaign's acceptance, the slow pressure drifts included (the long
chamber-sum balance, docs/safety.md).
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
        assert m["first_flag_s"] is not None and not m["false_alarm"], name
        if SOFT_LIMIT_TAG not in m["tags"]:
            assert m["deviation_at_flag_m"] <= DEVIATION_LIMIT, (name, m)
        assert m["travel_while_faulty_m"] <= TRAVEL_LIMIT, (name, m)
        assert m["safe_after_flag"], name
    result = acceptance(list(boom_campaign.values()))
    assert not any(v for v in result.values() if isinstance(v, list)), result


@pytest.mark.slow   # shares the boom's campaign
def test_the_slow_pressure_drifts_are_flagged_by_the_chamber_sum_balance(boom_campaign):
    """The loop absorbs a slow pressure drift into its load estimate, so only
    the long chamber-sum balance sees it (both chamber bits: the sum cannot
    tell which), with the piston at its healthy twin."""
    for name in ("p_A-drift", "p_B-drift"):
        m = boom_campaign[name].metrics
        assert m["first_flags"] == ["MASS_BALANCE_A", "MASS_BALANCE_B"], (name, m)
        assert m["deviation_at_flag_m"] <= DEVIATION_LIMIT and not m["end_stop_contact"]
