"""Safety of the generated PLC wrapper: every guard, the recovery rule, parameter refusal,
and a small derandomized sample of the fuzz properties (``make fuzz`` runs many more
against a sanitized build).

Both committed builds (double and float) are tested; bounds come from
``codegen.safety`` (derived from the parameter file), never typed here.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from fuzz.wrapper_fuzz import (
    BIT,
    BOUNDS,
    CODE,
    DEFAULT_GAINS,
    FAULT_MASK,
    LIMITS,
    PARAMS,
    Wrapper,
    check_step,
    mixed,
    params_of,
    raw_bytes,
    run_sequence,
    sample,
    state_of,
)
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from codegen.safety import RECOVERY_SAMPLES, parameter_problems
from design.controller import GAIN_NAMES, initial_state
from design.linearization import lie_g_floor
from support.codegen import PRECISIONS

#: The information bits of a computed sample (u saturated, force at its limit).
INFO = BIT["SATURATED"] | BIT["FORCE_LIMIT"]

X0 = 0.5 * PARAMS.stroke
#: A resting piston at mid-stroke holding no load: p_A = alpha p_B.
P_B = 0.5 * PARAMS.supply_pressure
P_A = PARAMS.area_ratio * P_B
AT_REST = ((X0, P_A, P_B), (X0, 0.0, 0.0))


@pytest.fixture(params=PRECISIONS)
def wrapper(request, c_libraries):
    return Wrapper(c_libraries[request.param])


def warmed(wrapper, samples: int = 40):
    """A controller at rest at mid-stroke after its start-up recovery (the first
    RECOVERY_SAMPLES samples after hydrosmc_init hold u = 0) and ``samples``
    healthy samples."""
    ctl = wrapper.started(X0)
    for _ in range(RECOVERY_SAMPLES):
        code, out = wrapper.step(ctl, *AT_REST)
        assert code == CODE["ERR_FAULT"] and out["status"] == BIT["RECOVERING"]
        assert out["u"] == 0.0 and out["enable"] == 1
    for _ in range(samples):
        code, out = wrapper.step(ctl, *AT_REST)
        assert code == CODE["OK"] and out["status"] == 0 and out["enable"] == 1
    return ctl


# ---------------------------------------------------------------- sensor faults
@pytest.mark.parametrize("channel", [0, 1, 2])
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_sensor_value_is_a_fault_and_nothing_is_stored(wrapper, channel, value):
    ctl = warmed(wrapper)
    before = raw_bytes(ctl.state)
    meas = list(AT_REST[0])
    meas[channel] = value
    code, out = wrapper.step(ctl, meas, AT_REST[1])
    range_bit = ("POSITION_RANGE", "PRESSURE_A_RANGE", "PRESSURE_B_RANGE")[channel]
    assert code == CODE["ERR_FAULT"]
    assert out["status"] & BIT["SENSOR_NOT_FINITE"] and out["status"] & BIT[range_bit]
    assert out["u"] == 0.0 and out["enable"] == 0 and all(math.isfinite(v) for v in out.values())
    assert raw_bytes(ctl.state) == before          # the memory is not advanced
    check_step(code, out, ctl, wrapper)


@pytest.mark.parametrize("channel, low, high", [
    (0, LIMITS.position_min, LIMITS.position_max),
    (1, LIMITS.pressure_min, LIMITS.pressure_max),
    (2, LIMITS.pressure_min, LIMITS.pressure_max)])
def test_range_bands_are_inclusive_and_tight(wrapper, channel, low, high):
    """Just inside the band is valid, the next representable value outside is a fault."""
    bit = ("POSITION_RANGE", "PRESSURE_A_RANGE", "PRESSURE_B_RANGE")[channel]
    dtype = np.float32 if wrapper.precision == "float" else np.float64
    for bound, direction in [(low, -np.inf), (high, np.inf)]:
        value = wrapper.real(bound).value        # the bound as the build stores it
        outside = float(np.nextafter(dtype(value), dtype(direction)))
        for probe, expect in [(value, False), (outside, True)]:
            ctl = wrapper.started(X0)
            meas = list(AT_REST[0])
            meas[channel] = probe
            _, out = wrapper.step(ctl, meas, AT_REST[1])
            assert bool(out["status"] & BIT[bit]) == expect, (probe, hex(out["status"]))


def test_position_band_lies_between_the_end_stops_and_the_rails():
    """A reading at or beyond a rail of the transducer is refused; a piston on
    an end stop (deflection 0.1 mm) is not: the band ends halfway into the
    overtravel on each side."""
    low, high = PARAMS.position_sensor_span
    assert low < LIMITS.position_min < -1e-4 and PARAMS.stroke + 1e-4 < LIMITS.position_max < high
    assert LIMITS.position_min == pytest.approx(low + 0.5 * PARAMS.position_overtravel, rel=1e-12)


def test_pressure_band_is_supply_plus_ten_percent_of_the_range():
    """The upper pressure limit: above supply (relief overshoot) but below full scale."""
    assert PARAMS.supply_pressure < LIMITS.pressure_max < PARAMS.pressure_sensor_max
    assert LIMITS.pressure_max == pytest.approx(
        PARAMS.supply_pressure + 0.1 * PARAMS.pressure_sensor_max, rel=1e-12)


def test_recovery_rule(wrapper):
    """After a fault that recovers by itself: RECOVERY_SAMPLES valid samples
    with u = 0 and RECOVERING (the shut-off valve open again), during which the
    observer runs from a restart at the reading; the next sample is the
    controller's own. An invalid sample in between restarts the count."""
    ctl = warmed(wrapper)
    for _ in range(5):
        code, out = wrapper.step(ctl, (math.nan, P_A, P_B), AT_REST[1])
        assert code == CODE["ERR_FAULT"] and out["enable"] == 0
    # piston found a millimetre further (within what it can travel while the valve closes)
    moved = ((X0 + 0.001, P_A, P_B), (X0, 0.0, 0.0))
    for k in range(RECOVERY_SAMPLES):
        if k == 7:       # a glitch restarts the count
            assert wrapper.step(ctl, (X0, math.inf, P_B), AT_REST[1])[0] == CODE["ERR_FAULT"]
        code, out = wrapper.step(ctl, *moved)
        # SATURATED is information about the computed (not sent) sample: the
        # default law's k_p saturates u_unsat on a 10 mm jump
        assert code == CODE["ERR_FAULT"] and out["status"] & ~INFO == BIT["RECOVERING"]
        assert out["u"] == 0.0 and out["enable"] == 1
    for _ in range(7):   # the samples the glitch cost
        assert wrapper.step(ctl, *moved)[1]["status"] & ~INFO == BIT["RECOVERING"]
    code, out = wrapper.step(ctl, *moved)
    assert code == CODE["OK"] and out["status"] & FAULT_MASK == 0 and out["u"] != 0.0


