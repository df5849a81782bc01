"""Parameter file loading: SI conversion and every kind of bad file.

Bad files are made by editing the text of the real parameter file (one key at
a time), so no number of the file is repeated here. Every error must name the
file and the offending key.
"""
from __future__ import annotations

import dataclasses
import math
import re
import tomllib

import pytest

from design import ParameterError, Params, load_params
from design.parameters import (
    BAR,
    DEFAULT_PARAMS_FILE,
    MAX_FILE_BYTES,
    STANDARD_GRAVITY,
    param_names,
)

REAL_TEXT = DEFAULT_PARAMS_FILE.read_text(encoding="utf-8")
REAL_DATA = tomllib.loads(REAL_TEXT)
ALL_KEYS = [(section, key) for section, table in REAL_DATA.items() for key in table]
SCALAR_KEYS = [(s, k) for s, k in ALL_KEYS if not isinstance(REAL_DATA[s][k], list)]
LIST_KEYS = [(s, k) for s, k in ALL_KEYS if isinstance(REAL_DATA[s][k], list)]
# Attributes that hold a count (an int), not a float.
COUNT_ATTRIBUTES = {"adc_bits"}
# Quantities that must be strictly positive for the model to make sense.
MUST_BE_POSITIVE = [
    ("cylinder", "piston_area"), ("cylinder", "moving_mass"), ("cylinder", "dead_volume_a"),
    ("cylinder", "dead_volume_b"), ("cylinder", "bulk_modulus"),
]


def _key_line(text: str, section: str, key: str) -> re.Match:
    """The ``key = value  # comment`` line of ``key`` inside ``[section]``."""
    start = re.search(rf"^\[{re.escape(section)}\][^\n]*$", text, re.M)
    assert start, f"[{section}] not in the parameter file"
    end = re.search(r"^\[", text[start.end():], re.M)
    stop = start.end() + end.start() if end else len(text)
    line = re.compile(rf"^(?P<head>{re.escape(key)}\s*=\s*)(?P<value>.*?)(?P<tail>\s*(#.*)?)$",
                      re.M)
    match = line.search(text, start.end(), stop)
    assert match, f"{section}.{key} not in the parameter file"
    return match


def edited(section: str, key: str, value: str, text: str = REAL_TEXT) -> str:
    """The file text with the value of ``section.key`` replaced by TOML ``value``."""
    m = _key_line(text, section, key)
    return text[:m.start("value")] + value + text[m.end("value"):]


def without(section: str, key: str, text: str = REAL_TEXT) -> str:
    """The file text with the line of ``section.key`` removed."""
    m = _key_line(text, section, key)
    return text[:m.start()] + text[m.end() + 1:]


def raw_value(section: str, key: str) -> str:
    """The value of ``section.key`` exactly as written in the real file."""
    return _key_line(REAL_TEXT, section, key).group("value")


def load_text(tmp_path, text: str, name: str = "bad.toml") -> Params:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return load_params(path)


def assert_error(tmp_path, text: str, *needles: str) -> str:
    """Loading ``text`` fails with one ParameterError naming the file and ``needles``."""
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ParameterError) as info:
        load_params(path)
    message = str(info.value)
    assert str(path) in message
    for needle in needles:
        assert needle in message, message
    return message


# --- the real file -------------------------------------------------------------------

def test_default_file_loads_and_is_frozen(params):
    assert params.source == str(DEFAULT_PARAMS_FILE)
    assert load_params() == params                      # deterministic
    with pytest.raises(dataclasses.FrozenInstanceError):
        params.moving_mass = 1.0                         # type: ignore[misc]


def test_every_file_key_becomes_one_attribute(params):
    # Each key of the file maps to exactly one Params attribute and vice versa,
    # and every attribute holds finite numbers (floats; counts such as
    # sensors.adc_bits are ints).
    assert len(ALL_KEYS) == len(param_names())
    for name in param_names():
        value = getattr(params, name)
        numbers = value if isinstance(value, tuple) else (value,)
        kind = int if name in COUNT_ATTRIBUTES else float
        assert all(type(v) is kind and math.isfinite(v) for v in numbers), name


@pytest.mark.parametrize("value, message", [("16.5", "must be an integer"),
                                            ("16.0", "must be an integer"),
                                            ("0", "at least 1"), ("33", "not an ADC")])
def test_adc_bits_is_a_plausible_integer(tmp_path, value, message):
    assert_error(tmp_path, edited("sensors", "adc_bits", value), "sensors.adc_bits", message)


def test_reading_noise_adds_the_adc_rounding(params):
    """RMS error of a reading: transducer noise and the ADC step's uniform rounding,
    scaled over the stroke (the figure the default law is derived for)."""
    step = params.stroke / (2 ** params.adc_bits - 1)
    noise = params.position_noise_volt * params.stroke / params.full_scale_voltage
    assert params.position_noise_rms == pytest.approx(math.hypot(noise, step / math.sqrt(12)),
                                                      rel=1e-12)
    assert noise < params.position_noise_rms < noise + step


