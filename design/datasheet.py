"""The machine datasheet: what a user reads off data sheets, in their units.

A datasheet is a TOML file whose key names carry their units (``bore_mm``,
``supply_pressure_bar``, ``nominal_flow_l_min``, ``bandwidth_hz``,
``dead_volume_a_ml``, ``moving_mass_kg``); :func:`read_datasheet` checks every
key against :data:`KEYS` (type, sign, range in the key's unit), fills the
optional keys' defaults and converts everything to SI. Units exist only in
the key names: inside the code every value is SI (``Datasheet.si``).

Problems are :class:`Finding`s, one line each naming the key; an ``error``
refuses the datasheet, a ``warning`` is printed. The checks between keys
and of derived numbers (speeds, natural frequencies, forces) are
:mod:`design.plausibility`'s; the conversion to the design's parameter file
is :mod:`design.machine_params`'s. The keys, their defaults and the ranges
are documented in docs/your-machine.md.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from .parameters import BAR, ParameterError, read_toml

ML = 1e-6                     # m^3 per ml
L_PER_MIN = 1e-3 / 60.0       # m^3/s per l/min
MM = 1e-3                     # m per mm
ML_MIN_BAR = ML / 60.0 / BAR  # m^3/(s Pa) per ml/(min bar)


@dataclass(frozen=True)
class Key:
    """One datasheet key.

    Attributes
    ----------
    name : str
        ``section.key``; the key's name ends in its unit.
    unit : str
        That unit, as messages write it.
    scale : float
        Factor from the key's unit to SI.
    default : float, int or None
        Value (in the key's unit) when the key is absent; None = required.
    low, high : float
        Range accepted (in the key's unit, inclusive); outside is an error.
    slips : tuple of (factor, unit)
        Common unit slips: a value that is out of range but ``value * factor``
        is inside gets the hint "in <unit>?" (e.g. a stroke in m where mm is asked).
    integer : bool
        The value must be an integer (ADC bits).
    text : str
        What the key is (docs and messages).
    """

    name: str
    unit: str
    scale: float
    default: float | int | None
    low: float
    high: float
    slips: tuple = ()
    integer: bool = False
    text: str = ""

    @property
    def section(self) -> str:
        return self.name.split(".")[0]

    @property
    def key(self) -> str:
        return self.name.split(".")[1]


_LENGTH_SLIPS = ((1e3, "m"), (10.0, "cm"), (25.4, "inch"))
_PRESSURE_SLIPS = ((1e-5, "Pa"), (10.0, "MPa"), (1 / 14.5038, "psi"))

#: Every key a datasheet may have, in the order of docs/your-machine.md.
KEYS = (
    Key("cylinder.bore_mm", "mm", MM, None, 4.0, 1500.0, _LENGTH_SLIPS, text="piston diameter"),
    Key("cylinder.rod_mm", "mm", MM, None, 1.0, 1200.0, _LENGTH_SLIPS, text="rod diameter"),
    Key("cylinder.stroke_mm", "mm", MM, None, 5.0, 20000.0, _LENGTH_SLIPS, text="stroke"),
    Key("cylinder.dead_volume_a_ml", "ml", ML, None, 1e-3, 1e6, ((1e3, "l"), (1e6, "m^3")),
        text="chamber A volume at x_p = 0, hoses to the valve included"),
    Key("cylinder.dead_volume_b_ml", "ml", ML, None, 1e-3, 1e6, ((1e3, "l"), (1e6, "m^3")),
        text="chamber B volume at x_p = stroke, hoses to the valve included"),
    Key("cylinder.moving_mass_kg", "kg", 1.0, None, 0.01, 1e6, ((1e-3, "g"), (1e3, "t")),
        text="piston, rod, oil and everything the rod moves"),
    Key("cylinder.internal_leakage_ml_min_per_bar", "ml/(min bar)", ML_MIN_BAR, 0.0, 0.0, 1e4,
        text="piston-seal leakage A -> B per bar of p_A - p_B"),
    Key("valve.nominal_flow_l_min", "l/min", L_PER_MIN, None, 0.05, 1e4,
        ((6e4, "m^3/s"), (60.0, "l/s")),
        text="flow over one metering edge at full opening and the nominal drop"),
    Key("valve.nominal_pressure_drop_bar", "bar", BAR, None, 1.0, 420.0, _PRESSURE_SLIPS,
        text="pressure drop over one metering edge at which the nominal flow is rated"),
    Key("valve.bandwidth_hz", "Hz", 2 * math.pi, None, 0.5, 2000.0, ((1 / (2 * math.pi), "rad/s"),),
        text="-90 deg frequency of the spool (small signal): its natural frequency"),
    Key("valve.damping_ratio", "-", 1.0, 0.7, 0.05, 3.0, text="damping of the spool's lag"),
    Key("hydraulics.supply_pressure_bar", "bar", BAR, None, 2.0, 700.0, _PRESSURE_SLIPS,
        text="supply pressure at the valve"),
    Key("hydraulics.tank_pressure_bar", "bar", BAR, 0.0, 0.0, 700.0, _PRESSURE_SLIPS,
        text="return-line pressure at the valve (gauge)"),
    Key("hydraulics.bulk_modulus_bar", "bar", BAR, 10000.0, 1000.0, 30000.0,
        ((1e-5, "Pa"), (10.0, "MPa")),
        text="effective bulk modulus of oil, hoses and entrained air"),
    Key("hydraulics.flow_tolerance_percent", "%", 1e-2, 5.0, 0.5, 50.0,
        text="how well the valve's nominal flow is known (the fault monitor's allowance)"),
    Key("hydraulics.bulk_modulus_tolerance_percent", "%", 1e-2, 15.0, 1.0, 80.0,
        text="how well the bulk modulus is known (the fault monitor's allowance)"),
    Key("friction.viscous_n_s_per_m", "N s/m", 1.0, None, 0.0, 1e9,
        text="viscous friction (first guess)"),
    Key("friction.coulomb_n", "N", 1.0, None, 0.0, 1e8, text="Coulomb friction (first guess)"),
    Key("load.max_force_n", "N", 1.0, None, 1e-3, 1e8, ((1e3, "kN"),),
        text="largest load force magnitude the machine must hold"),
    Key("load.bandwidth_hz", "Hz", 2 * math.pi, 5.0, 0.01, 1000.0,
        text="fastest variation of the load force"),
    Key("sensors.pressure_range_bar", "bar", BAR, None, 2.0, 1000.0, _PRESSURE_SLIPS,
        text="full scale of the pressure transducers (0 .. range)"),
    Key("sensors.adc_bits", "bit", 1.0, 16, 8, 32, integer=True, text="ADC resolution"),
    Key("sensors.full_scale_v", "V", 1.0, 10.0, 0.1, 100.0, text="transducer output at full scale"),
    Key("sensors.noise_rms_mv", "mV", 1e-3, 0.2, 0.0, 1000.0, ((1e3, "V"),),
        text="white noise at each transducer output, RMS"),
    Key("sensors.position_overtravel_percent", "%", 1e-2, 1.0, 0.05, 20.0,
        text="position transducer's measuring range beyond each end stop, share of the stroke"),
    Key("control.sample_time_ms", "ms", 1e-3, 1.0, 0.01, 100.0, ((1e3, "s"), (1e-3, "us")),
        text="PLC cycle"),
    Key("control.velocity_noise_budget_mm_s", "mm/s", 1e-3, 10.0, 0.01, 1e4,
        text="RMS velocity-estimate noise the observer gains may cause"),
    Key("control.soft_limit_margin_percent", "%", 1e-2, 2.0, 0.1, 40.0,
        text="the reference is kept this share of the stroke inside each end stop"),
)
KEY_BY_NAME = {key.name: key for key in KEYS}
SECTIONS = tuple(dict.fromkeys(key.section for key in KEYS))


@dataclass(frozen=True)
class Finding:
    """One problem of a datasheet: ``level`` ("error" or "warning"), the key, one line."""

    level: str
    key: str
    message: str

    def line(self, source: str) -> str:
        return f"{source}: {self.level}: {self.key}: {self.message}"


class DatasheetError(ParameterError):
    """A datasheet that is refused; ``findings`` holds every problem, the message the first."""

    def __init__(self, source: str, findings: list[Finding]):
        self.source, self.findings = source, list(findings)
        errors = [f for f in self.findings if f.level == "error"]
        super().__init__(errors[0].line(source) if errors else f"{source}: refused")


@dataclass(frozen=True)
class Datasheet:
    """A checked datasheet: its values in the keys' units and in SI.

    Attributes
    ----------
    name : str
        The machine's name (top-level ``name``).
    values : dict
        ``section.key`` -> value in the key's unit (defaults filled in).
    given : frozenset
        Keys the file gave (the rest are defaults).
    source : str
        The file.
    findings : list of Finding
        Warnings of the key checks (errors raise instead).
    """

    name: str
    values: dict
    given: frozenset
    source: str = "<memory>"
    findings: list = field(default_factory=list)

    def si(self, name: str) -> float:
        """Value of ``section.key`` in SI units."""
        return to_si(float(self.values[name]), KEY_BY_NAME[name].scale)

    def __getitem__(self, name: str):
        return self.values[name]


def to_si(value: float, scale: float) -> float:
    """``value * scale``, as a division where ``1/scale`` is a whole number (mm, ml, ms).

    ``470 / 1000`` is the double nearest to 0.47, ``470 * 1e-3`` is not
    (0.47000000000000003): dividing keeps the SI value the decimal the
    datasheet wrote.
    """
    inverse = 1.0 / scale
    if scale < 1.0 and inverse == round(inverse):
        return value / inverse
    return value * scale


def _shown(value) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _check_key(key: Key, value) -> list[Finding]:
    """Type and range of one given value."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return [Finding("error", key.name, f"expected a number in {key.unit}, "
                                           f"got {type(value).__name__} {_shown(value)}")]
    if key.integer and not isinstance(value, int):
        return [Finding("error", key.name, f"expected an integer, got {_shown(value)}")]
    try:
        number = float(value)
    except OverflowError:
        return [Finding("error", key.name, f"{_shown(value)} is beyond the range of a double")]
    if not math.isfinite(number):
        return [Finding("error", key.name, f"must be finite, got {_shown(value)}")]
    if key.low <= number <= key.high:
        return []
    unit = key.unit
    hint = ""
    for factor, slip in key.slips:
        if key.low <= number * factor <= key.high:
            hint = (f"; a value in {slip}? ({number:g} {slip} = {number * factor:g} "
                    f"{key.unit})")
            break
    return [Finding("error", key.name, f"{number:g} is outside the plausible range "
                                       f"{key.low:g} .. {key.high:g} ({unit}){hint}")]


