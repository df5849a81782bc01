"""A fault scenario as data: the TOML file ``hydrosmc sim faults --scenario`` runs.

::

    name = "x_p wire break"          # what the scenario is called in tables
    experiment = "sine-squared"      # the base experiment (of the experiments file)
    duration_s = 4.0                 # optional: a shorter run than the experiment's
    description = "..."              # optional: one sentence for the docs
    seed = 1                         # optional: seed of the faults' own noise (default 1)

    [[fault]]                        # none at all: the healthy run
    target = "x_p"                   # x_p | p_A | p_B | spool | cycle | reference
    kind = "constant"                # see KINDS
    start_s = 2.0
    duration_s = 1.0                 # optional: to the end of the run
    value = 0.0                      # SI (see below); "hold" for constant/stuck: the value at
                                     # start_s; nan (constant): a reading that is not a number
    scale = "full_scale"             # optional: value is a multiple of a machine quantity (SCALES)
    period_s = 0.02                  # square only: one period, half of it offset

Values are SI: m (x_p, reference), Pa (p_A, p_B), the normalized opening
(spool), plant samples per controller call (cycle skip); per second for
``drift``, an RMS for ``noise``. With ``scale`` the value is a multiple of a
quantity of the machine simulated (:data:`SCALES`), so one scenario means the
same on every machine: ``value = 0, scale = "full_scale"`` is the
transducer's 0 V (a wire break), ``value = 1`` its full scale (a short to
the supply), ``value = 0.5, scale = "supply"`` half the supply pressure.

What each kind does to its target is :mod:`sim.fault_injection`'s; every
problem of a file is one :class:`ScenarioError` naming the file and the key.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from design.parameters import ParameterError, Params, read_toml

TARGETS = ("x_p", "p_A", "p_B", "spool", "cycle", "reference")
#: kind -> targets it applies to.
KINDS = {
    "constant": ("x_p", "p_A", "p_B", "spool", "reference"),
    "offset": ("x_p", "p_A", "p_B", "spool", "reference"),
    "drift": ("x_p", "p_A", "p_B", "spool", "reference"),
    "freeze": ("x_p", "p_A", "p_B", "spool", "cycle", "reference"),
    "noise": ("x_p", "p_A", "p_B", "spool", "reference"),
    "jump": ("x_p", "p_A", "p_B", "spool", "cycle", "reference"),
    "square": ("x_p", "p_A", "p_B", "spool", "reference"),
    "stuck": ("spool",),
    "skip": ("cycle",),
}
#: Kinds that need no value (freeze holds what the target had at start_s).
NO_VALUE = ("freeze",)
#: Kinds whose value may be "hold": the target's own value at start_s.
HOLD_ALLOWED = ("constant", "stuck")
SCALES = ("stroke", "full_scale", "supply", "pressure_range", "max_speed")
#: A one-sample fault (jump without duration): this many samples.
SPIKE_SAMPLES = 1


class ScenarioError(ParameterError):
    """A scenario file that cannot be used (one line naming the file and the key)."""


@dataclass(frozen=True)
class Fault:
    """One ``[[fault]]`` of a scenario, as written (``value`` resolved by :func:`si_value`)."""

    target: str
    kind: str
    start_s: float
    duration_s: float | None     #: None: to the end of the run
    value: float | str | None    #: a number, "hold", or None (freeze)
    scale: str | None
    period_s: float | None


@dataclass(frozen=True)
class Scenario:
    """A scenario file: the base experiment and its faults (none: the healthy run)."""

    name: str
    experiment: str
    faults: tuple[Fault, ...] = ()
    duration_s: float | None = None
    description: str = ""
    seed: int = 1
    source: str = "<memory>"
    tags: tuple[str, ...] = field(default=())

    @property
    def fault_start_s(self) -> float | None:
        """The first fault's start [s] (None for the healthy run)."""
        return min((f.start_s for f in self.faults), default=None)

    @property
    def fault_class(self) -> str:
        """The first fault's target, or ``healthy``: what tables group scenarios by."""
        if not self.faults:
            return "healthy"
        return min(self.faults, key=lambda f: f.start_s).target

    def healthy(self) -> "Scenario":
        """The healthy twin: the same experiment, seeds and length, no fault."""
        return Scenario(name=f"{self.name} (healthy twin)", experiment=self.experiment,
                        duration_s=self.duration_s, seed=self.seed, source=self.source)