def test_soft_limit_margin_must_leave_a_band(tmp_path):
    """Two margins at least as long as the stroke leave no reference the controller accepts."""
    assert_error(tmp_path, edited("guards", "soft_limit_margin", "0.235"),
                 "guards.soft_limit_margin", "leaves no band")


def test_units_are_converted_to_si(params):
    assert params.supply_pressure == REAL_DATA["supply"]["supply_pressure_bar"] * BAR
    assert params.tank_pressure == REAL_DATA["supply"]["tank_pressure_bar"] * BAR
    assert params.pressure_sensor_max == REAL_DATA["sensors"]["pressure_range_bar"] * BAR
    assert params.min_valve_pressure_drop == \
        REAL_DATA["guards"]["min_valve_pressure_drop_bar"] * BAR
    assert params.load_cell_capacity == \
        REAL_DATA["sensors"]["load_cell_capacity_kg"] * STANDARD_GRAVITY
    # Keys already in SI pass through unchanged.
    assert params.piston_area == REAL_DATA["cylinder"]["piston_area"]
    assert params.observer_paper_gains == tuple(REAL_DATA["observer"]["paper_gains"])


def test_max_piston_force_is_area_times_supply(params):
    # A_k p_s with p_t = 0 gauge; the brief quotes "about 1.2 kN" at 60 bar.
    assert params.max_piston_force == pytest.approx(
        params.piston_area * (params.supply_pressure - params.area_ratio * params.tank_pressure))
    assert 1.1e3 < params.max_piston_force < 1.3e3


def test_integer_values_are_accepted_as_numbers(tmp_path, params):
    mass = REAL_DATA["cylinder"]["moving_mass"]
    loaded = load_text(tmp_path, edited("cylinder", "moving_mass", str(math.ceil(mass))))
    assert loaded.moving_mass == float(math.ceil(mass))
    assert isinstance(loaded.moving_mass, float)


def test_zero_leakage_and_friction_are_allowed(tmp_path):
    # Leakage and friction are "nonnegative": zero is a valid (ideal) cylinder.
    text = edited("cylinder", "leakage_coefficient", "0.0")
    text = edited("friction", "coulomb", "0", text)
    loaded = load_text(tmp_path, text)
    assert loaded.leakage_coefficient == 0.0 and loaded.friction_coulomb == 0.0


# --- bad files -------------------------------------------------------------------------

@pytest.mark.parametrize("section,key", ALL_KEYS)
def test_missing_key(tmp_path, section, key):
    assert_error(tmp_path, without(section, key), f"{section}.{key}", "missing")


def test_missing_section(tmp_path):
    text = REAL_TEXT
    for key in REAL_DATA["valve"]:
        text = without("valve", key, text)
    text = text.replace("[valve]", "")
    assert_error(tmp_path, text, "valve.flow_coefficient", "missing")


def test_unknown_key(tmp_path):
    text = edited("cylinder", "stroke", raw_value("cylinder", "stroke") + "\nstroke_mm = 1.0")
    assert_error(tmp_path, text, "cylinder.stroke_mm", "unknown key")


def test_unknown_key_in_subtable(tmp_path):
    assert_error(tmp_path, REAL_TEXT + "\n[cylinder.extra]\nvalue = 1.0\n",
                 "cylinder.extra", "unknown key")


def test_unknown_section(tmp_path):
    assert_error(tmp_path, REAL_TEXT + "\n[pump]\nspeed = 1.0\n", "pump", "unknown section")


def test_unknown_top_level_key(tmp_path):
    assert_error(tmp_path, "version = 2\n" + REAL_TEXT, "version", "unknown top-level key")


@pytest.mark.parametrize("section,key", SCALAR_KEYS)
@pytest.mark.parametrize("value", ['"1.0"', "true", "false", "[1.0]", "{ a = 1.0 }"])
def test_wrong_type(tmp_path, section, key, value):
    # true/false: bool is an int subclass in Python and must still be refused.
    assert_error(tmp_path, edited(section, key, value), f"{section}.{key}", "expected a number")


@pytest.mark.parametrize("section,key", LIST_KEYS)
def test_list_key_wrong_shape(tmp_path, section, key):
    gains = REAL_DATA[section][key]
    assert_error(tmp_path, edited(section, key, repr(gains[0])), f"{section}.{key}", "list of 4")
    assert_error(tmp_path, edited(section, key, repr(gains[:3])), f"{section}.{key}", "list of 4")
    items = [repr(g) for g in gains]
    items[2] = "true"
    assert_error(tmp_path, edited(section, key, "[" + ", ".join(items) + "]"),
                 f"{section}.{key}[2]", "expected a number")


@pytest.mark.parametrize("section,key", SCALAR_KEYS)
@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_non_finite(tmp_path, section, key, value):
    assert_error(tmp_path, edited(section, key, value), f"{section}.{key}", "finite")


@pytest.mark.parametrize("section,key", LIST_KEYS)
def test_non_finite_in_list(tmp_path, section, key):
    items = [repr(g) for g in REAL_DATA[section][key]]
    items[1] = "nan"
    assert_error(tmp_path, edited(section, key, "[" + ", ".join(items) + "]"),
                 f"{section}.{key}[1]", "finite")