def test_restart_state_is_the_reading_at_rest_holding_the_measured_force(wrapper):
    """The first valid sample after a fault restarts the observer at
    (x_p, 0, -F_L / m_k, 0) and the filter at (x_p, 0): the memory after that
    sample equals one generated controller_step from exactly that state."""
    ctl = warmed(wrapper)
    wrapper.step(ctl, (math.nan, P_A, P_B), AT_REST[1])
    meas, ref = (X0 + 0.002, 2.5e6, 1.0e6), (X0, 0.0, 0.0)
    wrapper.step(ctl, meas, ref)
    force = PARAMS.piston_area * (meas[1] - PARAMS.area_ratio * meas[2])
    restart = initial_state(PARAMS, meas[0])
    restart[2] = -force / PARAMS.moving_mass
    step = wrapper.library.function("controller_step")
    expected = step(meas, ref, restart, params_of(ctl), [1, 1, 0])[1]
    # float: the restart z2 is computed in float by the wrapper (1 float ulp of z2)
    tolerance = 0.0 if wrapper.precision == "double" else 1e-6 * abs(restart[2]) + 1e-12
    assert np.allclose(state_of(ctl), expected, rtol=0, atol=tolerance)


# ---------------------------------------------------------------- maths guards
def test_valve_drop_clamped_and_lie_g_floored_at_the_rails(wrapper, design):
    """p_A at supply and p_B at tank leave no pressure drop for extending:
    xi_3 = xi_4 = 0 (clamped, also for p_A above supply), L_g h_F = 0 and the
    law divides by the floor A_k c_v kappa_A,min sqrt(0.5 bar) instead; the
    generated step's command stays finite and saturates."""
    lie_g = wrapper.library.function("lie_g_h")
    law = wrapper.library.function("linearizing_input")
    lie_f = wrapper.library.function("lie_f_h")
    step = wrapper.library.function("controller_step")
    floor = lie_g_floor(design.model)
    for p_a in (PARAMS.supply_pressure, PARAMS.supply_pressure + 0.05 * PARAMS.pressure_sensor_max):
        x = [X0, 0.0, p_a, PARAMS.tank_pressure]
        assert lie_g(x, 1.0)[0] == 0.0
        v = 1e6                                            # demand force increase [N/s]
        expected = (v - lie_f(x)[0]) / floor
        assert law(x, v)[0] == pytest.approx(expected, rel=1e-6)   # float: rounding of the law
        # 0.2 m short of the reference: k_p e = 2.2 kN > F_L = 1.2 kN, so the law extends
        u, _, _, _, _, u_unsat = step([X0, p_a, PARAMS.tank_pressure], [X0 + 0.2, 0.0, 0.0],
                                      initial_state(PARAMS, X0), DEFAULT_GAINS, [1, 1, 0])
        assert math.isfinite(u_unsat[0]) and u_unsat[0] > 1.0 and u[0] == 1.0