def _number(table: dict, key: str, where: str, low: float | None = None,
            positive: bool = False) -> float:
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"{where}: {key} must be a number, got {value!r:.40}")
    number = float(value)
    if not math.isfinite(number):
        raise ScenarioError(f"{where}: {key} must be finite, got {value!r}")
    if low is not None and number < low:
        raise ScenarioError(f"{where}: {key} must be at least {low}, got {number!r}")
    if positive and number <= 0.0:
        raise ScenarioError(f"{where}: {key} must be positive, got {number!r}")
    return number


def _text(table: dict, key: str, where: str, choices=None) -> str:
    value = table[key]
    if not isinstance(value, str):
        raise ScenarioError(f"{where}: {key} must be a string, got {value!r:.40}")
    if choices is not None and value not in choices:
        raise ScenarioError(f"{where}: {key} = {value!r} is not one of {', '.join(choices)}")
    return value


def fault_from_table(table: dict, where: str) -> Fault:
    """One ``[[fault]]`` table, checked (see the module docstring)."""
    if not isinstance(table, dict):
        raise ScenarioError(f"{where}: must be a [[fault]] table")
    allowed = {"target", "kind", "start_s", "duration_s", "value", "scale", "period_s"}
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise ScenarioError(f"{where}: unknown key {unknown[0]} "
                            f"(known: {', '.join(sorted(allowed))})")
    for key in ("target", "kind", "start_s"):
        if key not in table:
            raise ScenarioError(f"{where}: {key} missing")
    target = _text(table, "target", where, TARGETS)
    kind = _text(table, "kind", where, tuple(KINDS))
    if target not in KINDS[kind]:
        raise ScenarioError(f"{where}: kind {kind!r} does not apply to target {target!r} (it "
                            f"applies to {', '.join(KINDS[kind])})")
    start = _number(table, "start_s", where, low=0.0)
    duration = (_number(table, "duration_s", where, positive=True) if "duration_s" in table
                else None)
    value: float | str | None = None
    if kind in NO_VALUE:
        if "value" in table:
            raise ScenarioError(f"{where}: {kind} takes no value (it holds the value at start_s)")
    elif "value" not in table:
        raise ScenarioError(f"{where}: value missing")
    elif isinstance(table["value"], str):
        if table["value"] != "hold" or kind not in HOLD_ALLOWED:
            raise ScenarioError(f"{where}: value must be a number"
                                + (" or \"hold\"" if kind in HOLD_ALLOWED else "")
                                + f", got {table['value']!r:.40}")
        value = "hold"
    else:
        raw = table["value"]
        if isinstance(raw, bool) or not isinstance(raw, (int, float)):
            raise ScenarioError(f"{where}: value must be a number, got {raw!r:.40}")
        value = float(raw)
        if math.isinf(value) or (math.isnan(value) and kind != "constant"):
            raise ScenarioError(f"{where}: value must be finite (nan only for a constant: a "
                                f"reading or reference that is not a number), got {raw!r}")
        if math.isnan(value) and target in ("spool", "cycle"):
            raise ScenarioError(f"{where}: a {target} value cannot be nan")
        if kind == "noise" and not value >= 0.0:
            raise ScenarioError(f"{where}: a noise RMS must not be negative, got {value!r}")
        if kind == "skip" and (value != int(value) or value < 2):
            raise ScenarioError(f"{where}: skip takes an integer of at least 2 plant samples "
                                f"per controller call, got {value!r}")
    scale = _text(table, "scale", where, SCALES) if "scale" in table else None
    if scale is not None and not isinstance(value, float):
        raise ScenarioError(f"{where}: scale needs a numeric value")
    if kind == "square":
        if "period_s" not in table:
            raise ScenarioError(f"{where}: square needs period_s")
        period = _number(table, "period_s", where, positive=True)
    elif "period_s" in table:
        raise ScenarioError(f"{where}: period_s is for kind square only")
    else:
        period = None
    return Fault(target=target, kind=kind, start_s=start, duration_s=duration, value=value,
                 scale=scale, period_s=period)


