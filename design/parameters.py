"""Parameter file loading and validation.

The TOML file is the one source of truth for every number of the plant, the
bench and the controller. :func:`load_params` turns it into a frozen
:class:`Params` object in SI units; a file that is not exactly right fails with
one :class:`ParameterError` that names the file and the key.

Examples
--------
>>> from design import load_params
>>> p = load_params()
>>> round(p.supply_pressure / 1e5, 6)   # stored in Pa, written in bar
60.0
"""
from __future__ import annotations

import logging
import math
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path

from . import numeric_range

LOG = logging.getLogger(__name__)

DEFAULT_PARAMS_FILE = Path(__file__).with_name("params") / "paper_bench.toml"

BAR = 1e5             # Pa per bar
STANDARD_GRAVITY = 9.80665  # m/s^2, turns the load cell's kg rating into N
#: Largest parameter file read [bytes]: the real ones are a few KiB; the cap
#: keeps a wrong path (a log, an image) from being read into memory whole.
MAX_FILE_BYTES = 1 << 20


class ParameterError(ValueError):
    """A parameter file is missing a key, has an unknown one, or a bad value."""


@dataclass(frozen=True)
class Params:
    """Plant, bench and controller parameters, all in SI units.

    Attribute names are the ones used throughout the design; each docstring
    line gives the paper's symbol and the unit.
    """

    piston_area: float            #: A_k [m^2]
    area_ratio: float             #: alpha [-]
    leakage_coefficient: float    #: K_li [m^3/(s Pa)]
    bulk_modulus: float           #: E' [Pa]
    moving_mass: float            #: m_k [kg]
    dead_volume_a: float          #: V_A0 [m^3]
    dead_volume_b: float          #: V_B0 [m^3]
    stroke: float                 #: piston stroke [m]
    flow_coefficient: float       #: c_v [m^4/(s sqrt(N))]
    supply_pressure: float        #: p_s [Pa]
    tank_pressure: float          #: p_t [Pa]
    pressure_sensor_max: float    #: upper end of the pressure transducers [Pa]
    full_scale_voltage: float     #: transducer output at full scale [V]
    load_cell_capacity: float     #: load cell rating [N]
    sample_time: float            #: tau [s]
    force_gain: float             #: k_0 [1/s]
    position_gain: float          #: k_p [N/m]
    velocity_gain: float          #: k_v [N s/m]
    observer_paper_gains: tuple   #: (mu_0, mu_1, mu_2, mu_3) printed in the paper
    observer_load_bandwidth: float  #: omega_b = 2 pi f_b [rad/s], load variation bound of (37)
    observer_load_amplitude: float  #: F_amp [N], largest |F_ext - F_mid| the observer is made for
    filter_time_constant: float   #: T_f [s]
    friction_viscous: float       #: nu [N s/m]
    friction_coulomb: float       #: F_c0 [N]
    min_valve_pressure_drop: float  #: floor of xi used in L_g h_F [Pa]
    valve_natural_frequency: float  #: omega_v [rad/s], the spool's second-order lag (data sheet)
    valve_damping_ratio: float    #: zeta_v [-] of that lag
    adc_bits: int                 #: resolution of the PLC's analog inputs [bit]
    position_noise_volt: float    #: RMS white noise at the position transducer's output [V]
    pressure_noise_volt: float    #: RMS white noise at each pressure transducer's output [V]
    position_overtravel: float    #: the position transducer measures this far beyond each end [m]
    soft_limit_margin: float      #: the reference is kept this far inside each end [m]
    flow_tolerance: float         #: relative error of the valve's flow the fault monitor allows [-]
    bulk_modulus_tolerance: float  #: relative error of E' the fault monitor allows [-]
    observer_velocity_budget: float  #: RMS v_hat noise the observer gains may cause [m/s]
    source: str = "<memory>"      #: file the values came from

    @property
    def max_piston_force(self) -> float:
        """Largest pushing force A_k (p_s - alpha p_t) [N]."""
        return self.piston_area * (self.supply_pressure - self.area_ratio * self.tank_pressure)

    @property
    def max_pull_force(self) -> float:
        """Largest pulling force A_k (alpha p_s - p_t) [N] (supply on the rod side)."""
        return self.piston_area * (self.area_ratio * self.supply_pressure - self.tank_pressure)

    @property
    def position_sensor_span(self) -> tuple[float, float]:
        """Positions [m] at the position transducer's 0 V and full-scale outputs (its rails).

        ``-overtravel`` and ``stroke + overtravel``: the measuring range reaches
        beyond both end stops, so a reading at a rail is never the piston.
        """
        return -self.position_overtravel, self.stroke + self.position_overtravel

    @property
    def position_noise_rms(self) -> float:
        """RMS error of one position reading [m]: transducer noise and ADC rounding.

        ``sqrt(n^2 + q^2/12)`` with the noise n and the ADC step q, both scaled
        from volts by ``stroke / full_scale_voltage`` (uniform rounding error).
        The transducer's measuring range is the stroke plus both overtravels
        (:attr:`position_sensor_span`, 2 % more on the bench), so its reading
        is that much noisier than this; the design keeps the stroke's figure,
        the one the default law was derived for (its observer gain and
        the sampled-loop analysis), and the fault monitor's thresholds carry
        six standard deviations, far more than 2 % (codegen/limits.py).
        """
        return _reading_noise(self.position_noise_volt, self.stroke, self)

    @property
    def pressure_noise_rms(self) -> float:
        """RMS error of one pressure reading [Pa], as :attr:`position_noise_rms`."""
        return _reading_noise(self.pressure_noise_volt, self.pressure_sensor_max, self)


