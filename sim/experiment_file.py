"""Experiments as data: the TOML file that defines each run.

One table per experiment, named by the experiment (``hydrosmc sim NAME``)::

    [sine-squared]
    description = "..."        # what the run does (hydrosmc sim NAME --help)
    title = "..."              # figure and report title
    kind = "load"              # "load" (three controller variants) or "friction-id"
    friction = "identified"    # load runs: "identified" (the file's friction-id run
                               # first), "nominal" (the parameter file's), "none"
    duration = 6.0             # [s]
    start_position = 0.10      # [m], piston at rest at t = 0
    evaluation_start = 1.0     # [s], metrics from here on

    [sine-squared.reference]   # x_d(t) with analytic derivatives
    type = "sine-squared"      # from, to [m], start_time, move_duration [s]
    #      "sines"             # offset [m], amplitudes [m], frequencies_hz, start_time, fade [s]
    #      "identification"    # design.friction_id.IDENTIFICATION_SINES x amplitude_scale
    #                          # about center [m], start_time, fade [s]
    #      "steps"             # initial, positions [m], times [s], rise_time [s] (0: pure steps)
    #      "csv"               # file (relative to this file; columns t [s], x [m])

    [sine-squared.load]        # load force [N]; absent: no load
    type = "sine"              # mean, amplitude [N], frequency_hz, phase [rad],
                               # start_time, fade [s]

Keys are SI unless the key names a unit (``frequency_hz``). The paper's three
experiments are :data:`PAPER_EXPERIMENTS` (shipped with the package);
a machine folder has its own (``sim.machine.machine_experiments``).
Every problem is one :class:`ExperimentFileError` naming the file, the
experiment and the key.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from design.friction_id import IDENTIFICATION_SINES
from design.parameters import ParameterError, read_toml

from .references import LoadProfile, SampledTrajectory, SineSquared, Steps, SumOfSines

PAPER_EXPERIMENTS = Path(__file__).with_name("paper_experiments.toml")
KINDS = ("load", "friction-id")
FRICTION_PHASES = ("identified", "nominal", "none")


class ExperimentFileError(ParameterError):
    """An experiments file that cannot be used (one line naming file, experiment and key)."""


@dataclass(frozen=True)
class ExperimentSpec:
    """One experiment: what the cylinder tracks, under which load, for how long.

    Attributes
    ----------
    name, title : str
    duration : float
        Simulated time [s].
    start_position : float
        Piston position at rest at t = 0 [m].
    reference : callable
        t -> (x_d, dx_d, ddx_d) arrays (analytic derivatives).
    load : LoadProfile
        Load cylinder's force reference [N].
    evaluation_start : float
        Metrics are taken from here on [s] (load faded in, observer converged).
    kind : str
        ``"load"`` or ``"friction-id"``.
    friction : str
        Friction compensation of a load run: ``"identified"``, ``"nominal"``, ``"none"``.
    description : str
        What the run does, in a sentence or two (``hydrosmc sim NAME --help``).
    """

    name: str
    title: str
    duration: float
    start_position: float
    reference: Callable
    load: LoadProfile
    evaluation_start: float
    kind: str = "load"
    friction: str = "identified"
    description: str = ""


def _where(source, name, key=None) -> str:
    return f"{source}: [{name}]" + (f" {key}" if key else "")


def _number(table: dict, key: str, where: str, default=None, low=None) -> float:
    if key not in table:
        if default is None:
            raise ExperimentFileError(f"{where}: {key} missing")
        return float(default)
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ExperimentFileError(f"{where}: {key} must be a finite number, got {value!r:.40}")
    if low is not None and value < low:
        raise ExperimentFileError(f"{where}: {key} must be at least {low}, got {value!r}")
    return float(value)


def _numbers(table: dict, key: str, where: str) -> tuple:
    value = table.get(key)
    if not isinstance(value, list) or not value:
        raise ExperimentFileError(f"{where}: {key} must be a non-empty list of numbers")
    return tuple(_number({key: v}, key, where) for v in value)


def _text(table: dict, key: str, where: str, default=None, choices=None) -> str:
    value = table.get(key, default)
    if not isinstance(value, str):
        raise ExperimentFileError(f"{where}: {key} must be a string" +
                                  (" (missing)" if value is None else f", got {value!r:.40}"))
    if choices is not None and value not in choices:
        raise ExperimentFileError(f"{where}: {key} = {value!r} is not one of "
                                  f"{', '.join(choices)}")
    return value


def _check_keys(table: dict, allowed: set, where: str) -> None:
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise ExperimentFileError(f"{where}: unknown key {unknown[0]} (known: "
                                  f"{', '.join(sorted(allowed))})")


def read_csv_trajectory(path: Path, where: str) -> SampledTrajectory:
    """A trajectory from a CSV file with a header and columns ``t`` [s] and ``x`` [m]."""
    try:
        with open(path, newline="", encoding="utf-8") as stream:
            rows = list(csv.DictReader(stream))
    except (OSError, UnicodeDecodeError) as exc:
        raise ExperimentFileError(f"{where}: cannot read {path} ({exc})") from exc
    try:
        times = tuple(float(row["t"]) for row in rows)
        positions = tuple(float(row["x"]) for row in rows)
    except (KeyError, TypeError, ValueError) as exc:
        raise ExperimentFileError(f"{where}: {path} needs numeric columns t [s] and x [m] "
                                  f"under a header line ({exc})") from exc
    if len(times) < 2 or np.any(np.diff(times) <= 0) or not np.all(np.isfinite(times + positions)):
        raise ExperimentFileError(f"{where}: {path} needs at least two rows with finite values "
                                  f"and increasing t")
    return SampledTrajectory(times, positions)


def _reference(table: dict, where: str, base: Path):
    kind = _text(table, "type", where)
    keys = {"sine-squared": {"from", "to", "start_time", "move_duration"},
            "sines": {"offset", "amplitudes", "frequencies_hz", "start_time", "fade"},
            "identification": {"center", "amplitude_scale", "start_time", "fade"},
            "steps": {"initial", "positions", "times", "rise_time"},
            "csv": {"file"}}
    if kind not in keys:
        raise ExperimentFileError(f"{where}: type = {kind!r} is not one of {', '.join(keys)}")
    _check_keys(table, keys[kind] | {"type"}, where)
    if kind == "sine-squared":
        return SineSquared(_number(table, "from", where), _number(table, "to", where),
                           start_time=_number(table, "start_time", where, low=0.0),
                           move_duration=_number(table, "move_duration", where, low=1e-9))
    if kind == "sines":
        amplitudes = _numbers(table, "amplitudes", where)
        frequencies = _numbers(table, "frequencies_hz", where)
        if len(amplitudes) != len(frequencies):
            raise ExperimentFileError(f"{where}: amplitudes and frequencies_hz differ in length")
        return SumOfSines(_number(table, "offset", where), amplitudes, frequencies,
                          start_time=_number(table, "start_time", where, 0.0, low=0.0),
                          fade=_number(table, "fade", where, 0.0, low=0.0))
    if kind == "identification":
        scale = _number(table, "amplitude_scale", where, 1.0, low=0.0)
        amplitudes, frequencies = zip(*IDENTIFICATION_SINES, strict=True)
        return SumOfSines(_number(table, "center", where), tuple(scale * a for a in amplitudes),
                          frequencies, start_time=_number(table, "start_time", where, 0.0, low=0.0),
                          fade=_number(table, "fade", where, 0.0, low=0.0))
    if kind == "steps":
        times, positions = _numbers(table, "times", where), _numbers(table, "positions", where)
        if len(times) != len(positions) or np.any(np.diff(times) <= 0):
            raise ExperimentFileError(f"{where}: times must increase and match positions")
        return Steps(_number(table, "initial", where), times, positions,
                     rise_time=_number(table, "rise_time", where, 0.0, low=0.0))
    return read_csv_trajectory(base / _text(table, "file", where), where)


def _load(table: dict | None, where: str) -> LoadProfile:
    if table is None:
        return LoadProfile()
    if not isinstance(table, dict):
        raise ExperimentFileError(f"{where}: must be a table")
    kind = _text(table, "type", where, choices=("sine", "none"))
    if kind == "none":
        _check_keys(table, {"type"}, where)
        return LoadProfile()
    _check_keys(table, {"type", "mean", "amplitude", "frequency_hz", "phase", "start_time",
                        "fade"}, where)
    return LoadProfile(mean=_number(table, "mean", where, 0.0),
                       amplitude=_number(table, "amplitude", where, 0.0),
                       frequency_hz=_number(table, "frequency_hz", where, 0.0, low=0.0),
                       phase=_number(table, "phase", where, 0.0),
                       start_time=_number(table, "start_time", where, 0.0, low=0.0),
                       fade=_number(table, "fade", where, 0.5, low=0.0))


def experiment_from_table(name: str, table: dict, source: str, base: Path) -> ExperimentSpec:
    """One experiment of a file (see the module docstring)."""
    where = _where(source, name)
    if not isinstance(table, dict):
        raise ExperimentFileError(f"{where}: must be a table")
    _check_keys(table, {"description", "title", "kind", "friction", "duration", "start_position",
                        "evaluation_start", "reference", "load"}, where)
    kind = _text(table, "kind", where, "load", KINDS)
    duration = _number(table, "duration", where, low=1e-9)
    evaluation_start = _number(table, "evaluation_start", where, 0.0, low=0.0)
    if evaluation_start >= duration:
        raise ExperimentFileError(f"{where}: evaluation_start {evaluation_start} s is not "
                                  f"before the end of the run ({duration} s)")
    reference = table.get("reference")
    if not isinstance(reference, dict):
        raise ExperimentFileError(f"{where}: needs a [{name}.reference] table")
    return ExperimentSpec(
        name=name, title=_text(table, "title", where, name), duration=duration,
        start_position=_number(table, "start_position", where),
        reference=_reference(reference, _where(source, f"{name}.reference"), base),
        load=_load(table.get("load"), _where(source, f"{name}.load")),
        evaluation_start=evaluation_start, kind=kind,
        friction=_text(table, "friction", where, "identified", FRICTION_PHASES),
        description=_text(table, "description", where, ""))


def load_experiments(path: str | Path = PAPER_EXPERIMENTS) -> dict[str, ExperimentSpec]:
    """Every experiment of the file at ``path``, by name, in file order.

    Raises
    ------
    ExperimentFileError
        On a bad table, key or value; also if a load run asks for identified
        friction and the file has no friction-id experiment.
    """
    path = Path(path)
    data = read_toml(path)
    if not data:
        raise ExperimentFileError(f"{path}: no experiments")
    specs = {name: experiment_from_table(name, table, str(path), path.parent)
             for name, table in data.items()}
    identified = [s.name for s in specs.values() if s.kind == "load" and s.friction == "identified"]
    if identified and not any(s.kind == "friction-id" for s in specs.values()):
        raise ExperimentFileError(f"{_where(path, identified[0], 'friction')}: 'identified' needs "
                                  f"a friction-id experiment in the same file")
    return specs


def identification_of(specs: dict[str, ExperimentSpec]) -> ExperimentSpec | None:
    """The file's friction-id experiment (the first, if several), or None."""
    return next((s for s in specs.values() if s.kind == "friction-id"), None)


def check_fits(spec: ExperimentSpec, stroke: float, sample_time: float = 1e-3) -> None:
    """Refuse an experiment whose start or reference leaves ``[0, stroke]`` [m].

    The reference is sampled every ``sample_time`` [s]. Raises
    :class:`ExperimentFileError` naming the experiment, its range and the stroke.
    """
    time = np.arange(int(round(spec.duration / sample_time))) * sample_time
    x_d = np.asarray(spec.reference(time)[0], dtype=float)
    low, high = min(float(np.min(x_d)), spec.start_position), max(float(np.max(x_d)),
                                                                  spec.start_position)
    if low < 0.0 or high > stroke:
        raise ExperimentFileError(
            f"experiment {spec.name}: start and reference span {low:.4g} .. {high:.4g} m, "
            f"outside the stroke 0 .. {stroke:.4g} m of this machine")