def test_lie_g_floor_value(design):
    """The floor: the A-chamber term at its smallest kappa (piston fully out)
    with the guard's pressure drop, 0.5 bar from the parameter file."""
    kappa_min = PARAMS.bulk_modulus / (PARAMS.dead_volume_a + PARAMS.piston_area * PARAMS.stroke)
    expected = (PARAMS.piston_area * PARAMS.flow_coefficient * kappa_min
                * math.sqrt(PARAMS.min_valve_pressure_drop))
    assert lie_g_floor(design.model) == pytest.approx(expected, rel=1e-12)


def test_observer_states_are_clamped_to_their_bounds(wrapper):
    """A state written just inside its bound that the step pushes beyond is
    clamped and reported (STATE_LIMITED); nothing leaves the bounds."""
    ctl = warmed(wrapper)
    low, high = BOUNDS["z3"]
    ctl.state.z3 = wrapper.real(0.999999 * high).value
    ctl.state.z2 = wrapper.real(0.999 * BOUNDS["z2"][1]).value
    limited = False
    for _ in range(5):
        code, out = wrapper.step(ctl, *AT_REST)
        check_step(code, out, ctl, wrapper)
        limited |= bool(out["status"] & BIT["STATE_LIMITED"])
    assert limited


def test_corrupted_memory_is_replaced(wrapper):
    ctl = warmed(wrapper)
    ctl.state.z1 = math.nan
    code, out = wrapper.step(ctl, *AT_REST)
    assert code == CODE["ERR_FAULT"] and out["status"] & BIT["MEMORY"]
    check_step(code, out, ctl, wrapper)                # the NaN is gone at once


# ---------------------------------------------------------------- parameters
@pytest.mark.parametrize("name, value", [("kp", -1.0), ("k0", 0.0), ("nu", math.nan),
                                         ("F_c0", math.inf), ("F_c0", -0.1), ("mu3", 1e13),
                                         ("mu0", -math.inf)])
def test_bad_parameters_are_refused_and_the_last_valid_set_kept(wrapper, name, value):
    ctl = warmed(wrapper)
    good = wrapper.params(0.9 * DEFAULT_GAINS)
    assert wrapper.set_params(ctl, good) == CODE["OK"]
    values = 0.9 * np.array(DEFAULT_GAINS)
    bad_values = values.copy()
    bad_values[GAIN_NAMES.index(name)] = value
    bad = wrapper.params(bad_values)
    assert wrapper.problems(bad) == 1 << GAIN_NAMES.index(name)
    assert parameter_problems(GAIN_NAMES, bad_values)          # the Python rule agrees
    assert wrapper.set_params(ctl, bad) == CODE["ERR_PARAMS"]
    assert np.array_equal(params_of(ctl), params_of_struct(wrapper, good))
    code, out = wrapper.step(ctl, *AT_REST)
    assert code == CODE["OK"] and out["status"] == BIT["PARAMS_REJECTED"]   # info, not a fault
    assert wrapper.set_params(ctl, good) == CODE["OK"]
    assert wrapper.step(ctl, *AT_REST)[1]["status"] == 0
    # init refuses it too, leaving a running controller untouched
    before = raw_bytes(ctl)
    assert wrapper.init(ctl, bad, X0) == CODE["ERR_PARAMS"] and raw_bytes(ctl) == before