def _reading_noise(noise_volt: float, span: float, params: Params) -> float:
    """sqrt(noise^2 + step^2/12) of a 0..full-scale channel mapping 0..``span`` (SI)."""
    step = span / (2.0 ** params.adc_bits - 1)
    noise = noise_volt * span / params.full_scale_voltage
    return math.sqrt(noise * noise + step * step / 12.0)


# (section, key) -> (attribute, scale to SI or None = already SI, rule). Rules: "positive",
# "nonnegative", "any", "positive4" (a list of four positive numbers).
_SCHEMA = {
    ("cylinder", "piston_area"): ("piston_area", None, "positive"),
    ("cylinder", "area_ratio"): ("area_ratio", None, "positive"),
    ("cylinder", "leakage_coefficient"): ("leakage_coefficient", None, "nonnegative"),
    ("cylinder", "bulk_modulus"): ("bulk_modulus", None, "positive"),
    ("cylinder", "moving_mass"): ("moving_mass", None, "positive"),
    ("cylinder", "dead_volume_a"): ("dead_volume_a", None, "positive"),
    ("cylinder", "dead_volume_b"): ("dead_volume_b", None, "positive"),
    ("cylinder", "stroke"): ("stroke", None, "positive"),
    ("valve", "flow_coefficient"): ("flow_coefficient", None, "positive"),
    ("supply", "supply_pressure_bar"): ("supply_pressure", BAR, "positive"),
    ("supply", "tank_pressure_bar"): ("tank_pressure", BAR, "nonnegative"),
    ("sensors", "pressure_range_bar"): ("pressure_sensor_max", BAR, "positive"),
    ("sensors", "full_scale_voltage"): ("full_scale_voltage", None, "positive"),
    ("sensors", "load_cell_capacity_kg"): ("load_cell_capacity", STANDARD_GRAVITY, "positive"),
    ("sampling", "sample_time"): ("sample_time", None, "positive"),
    ("controller", "force_gain"): ("force_gain", None, "positive"),
    ("controller", "position_gain"): ("position_gain", None, "positive"),
    ("controller", "velocity_gain"): ("velocity_gain", None, "positive"),
    ("observer", "paper_gains"): ("observer_paper_gains", None, "positive4"),
    ("observer", "load_bandwidth_hz"): ("observer_load_bandwidth", 2.0 * math.pi, "positive"),
    ("observer", "load_force_amplitude"): ("observer_load_amplitude", None, "positive"),
    ("baseline", "filter_time_constant"): ("filter_time_constant", None, "positive"),
    ("friction", "viscous"): ("friction_viscous", None, "nonnegative"),
    ("friction", "coulomb"): ("friction_coulomb", None, "nonnegative"),
    ("guards", "min_valve_pressure_drop_bar"): ("min_valve_pressure_drop", BAR, "positive"),
    ("valve", "natural_frequency_hz"): ("valve_natural_frequency", 2.0 * math.pi, "positive"),
    ("valve", "damping_ratio"): ("valve_damping_ratio", None, "positive"),
    ("sensors", "adc_bits"): ("adc_bits", None, "count"),
    ("sensors", "position_noise_rms_volt"): ("position_noise_volt", None, "nonnegative"),
    ("sensors", "pressure_noise_rms_volt"): ("pressure_noise_volt", None, "nonnegative"),
    ("sensors", "position_overtravel"): ("position_overtravel", None, "positive"),
    ("guards", "soft_limit_margin"): ("soft_limit_margin", None, "positive"),
    ("guards", "flow_tolerance"): ("flow_tolerance", None, "positive"),
    ("guards", "bulk_modulus_tolerance"): ("bulk_modulus_tolerance", None, "positive"),
    ("observer", "velocity_noise_budget_mm_s"): ("observer_velocity_budget", 1e-3, "positive"),
}

