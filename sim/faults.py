"""The fault campaign: scenario files run through the PLC wrapper against the truth plant.

A scenario (:mod:`sim.fault_scenario`) names a base experiment and its
faults; :func:`run_scenario` runs it and its healthy twin (the same
experiment, seeds and length, no fault) through the generated wrapper
``hydrosmc_step`` in the campaign's loop (:mod:`sim.fault_loop`) and scores
it (:func:`scenario_metrics`, the JSON of ``hydrosmc sim faults --json``).
The shipped campaign is :data:`CAMPAIGN_DIR` (``sim/fault_scenarios/*.toml``).

The base experiment comes from the setup's machine: a machine folder's
experiments file when the setup has one, else the paper's
(:func:`base_experiment`), so the same scenario files run on any machine;
their values are SI or scaled to the machine (``scale``).
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from codegen.safety import REACTIONS, STATUS_BITS
from design.controller import VARIANT_MODES

from .controllers import WrapperController
from .experiments import experiment_spec, loop_inputs
from .fault_injection import Injector, fault_window
from .fault_loop import FaultLog, run_fault_loop
from .fault_plant import build_fault_plant
from .fault_scenario import Scenario, load_scenario

LOG = logging.getLogger(__name__)

#: The shipped campaign: one scenario per file.
CAMPAIGN_DIR = Path(__file__).with_name("fault_scenarios")
#: Bits that count as a flag: every fault and warning (not the info bits).
FLAG_MASK = sum(1 << bit for bit, kind, _ in STATUS_BITS.values() if kind in ("fault", "warning"))
FAULT_MASK = sum(1 << bit for bit, kind, _ in STATUS_BITS.values() if kind == "fault")
SHUTOFF_MASK = sum(1 << STATUS_BITS[n][0] for n, (reaction, _) in REACTIONS.items()
                   if reaction == "shut_off")
#: The status history of the JSON keeps at most this many changes.
HISTORY_LIMIT = 40


def campaign_files(folder: Path = CAMPAIGN_DIR) -> list[Path]:
    """The scenario files of a campaign folder, sorted by name."""
    return sorted(Path(folder).glob("*.toml"))


def base_experiment(setup, name: str):
    """Experiment ``name`` of the setup's machine (its experiments file), else the paper's."""
    folder = getattr(setup, "machine_folder", None)
    if folder is not None:
        from .experiment_file import load_experiments  # a machine's experiments as data
        specs = load_experiments(folder.experiments)
        if name not in specs:
            raise KeyError(f"{folder.experiments} has no experiment {name!r}")
        return specs[name]
    return experiment_spec(name, setup.params.stroke)


def bit_names(status: int) -> list[str]:
    """Names of the status bits set in ``status``."""
    return [name for name, (bit, _, _) in STATUS_BITS.items() if status & (1 << bit)]


@dataclass
class ScenarioRun:
    """A scenario, its run and its healthy twin's, and the scores."""

    scenario: Scenario
    log: FaultLog
    healthy: FaultLog
    metrics: dict


def simulate(scenario: Scenario, setup, library, plant=None) -> FaultLog:
    """One run of ``scenario`` through the wrapper of ``library`` (see the module docstring)."""
    spec = base_experiment(setup, scenario.experiment)
    if scenario.duration_s is not None:
        spec = replace(spec, duration=scenario.duration_s)
    gains = np.asarray(setup.gains, dtype=float)
    inputs = loop_inputs(setup, spec, gains, VARIANT_MODES["proposed"])
    plant = build_fault_plant(setup.truth) if plant is None else plant
    controller = WrapperController(library, gains, spec.start_position)
    return run_fault_loop(plant, setup.truth, controller, inputs, Injector(scenario, setup.params))


def startup_end(log: FaultLog) -> int:
    """First sample after the wrapper's start-up recovery (its first fault-free call)."""
    calm = np.nonzero(log.called & ((log.status & FAULT_MASK) == 0))[0]
    return int(calm[0]) if len(calm) else len(log.time)


def status_history(log: FaultLog, start: int) -> list:
    """``[t_s, [bit names]]`` at every change of the flag bits from sample ``start`` on."""
    history, last = [], None
    for k in np.nonzero(log.called)[0]:
        if k < start:
            continue
        flags = int(log.status[k]) & FLAG_MASK
        if flags != last:
            history.append([round(float(log.time[k]), 6), bit_names(flags)])
            last = flags
            if len(history) >= HISTORY_LIMIT:
                break
    return history


def safe_after(log: FaultLog, first: int) -> bool:
    """From sample ``first`` on, every call with a fault bit sent u = 0, and every
    call with a fault that drops the enable sent enable = 0."""
    calls = log.called & (np.arange(len(log.time)) >= first)
    faulted = calls & ((log.status & FAULT_MASK) != 0)
    shut = calls & ((log.status & SHUTOFF_MASK) != 0)
    return bool(np.all(log.u[faulted] == 0.0) and np.all(log.enable[shut] == 0))


#: How the reactions and recoveries of codegen.safety.REACTIONS read in a table.
REACTION_TEXT = {"shut_off": "u = 0, enable = 0", "hold": "u = 0", "bridge": "bridged"}
RECOVERY_TEXT = {"init": "latched until hydrosmc_init", "samples": "recovers by itself",
                 "reference": "until a reference at the piston", "next": "next sample",
                 "set_params": "until a valid parameter set"}