@pytest.mark.parametrize("section,key", MUST_BE_POSITIVE)
def test_non_positive_mass_area_volume_bulk_modulus(tmp_path, section, key):
    assert_error(tmp_path, edited(section, key, "0.0"), f"{section}.{key}", "positive")
    assert_error(tmp_path, edited(section, key, "-" + raw_value(section, key)),
                 f"{section}.{key}", "positive")


@pytest.mark.parametrize("section,key", LIST_KEYS)
def test_non_positive_in_list(tmp_path, section, key):
    items = [repr(g) for g in REAL_DATA[section][key]]
    items[3] = "0.0"
    assert_error(tmp_path, edited(section, key, "[" + ", ".join(items) + "]"),
                 f"{section}.{key}[3]", "positive")


def test_negative_leakage_is_refused(tmp_path):
    text = edited("cylinder", "leakage_coefficient", "-" + raw_value("cylinder",
                                                                    "leakage_coefficient"))
    assert_error(tmp_path, text, "cylinder.leakage_coefficient", "negative")


@pytest.mark.parametrize("offset", ["", " + 1.0"])
def test_tank_pressure_not_below_supply(tmp_path, offset):
    # Equal (offset "") and above: both leave the valve no pressure drop to work with.
    supply = REAL_DATA["supply"]["supply_pressure_bar"]
    tank = repr(supply + 1.0) if offset else raw_value("supply", "supply_pressure_bar")
    message = assert_error(tmp_path, edited("supply", "tank_pressure_bar", tank),
                           "supply.tank_pressure_bar", "supply.supply_pressure_bar")
    assert "below" in message


def test_unreadable_file(tmp_path):
    missing = tmp_path / "no_such_file.toml"
    with pytest.raises(ParameterError, match="cannot read") as info:
        load_params(missing)
    assert str(missing) in str(info.value)
    with pytest.raises(ParameterError, match="cannot read") as info:
        load_params(tmp_path)                            # a directory
    assert str(tmp_path) in str(info.value)


def test_not_utf8(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes(REAL_TEXT.replace("# ", "# \xb0 ", 1).encode("latin-1"))
    with pytest.raises(ParameterError, match="UTF-8") as info:
        load_params(path)
    assert str(path) in str(info.value)


@pytest.mark.parametrize("damage", [
    lambda text: text + "\n[cylinder\n",                              # unclosed header
    lambda text: edited("cylinder", "stroke", "", text),             # key without value
    lambda text: text + "\n[cylinder]\n",                             # section defined twice
])
def test_bad_toml(tmp_path, damage):
    message = assert_error(tmp_path, damage(REAL_TEXT), "not valid TOML")
    assert "line" in message                  # tomllib's position helps find the typo


def test_error_is_a_value_error():
    # Callers that only know ValueError still catch it.
    assert issubclass(ParameterError, ValueError)


# --- files an attacker or a typo could give: one line, never a traceback ---------------

def test_a_400_digit_integer_is_refused_naming_the_key(tmp_path):
    """float() of it overflows; the message names the key, not the 400 digits."""
    message = assert_error(tmp_path, edited("cylinder", "piston_area", "9" * 400),
                           "cylinder.piston_area", "400-digit integer", "beyond the range")
    assert len(message) < 300 and "\n" not in message


def test_an_integer_beyond_the_double_range_in_a_list_is_refused(tmp_path):
    assert_error(tmp_path, edited("observer", "paper_gains", f"[1, 2, 3, {'7' * 320}]"),
                 "observer.paper_gains[3]", "320-digit integer")


def test_arrays_nested_too_deep_for_the_parser_are_refused(tmp_path):
    """tomllib recurses per nesting level; 5000 levels exhaust the interpreter's stack."""
    deep = "[" * 5000 + "]" * 5000
    assert_error(tmp_path, edited("cylinder", "stroke", deep), "nested too deeply")


def test_a_nested_value_is_named_without_reproducing_it(tmp_path):
    message = assert_error(tmp_path, edited("cylinder", "stroke", "[" * 50 + "1" + "]" * 50),
                           "cylinder.stroke", "expected a number, got list")
    assert len(message) < 300


def test_a_folder_is_not_a_parameter_file(tmp_path):
    with pytest.raises(ParameterError, match=f"{tmp_path}: cannot read .*is a folder"):
        load_params(tmp_path)


def test_a_device_is_not_read(tmp_path):
    """/dev/zero never ends: refused before reading, not read into memory."""
    with pytest.raises(ParameterError, match="/dev/zero: cannot read .*not a regular file"):
        load_params("/dev/zero")


def test_a_file_larger_than_any_parameter_file_is_refused(tmp_path):
    path = tmp_path / "huge.toml"
    path.write_text(REAL_TEXT + "#" * MAX_FILE_BYTES, encoding="utf-8")
    with pytest.raises(ParameterError, match=f"{path}: larger than 1024 KiB"):
        load_params(path)


def test_a_missing_file_names_itself(tmp_path):
    with pytest.raises(ParameterError, match=f"{tmp_path / 'none.toml'}: cannot read .*does not"):
        load_params(tmp_path / "none.toml")