def scenario_from_dict(data: dict, source: str = "<memory>") -> Scenario:
    """A scenario from a parsed file (see the module docstring)."""
    allowed = {"name", "experiment", "duration_s", "description", "seed", "fault", "tags"}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ScenarioError(f"{source}: unknown key {unknown[0]} (known: "
                            f"{', '.join(sorted(allowed))})")
    for key in ("name", "experiment"):
        if key not in data:
            raise ScenarioError(f"{source}: {key} missing")
    faults = data.get("fault", [])
    if not isinstance(faults, list):
        raise ScenarioError(f"{source}: fault must be an array of [[fault]] tables")
    seed = data.get("seed", 1)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2 ** 63:
        raise ScenarioError(f"{source}: seed must be a non-negative integer, got {seed!r:.40}")
    tags = data.get("tags", [])
    if not isinstance(tags, list) or not all(isinstance(t, str) for t in tags):
        raise ScenarioError(f"{source}: tags must be a list of strings")
    return Scenario(
        name=_text(data, "name", source), experiment=_text(data, "experiment", source),
        faults=tuple(fault_from_table(t, f"{source}: fault[{i}]") for i, t in enumerate(faults)),
        duration_s=(_number(data, "duration_s", source, positive=True) if "duration_s" in data
                    else None),
        description=_text(data, "description", source) if "description" in data else "",
        seed=seed, source=source, tags=tuple(tags))


def load_scenario(path: str | Path) -> Scenario:
    """Read and check the scenario file at ``path`` (:class:`ScenarioError` if it is bad)."""
    path = Path(path)
    return scenario_from_dict(read_toml(path), source=str(path))


def scale_value(scale: str | None, target: str, params: Params) -> float:
    """The SI quantity ``scale`` stands for on the machine of ``params`` (1.0 for None).

    ``full_scale`` is the transducer's measuring span (the offset of its 0 V is
    added by :func:`si_value` for ``constant``); for the reference and the
    spool it is the stroke and the full opening.
    """
    if scale is None:
        return 1.0
    low, high = params.position_sensor_span
    spans = {"x_p": high - low, "reference": params.stroke, "p_A": params.pressure_sensor_max,
             "p_B": params.pressure_sensor_max, "spool": 1.0, "cycle": 1.0}
    drop = params.supply_pressure - params.tank_pressure
    max_speed = params.flow_coefficient * math.sqrt(drop) / (params.area_ratio * params.piston_area)
    return {"stroke": params.stroke, "full_scale": spans[target],
            "supply": params.supply_pressure, "pressure_range": params.pressure_sensor_max,
            "max_speed": max_speed}[scale]


def si_value(fault: Fault, params: Params) -> float:
    """``fault.value`` in SI on the machine of ``params`` (a number; not for "hold"/freeze).

    A ``constant`` in ``full_scale`` units is a point of the transducer's
    output range: 0 its 0 V, 1 its full scale (so for x_p the value at 0 V is
    ``-overtravel``).
    """
    if not isinstance(fault.value, float):
        raise ValueError(f"{fault.kind} of {fault.target} has no numeric value")
    value = fault.value * scale_value(fault.scale, fault.target, params)
    if fault.scale == "full_scale" and fault.kind == "constant" and fault.target == "x_p":
        value += params.position_sensor_span[0]
    return value