def params_of_struct(wrapper, struct):
    return np.array([getattr(struct, n) for n in GAIN_NAMES])


def test_init_refuses_a_bad_start_position_and_uninitialized_steps_are_safe(wrapper):
    for x_p0 in (math.nan, math.inf, LIMITS.position_max + 0.01):
        ctl = wrapper.controller()
        assert wrapper.init(ctl, None, x_p0) == CODE["ERR_RANGE"]
        code, out = wrapper.step(ctl, *AT_REST)
        assert code == CODE["ERR_NOT_INITIALIZED"] and out["u"] == 0.0
        assert out["status"] == BIT["NOT_INITIALIZED"]


def test_parameters_overwritten_behind_the_setter_are_a_fault(wrapper):
    ctl = warmed(wrapper)
    ctl.params.kv = -5.0
    code, out = wrapper.step(ctl, *AT_REST)
    assert code == CODE["ERR_FAULT"] and out["status"] & BIT["PARAMS_INVALID"]
    assert out["u"] == 0.0


def test_any_change_behind_the_setter_is_a_fault_until_the_setter_is_used(wrapper):
    """The per-step check is a checksum of the accepted set: a valid value
    written directly into ctl->params (kv doubled) is PARAMS_INVALID too,
    and so is a corrupted checksum; hydrosmc_set_params with the same values
    makes the controller compute again."""
    ctl = warmed(wrapper)
    accepted = [getattr(ctl.params, name) for name in GAIN_NAMES]
    ctl.params.kv = 2.0 * ctl.params.kv
    assert wrapper.problems(ctl.params) == 0
    code, out = wrapper.step(ctl, *AT_REST)
    assert code == CODE["ERR_FAULT"] and out["status"] & BIT["PARAMS_INVALID"]
    assert wrapper.set_params(ctl, wrapper.params(accepted)) == CODE["OK"]
    code, out = wrapper.step(ctl, *AT_REST)
    assert not out["status"] & BIT["PARAMS_INVALID"]
    ctl.params_check ^= 1
    code, out = wrapper.step(ctl, *AT_REST)
    assert code == CODE["ERR_FAULT"] and out["status"] & BIT["PARAMS_INVALID"]


def test_null_pointers(wrapper):
    import ctypes
    c = wrapper.c
    ctl = wrapper.started(X0)
    out = wrapper.types["output"]()
    assert c.hydrosmc_step(ctypes.byref(ctl), None, ctypes.byref(out)) == CODE["ERR_NULL"]
    assert out.u == 0.0 and out.status == BIT["EVALUATION"]
    assert c.hydrosmc_step(ctypes.byref(ctl), None, None) == CODE["ERR_NULL"]
    assert c.hydrosmc_init(None, None, X0) == CODE["ERR_NULL"]
    assert c.hydrosmc_set_params(ctypes.byref(ctl), None) == CODE["ERR_NULL"]
    assert c.hydrosmc_params_problems(None) == 0xFFFFFFFF


# ---------------------------------------------------------------- fuzz sample
@settings(max_examples=60, derandomize=True, deadline=None, database=None,
          suppress_health_check=list(HealthCheck))
@given(x_p0=mixed(LIMITS.position_min, LIMITS.position_max),
       actions=st.lists(sample(), min_size=1, max_size=25))
def test_fuzz_sample_double(c_libraries, x_p0, actions):
    """The fuzz properties (wrapper_fuzz.check_step) on a fixed sample: any
    input, finite or not, any parameter change, memory overwritten behind
    the API -- never a non-finite output, |u| <= 1, nothing invalid stored."""
    run_sequence(Wrapper(c_libraries["double"]), x_p0, actions)


@settings(max_examples=40, derandomize=True, deadline=None, database=None,
          suppress_health_check=list(HealthCheck))
@given(x_p0=mixed(LIMITS.position_min, LIMITS.position_max, 32),
       actions=st.lists(sample(32), min_size=1, max_size=25))
def test_fuzz_sample_float(c_libraries, x_p0, actions):
    run_sequence(Wrapper(c_libraries["float"]), x_p0, actions)
