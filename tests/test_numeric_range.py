"""Parameter values that would make the generated C non-finite are refused when they load.

The rule (design/numeric_range.py, docs/safety.md "Parameter refusals"):
every value and every derived quantity within [sqrt(R_min), sqrt(R_max)] of
single precision at load time, of the target precision at code generation.
The refused cases (bulk modulus 1e308, sample time 1e300, piston area 1e308)
are refused naming the key; a value that is fine alone but gives an
unrepresentable product is refused naming every key of the product; and at
the edge of the rule the float controller still never reports NUMERIC.
"""
from __future__ import annotations

import dataclasses
import logging
import math

import casadi as ca
import numpy as np
import pytest

from codegen.safety import (
    DEFAULT_HEADROOM,
    PARAMETER_LIMIT,
    STATUS_BITS,
    InconsistentParameters,
    check_codegen_inputs,
    check_emitted_constants,
    safety_limits,
)
from design import ParameterError, load_params
from design.controller import GAIN_NAMES, default_gains, paper_gains
from design.numeric_range import (
    PLAUSIBLE_RANGES,
    derived_quantities,
    first_problem,
    representable_range,
)
from design.parameters import DEFAULT_PARAMS_FILE, schema_keys

REAL_TEXT = DEFAULT_PARAMS_FILE.read_text(encoding="utf-8")


def edited(section: str, key: str, value: str, text: str = REAL_TEXT) -> str:
    """The parameter file with ``key = value`` (each key name is unique in the file)."""
    lines = text.splitlines(keepends=True)
    hits = [i for i, line in enumerate(lines) if line.split("=")[0].strip() == key]
    assert len(hits) == 1 and f"[{section}]" in "".join(lines[:hits[0]]), key
    lines[hits[0]] = f"{key} = {value}\n"
    return "".join(lines)


def write(tmp_path, text: str, name: str = "params.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.parametrize("section, key, value", [
    ("cylinder", "bulk_modulus", "1e308"),       # generated C returned NUMERIC on every step
    ("sampling", "sample_time", "1e300"),        # OverflowError in the observer's Taylor terms
    ("cylinder", "piston_area", "1e308"),        # "inf as a C literal"
    ("cylinder", "moving_mass", "1e-300"),       # A_k p / m_k overflows the other way
    ("cylinder", "leakage_coefficient", "1e-30"),   # underflows to 0 in float: write 0
])
def test_values_the_c_cannot_hold_are_refused_at_load(tmp_path, section, key, value):
    path = write(tmp_path, edited(section, key, value))
    with pytest.raises(ParameterError) as info:
        load_params(path)
    message = str(info.value)
    assert message.startswith(f"{path}: {section}.{key} = ") and "outside [1.1e-19, 1.8e+19]" \
        in message, message


def test_a_product_outside_the_range_names_every_key_it_comes_from(tmp_path):
    """E' = 3.5e14 Pa is representable alone; E'/V_A0 = 1.9e19 Pa/m^3 is not."""
    path = write(tmp_path, edited("cylinder", "bulk_modulus", "3.5e14"))
    with pytest.raises(ParameterError, match=r"cylinder\.bulk_modulus, cylinder\.dead_volume_a "
                                             r"give E'/V_A0 = 1\.87e\+19 Pa/m\^3"):
        load_params(path)


def test_a_valid_zero_stays_valid(tmp_path):
    """No leakage, no tank pressure: zeros are exact in every precision."""
    text = edited("cylinder", "leakage_coefficient", "0.0")
    loaded = load_params(write(tmp_path, edited("supply", "tank_pressure_bar", "0.0", text)))
    assert loaded.leakage_coefficient == 0.0 and loaded.tank_pressure == 0.0


def test_the_margin_keeps_any_product_or_quotient_of_two_quantities_finite():
    """The derivation of the rule, checked in float32 at the range's own ends: every
    product is finite and normal, every quotient finite and nonzero (low/high is
    sqrt(R_min/R_max) = 5.9e-39, subnormal but not zero)."""
    low, high = (np.float32(end) for end in representable_range("float"))
    ends = [low, high, -low, -high]
    tiny = np.finfo(np.float32).tiny
    with np.errstate(over="raise", divide="raise", invalid="raise"):
        for a in ends:
            for b in ends:
                assert np.isfinite(a * b) and abs(a * b) >= tiny, (a, b)
                assert np.isfinite(a / b) and a / b != 0, (a, b)


def test_the_bench_keeps_every_derived_quantity_well_inside_the_range(params):
    """The shipped file: every quantity within [1e-15, 1e15], four decades of margin
    beyond the rule, so machines of other sizes fit too."""
    values = {name: getattr(params, name) for name in
              ("piston_area", "area_ratio", "stroke", "bulk_modulus", "moving_mass",
               "sample_time", "supply_pressure", "tank_pressure", "pressure_sensor_max",
               "flow_coefficient", "observer_load_bandwidth", "dead_volume_a", "dead_volume_b",
               "leakage_coefficient", "min_valve_pressure_drop", "filter_time_constant",
               "force_gain", "position_gain", "velocity_gain", "friction_viscous")}
    quantities = derived_quantities(values)
    assert len(quantities) >= 25
    for quantity in quantities:
        assert 1e-15 <= abs(quantity.value) <= 1e15, quantity