def first_flag_names(status: int) -> list[str]:
    """The flag bits of ``status``; RECOVERING only if it is alone (with a fault
    that restarts the observer it says nothing more)."""
    names = bit_names(status & FLAG_MASK)
    return [n for n in names if n != "RECOVERING"] if len(names) > 1 else names


def reaction_of(names: list[str]) -> str:
    """What the wrapper does for flags ``names``, e.g.
    "u = 0, enable = 0; latched until hydrosmc_init"."""
    words = []
    for name in names:
        if name in REACTIONS:
            reaction, recovery = REACTIONS[name]
            text = f"{REACTION_TEXT[reaction]}; {RECOVERY_TEXT[recovery]}"
            if text not in words:
                words.append(text)
    return " / ".join(words) or "none"


def scenario_metrics(scenario: Scenario, log: FaultLog, healthy: FaultLog, stroke: float) -> dict:
    """The JSON of one scenario (the fields the fault campaign reports, SI units).

    Flags are the fault and warning bits after the wrapper's start-up recovery
    (its first fault-free call). ``deviation_at_flag_m``: largest |x_p - x_p
    of the healthy twin| from the fault's start to the first flag (to the end
    if never flagged); ``travel_after_flag_m``: largest |x_p(t) - x_p(t_flag)|
    after the first flag; ``travel_while_faulty_m`` the same until the last
    fault ends (for a fault that clears, what comes after is control again);
    ``safe_after_flag``: :func:`safe_after`; ``false_alarm``: a flag before
    the fault's start (or at all in a healthy run).
    """
    start = startup_end(log)
    flagged = np.nonzero(log.called & ((log.status & FLAG_MASK) != 0)
                         & (np.arange(len(log.time)) >= start))[0]
    first = int(flagged[0]) if len(flagged) else None
    fault_start = scenario.fault_start_s
    k0 = int(round(fault_start / float(log.time[1] - log.time[0]))) if fault_start is not None \
        else None
    deviation = np.abs(log.position - healthy.position)
    end = len(log.time) if first is None else first + 1
    contact = (log.position < 0.0) | (log.position > stroke)
    tau = float(log.time[1] - log.time[0])
    ends = [fault_window(f, tau)[1] for f in scenario.faults]
    fault_end = None if not ends else int(min(max(ends), len(log.time)))
    after = slice(k0, None) if k0 is not None else slice(0, 0)
    metrics = {
        "scenario": scenario.name,
        "experiment": scenario.experiment,
        "fault_class": scenario.fault_class,
        "fault_start_s": fault_start,
        "first_flag_s": None if first is None else float(log.time[first]),
        "first_flags": [] if first is None else first_flag_names(int(log.status[first])),
        "detection_time_s": (None if first is None or fault_start is None
                             else float(log.time[first]) - fault_start),
        "false_alarm": first is not None and (fault_start is None or log.time[first] < fault_start
                                              - 1e-9),
        "deviation_at_flag_m": (float(np.max(deviation[k0:end])) if k0 is not None and end > k0
                                else 0.0),
        "travel_after_flag_m": (None if first is None else
                                float(np.max(np.abs(log.position[first:] - log.position[first])))),
        "travel_while_faulty_m": (None if first is None or fault_end is None else float(np.max(
            np.abs(log.position[first:max(first + 1, fault_end)] - log.position[first])))),
        "max_error_after_fault_m": (float(np.max(np.abs(
            log.position[after] - log.reference_nominal[after, 0]))) if k0 is not None else None),
        "end_stop_contact": bool(np.any(contact)),
        "max_contact_speed_m_s": float(np.max(np.abs(log.velocity[contact]), initial=0.0)),
        "safe_after_flag": None if first is None else safe_after(log, first),
        "reaction": reaction_of(first_flag_names(int(log.status[first]))) if first is not None
        else None,
        "tags": list(scenario.tags),
        "healthy_twin_flags": int(np.count_nonzero(
            healthy.called & ((healthy.status & FLAG_MASK) != 0)
            & (np.arange(len(healthy.time)) >= startup_end(healthy)))),
        "status_history": status_history(log, start),
    }
    return metrics


class TwinCache:
    """Healthy twins by (experiment, duration, seed): one run serves every scenario."""

    def __init__(self):
        self.logs: dict = {}

    def get(self, scenario: Scenario, setup, library, plant) -> FaultLog:
        key = (scenario.experiment, scenario.duration_s, scenario.seed)
        if key not in self.logs:
            self.logs[key] = simulate(scenario.healthy(), setup, library, plant)
        return self.logs[key]


def run_scenario(scenario: Scenario | str | Path, setup, library, plant=None,
                 twins: TwinCache | None = None) -> ScenarioRun:
    """Run a scenario (a :class:`Scenario` or its file) and its healthy twin; score it."""
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    plant = build_fault_plant(setup.truth) if plant is None else plant
    twins = TwinCache() if twins is None else twins
    healthy = twins.get(scenario, setup, library, plant)
    log = simulate(scenario, setup, library, plant) if scenario.faults else healthy
    LOG.info("fault scenario %s (%s)", scenario.name, scenario.source)
    return ScenarioRun(scenario, log, healthy,
                       scenario_metrics(scenario, log, healthy, setup.params.stroke))


def run_campaign(files, setup, library) -> list[ScenarioRun]:
    """Every scenario of ``files`` on one setup and library, healthy twins shared."""
    plant = build_fault_plant(setup.truth)
    twins = TwinCache()
    return [run_scenario(path, setup, library, plant, twins) for path in files]