def _unknown(section: str, name: str) -> Finding:
    stem = name.rsplit("_", 1)[0]
    known = [k.key for k in KEYS if k.section == section]
    near = [k for k in known if k.startswith(stem) or stem.startswith(k.rsplit("_", 1)[0])]
    hint = (f"; did you mean {near[0]}? (units are part of the key names)" if near
            else f"; keys of [{section}]: {', '.join(known)}" if known else "")
    return Finding("error", f"{section}.{name}", f"unknown key{hint}")


def datasheet_from_dict(data: dict, source: str = "<memory>") -> Datasheet:
    """Check a parsed datasheet key by key and fill the defaults.

    Raises
    ------
    DatasheetError
        With every finding, if any is an error.
    """
    findings: list[Finding] = []
    name = data.get("name")
    if not isinstance(name, str) or not name.strip():
        findings.append(Finding("error", "name", "the machine needs a name (name = \"...\")"))
    values: dict = {}
    given = set()
    for section, table in data.items():
        if section == "name":
            continue
        if section not in SECTIONS:
            findings.append(Finding("error", section, f"unknown section; sections: "
                                                      f"{', '.join(SECTIONS)}"))
            continue
        if not isinstance(table, dict):
            findings.append(Finding("error", section, f"must be a [{section}] table"))
            continue
        for key_name, value in table.items():
            dotted = f"{section}.{key_name}"
            if dotted not in KEY_BY_NAME:
                findings.append(_unknown(section, key_name))
                continue
            problems = _check_key(KEY_BY_NAME[dotted], value)
            findings += problems
            if not problems:
                values[dotted] = value
                given.add(dotted)
    for key in KEYS:
        if key.name in values:
            continue
        if key.default is None:
            if not any(f.key == key.name for f in findings):
                findings.append(Finding("error", key.name, f"missing ({key.text})"))
        else:
            values[key.name] = key.default
    if any(f.level == "error" for f in findings):
        raise DatasheetError(source, findings)
    return Datasheet(name=str(name).strip(), values=values, given=frozenset(given),
                     source=source, findings=findings)


def read_datasheet(path: str | Path) -> Datasheet:
    """Read, check key by key and complete the datasheet at ``path``.

    Raises
    ------
    ParameterError
        The file cannot be read or is not TOML (one line).
    DatasheetError
        A key is missing, unknown, of the wrong type or out of range.
    """
    path = Path(path)
    return datasheet_from_dict(read_toml(path), source=str(path))