def test_the_bench_loads_without_a_plausibility_warning(caplog):
    with caplog.at_level(logging.WARNING, logger="design.parameters"):
        load_params(DEFAULT_PARAMS_FILE)
    assert caplog.records == []


def test_an_implausible_but_representable_value_loads_with_a_warning(tmp_path, caplog):
    low, high, _ = PLAUSIBLE_RANGES["bulk_modulus"]
    path = write(tmp_path, edited("cylinder", "bulk_modulus", repr(10 * high)))
    with caplog.at_level(logging.WARNING, logger="design.parameters"):
        loaded = load_params(path)
    assert loaded.bulk_modulus == 10 * high
    assert f"{path}: cylinder.bulk_modulus = {10 * high!r} is outside the plausible range" \
        in caplog.text


def test_codegen_checks_its_own_bounds_in_the_target_precision(params):
    """A Params built in code skips the loader; codegen applies the rule again, per
    precision: E' = 1e30 fits double's range with margin, not float's."""
    strong = dataclasses.replace(params, bulk_modulus=1e30, dead_volume_a=1.0,
                                 dead_volume_b=1.0, source="strong.toml")
    # the paper's gains: the default law's k_p follows E' (k_p = K_h) and would be
    # refused by the gain limit first; this test is about the range rule
    gains = paper_gains(strong)
    check_codegen_inputs(strong, GAIN_NAMES, gains, "double")
    with pytest.raises(InconsistentParameters,
                       match=r"strong\.toml: cylinder\.bulk_modulus = 1e\+30 is outside"):
        check_codegen_inputs(strong, GAIN_NAMES, gains, "float")


def test_a_safety_bound_outside_the_range_is_refused(params):
    """The wrapper's |z_2| bound is 2 A_k p_r / m_k: with A_k p_r / m_k at 0.6 of the
    float range (and omega_b = 1 rad/s) every loader quantity fits, that bound does not."""
    high = representable_range("float")[1]
    light = dataclasses.replace(
        params, moving_mass=params.piston_area * params.pressure_sensor_max / (0.6 * high),
        observer_load_bandwidth=1.0, source="light.toml")
    values = {f.name: getattr(light, f.name) for f in dataclasses.fields(light)
              if f.name != "source"}
    assert first_problem(values, schema_keys(), "float") is None
    with pytest.raises(InconsistentParameters,
                       match=r"light\.toml: safety bound acceleration_bound = 2\.21e\+19"):
        check_codegen_inputs(light, GAIN_NAMES, default_gains(light), "float")


def test_an_emitted_constant_outside_the_range_is_refused():
    x = ca.SX.sym("x")
    function = ca.Function("scaled", [x], [1e30 * x])
    check_emitted_constants([function], "double", "here.toml")
    with pytest.raises(InconsistentParameters,
                       match="here.toml: the generated scaled would contain the constant 1e"):
        check_emitted_constants([function], "float", "here.toml")


@pytest.mark.slow    # float codegen and a compile
def test_at_the_edge_of_what_codegen_accepts_the_float_controller_never_reports_numeric(
        tmp_path):
    """The default law's k_p is the oil column's stiffness K_h, linear in E': at the
    range rule's edge (E' = 3.3e14 Pa, E'/V_A0 = 1.77e19 Pa/m^3) codegen refuses its
    gains first (k_p beyond the limit's headroom), so NUMERIC cannot come from there.
    At the largest E' codegen accepts (k_p at 0.99 of the headroom), float build,
    20 000 steps with every input drawn over its accepted band: never NUMERIC, every
    output finite and |u| <= 1."""
    from cbuild.binding import load_library
    from codegen.project import generate_project

    edge = write(tmp_path, edited("cylinder", "bulk_modulus", "3.3e14"), "edge.toml")
    assert load_params(edge).bulk_modulus / load_params(edge).dead_volume_a > (
        0.95 * representable_range()[1])
    with pytest.raises(InconsistentParameters, match="default kp = .* headroom"):
        generate_project("float", tmp_path / "edge", edge)
    kp_at_edge = default_gains(load_params(edge))[GAIN_NAMES.index("kp")]
    accepted = 3.3e14 * 0.99 * PARAMETER_LIMIT / DEFAULT_HEADROOM / kp_at_edge
    path = write(tmp_path, edited("cylinder", "bulk_modulus", f"{accepted:.6e}"))
    params = load_params(path)
    library = load_library(generate_project("float", tmp_path / "float", path),
                           tmp_path / "build")
    limits = safety_limits(params)
    controller = library.controller(x_p0=0.1)
    rng = np.random.default_rng(20240917)
    numeric = 1 << STATUS_BITS["NUMERIC"][0]
    for k in range(20000):
        if k % 2:   # a healthy sample at rest keeps the recovery completing
            meas = [0.1 + 1e-6 * rng.standard_normal(), 3e6, 3e6]
        else:
            meas = [rng.uniform(limits.position_min, limits.position_max),
                    *rng.uniform(limits.pressure_min, limits.pressure_max, 2)]
        ref = [rng.uniform(0, params.stroke),
               rng.uniform(-limits.reference_speed, limits.reference_speed),
               rng.uniform(-limits.acceleration_bound, limits.acceleration_bound)]
        _, out = controller.step(meas, ref, [1, 1, k % 3 == 0])
        assert not out["status"] & numeric, k
        assert math.isfinite(out["u"]) and abs(out["u"]) <= 1