#: Most ADC bits a PLC analog input has (beyond that a unit slip, not an ADC).
MAX_ADC_BITS = 32


def shown_value(value, limit: int = 60) -> str:
    """``repr(value)`` for an error message: one line, at most ``limit`` characters.

    A TOML value can be a 400-digit integer or an array nested thousands
    deep; the message names it without reproducing it.
    """
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 10 ** limit:
        return f"a {len(str(abs(value)))}-digit integer"
    try:
        text = repr(value)
    except RecursionError:
        return f"a deeply nested {type(value).__name__}"
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _number(value, where: str) -> float:
    # bool is an int in Python; a TOML `true` is never a valid number here.
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f"{where}: expected a number, got {type(value).__name__} "
                             f"{shown_value(value)}")
    try:
        number = float(value)       # an integer beyond the double range cannot convert
    except OverflowError:
        raise ParameterError(f"{where}: {shown_value(value)} is beyond the range of a "
                             f"double (1.8e308)") from None
    if not math.isfinite(number):
        raise ParameterError(f"{where}: must be finite, got {value!r}")
    return number


def check_value(value, rule: str, where: str):
    """Validate one value against a rule of a schema and return it.

    Rules: ``"positive"``, ``"nonnegative"``, ``"any"`` (a finite number),
    ``"count"`` (an integer >= 1, returned as int) and ``"positive4"`` (a list of
    four positive numbers, returned as a tuple).
    ``where`` ("file: section.key") starts the message of the
    :class:`ParameterError` raised on a bad value.
    """
    if rule == "count":
        _number(value, where)
        if not isinstance(value, int):
            raise ParameterError(f"{where}: must be an integer, got {shown_value(value)}")
        if value < 1:
            raise ParameterError(f"{where}: must be at least 1, got {value!r}")
        return value
    if rule == "positive4":
        if not isinstance(value, list) or len(value) != 4:
            raise ParameterError(f"{where}: expected a list of 4 numbers, got "
                                 f"{shown_value(value)}")
        items = tuple(_number(v, f"{where}[{i}]") for i, v in enumerate(value))
        for i, v in enumerate(items):
            if v <= 0.0:
                raise ParameterError(f"{where}[{i}]: must be positive, got {v!r}")
        return items
    number = _number(value, where)
    if rule == "positive" and number <= 0.0:
        raise ParameterError(f"{where}: must be positive, got {number!r}")
    if rule == "nonnegative" and number < 0.0:
        raise ParameterError(f"{where}: must not be negative, got {number!r}")
    return number


def validate_tables(data: dict, schema: dict, source: str, check=check_value) -> dict:
    """Check a parsed TOML file against a schema and convert it to SI.

    Parameters
    ----------
    data : dict
        Sections of the TOML file, each a dict of key -> value.
    schema : dict
        ``(section, key) -> (attribute, scale to SI, rule)``; a scale of
        ``None`` leaves the checked value as it is (already SI, or not a
        number: a flag, a count, a list), any other scale multiplies it.
    source : str
        Name used in error messages (normally the file path).
    check : callable
        ``check(value, rule, where) -> value``, raising :class:`ParameterError`.

    Returns
    -------
    dict
        attribute -> value in SI units.
    """
    known_sections = {section for section, _ in schema}
    for section, table in data.items():
        if section not in known_sections:
            # A top-level `name = value` is a stray key, a `[name]` an unknown section.
            what = "section" if isinstance(table, dict) else "top-level key"
            raise ParameterError(f"{source}: unknown {what} {section!r}")
        if not isinstance(table, dict):
            raise ParameterError(f"{source}: {section} must be a [{section}] table, "
                                 f"got {type(table).__name__}")
        for key in table:
            if (section, key) not in schema:
                raise ParameterError(f"{source}: unknown key {section}.{key}")
    values = {}
    for (section, key), (attribute, scale, rule) in schema.items():
        where = f"{source}: {section}.{key}"
        if key not in data.get(section, {}):
            raise ParameterError(f"{where}: missing")
        checked = check(data[section][key], rule, where)
        values[attribute] = checked if scale is None else checked * scale
    return values


def params_from_dict(data: dict, source: str = "<memory>") -> Params:
    """Validate a parsed parameter table and convert it to SI.

    Parameters
    ----------
    data : dict
        Sections of the TOML file, each a dict of key -> value.
    source : str
        Name used in error messages (normally the file path).

    Raises
    ------
    ParameterError
        On a missing, unknown, wrongly typed, non-finite or out-of-range key.
    """
    values = validate_tables(data, _SCHEMA, source, check_value)
    if values["tank_pressure"] >= values["supply_pressure"]:
        raise ParameterError(
            f"{source}: supply.tank_pressure_bar must be below supply.supply_pressure_bar"
        )
    if not 2.0 * values["soft_limit_margin"] < values["stroke"]:
        raise ParameterError(f"{source}: guards.soft_limit_margin = "
                             f"{values['soft_limit_margin']!r} leaves no band inside the stroke "
                             f"{values['stroke']!r} m (at most half of it)")
    for key in ("flow_tolerance", "bulk_modulus_tolerance"):
        if not values[key] < 1.0:
            raise ParameterError(f"{source}: guards.{key} = {values[key]!r} must be below 1 "
                                 f"(a relative error)")
    keys = schema_keys()
    problem = numeric_range.first_problem(values, keys)
    if problem is not None:
        raise ParameterError(f"{source}: {problem}")
    for line in numeric_range.implausible(values, keys):
        LOG.warning("%s: %s", source, line)
    if values["adc_bits"] > MAX_ADC_BITS:
        raise ParameterError(f"{source}: sensors.adc_bits above {MAX_ADC_BITS} is not an ADC, "
                             f"got {values['adc_bits']}")
    return Params(**values, source=source)


def read_toml(path: str | Path) -> dict:
    """The parsed TOML file at ``path``; every failure is one :class:`ParameterError`.

    The one reader of the project's parameter files (design, truth plant):
    an unreadable file, one that is not UTF-8 and one that is not valid TOML
    each give a message that starts with the file's name.
    """
    path = Path(path)
    try:
        if not path.is_file():      # a folder, a device (/dev/zero never ends), a FIFO
            what = ("does not exist" if not path.exists() else "is a folder" if path.is_dir()
                    else "is not a regular file")
            raise ParameterError(f"{path}: cannot read (the path {what})")
        with open(path, "rb") as stream:
            raw = stream.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ParameterError(f"{path}: cannot read ({exc.strerror})") from exc
    if len(raw) > MAX_FILE_BYTES:
        raise ParameterError(f"{path}: larger than {MAX_FILE_BYTES // 1024} KiB, "
                             f"not a parameter file")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        # TOML is UTF-8 by definition; a decode error is not an OSError.
        raise ParameterError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from exc
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{path}: not valid TOML ({' '.join(str(exc).split())})") from exc
    except RecursionError:
        # tomllib parses nested arrays and inline tables recursively
        raise ParameterError(f"{path}: not valid TOML (arrays or tables nested too deeply "
                             f"for the parser)") from None


def load_params(path: str | Path | None = None) -> Params:
    """Read and validate a parameter file.

    Parameters
    ----------
    path : str or Path, optional
        TOML file; default ``design/params/paper_bench.toml``.

    Returns
    -------
    Params
        Frozen parameters in SI units.

    Raises
    ------
    ParameterError
        If the file cannot be read or parsed, or any key is wrong.
    """
    path = Path(path) if path is not None else DEFAULT_PARAMS_FILE
    data = read_toml(path)
    return params_from_dict(data, source=str(path))


def schema_keys() -> dict[str, tuple[str, float | None]]:
    """Params attribute -> (``section.key`` of the parameter file, its scale to SI or None)."""
    return {attribute: (f"{section}.{key}", scale)
            for (section, key), (attribute, scale, _) in _SCHEMA.items()}


def param_names() -> tuple[str, ...]:
    """Attribute names of :class:`Params` that hold a value from the file."""
    return tuple(f.name for f in fields(Params) if f.name != "source")
