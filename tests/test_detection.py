"""Fault detection of the PLC wrapper, one sample at a time: jump, mass balances,
latching, timing, soft limits and the drive enable (both builds).

Every bound comes from ``codegen.limits.safety_limits`` (derived from the
parameter file); the closed-loop behaviour of each fault class is the
campaign's (tests/test_fault_campaign.py).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from fuzz.wrapper_fuzz import (
    BIT,
    CODE,
    FAULT_MASK,
    LIMITS,
    PARAMS,
    Wrapper,
    check_step,
    state_of,
)

from codegen.safety import BRIDGE_SPACING, RECOVERY_SAMPLES
from support.codegen import PRECISIONS

X0 = 0.5 * PARAMS.stroke
P_B = 0.5 * PARAMS.supply_pressure
P_A = PARAMS.area_ratio * P_B
MEAS = (X0, P_A, P_B)
REF = (X0, 0.0, 0.0)
SHUTOFF = BIT["SENSOR_NOT_FINITE"]     # a fault that recovers by itself, for the timing tests


@pytest.fixture(params=PRECISIONS)
def wrapper(request, c_libraries):
    return Wrapper(c_libraries[request.param])


def running(wrapper, x0=X0, meas=None, samples=30):
    """A controller at rest at x0, past its start-up recovery."""
    meas = (x0, P_A, P_B) if meas is None else meas
    ctl = wrapper.started(x0)
    for _ in range(RECOVERY_SAMPLES + samples):
        code, out = wrapper.step(ctl, meas, (x0, 0.0, 0.0))
    assert code == CODE["OK"] and out["status"] == 0, hex(out["status"])
    return ctl


# ---------------------------------------------------------------- position jump
@pytest.mark.parametrize("x0", [LIMITS.soft_min, X0, LIMITS.soft_max])
def test_the_jump_check_is_armed_everywhere_and_latches(wrapper, x0):
    """Half the jump bound is motion, 1.5 times it a jump: at mid-stroke and
    next to either soft limit (no band near the ends switches it off); the
    jump latches, u = 0 and enable = 0 until hydrosmc_init."""
    ctl = running(wrapper, x0)
    code, out = wrapper.step(ctl, (x0 + 0.5 * LIMITS.jump_bound, P_A, P_B), (x0, 0.0, 0.0))
    assert not out["status"] & BIT["POSITION_JUMP"]
    ctl = running(wrapper, x0)
    code, out = wrapper.step(ctl, (x0 - 1.5 * LIMITS.jump_bound, P_A, P_B), (x0, 0.0, 0.0))
    assert code == CODE["ERR_FAULT"] and out["status"] & BIT["POSITION_JUMP"]
    assert out["u"] == 0.0 and out["enable"] == 0
    latched = out["status"]                      # the balances see the jump too
    for _ in range(5 * RECOVERY_SAMPLES):        # back where it was: still latched
        code, out = wrapper.step(ctl, (x0, P_A, P_B), (x0, 0.0, 0.0))
        assert code == CODE["ERR_FAULT"] and out["status"] == latched
        assert out["u"] == 0.0 and out["enable"] == 0
        check_step(code, out, ctl, wrapper)
    assert wrapper.init(ctl, None, x0) == CODE["OK"]
    code, out = wrapper.step(ctl, (x0, P_A, P_B), (x0, 0.0, 0.0))
    assert out["status"] == BIT["RECOVERING"] and out["enable"] == 1


def test_the_jump_check_runs_on_the_first_sample_of_the_recovery(wrapper):
    """After a dropout the observer restarts at the reading; the very next
    sample is already checked against its prediction."""
    ctl = running(wrapper)
    wrapper.step(ctl, (math.nan, P_A, P_B), REF)
    code, out = wrapper.step(ctl, MEAS, REF)
    assert out["status"] == BIT["RECOVERING"]
    code, out = wrapper.step(ctl, (X0 + 1.5 * LIMITS.jump_bound, P_A, P_B), REF)
    assert out["status"] & BIT["POSITION_JUMP"]


def test_a_reading_back_elsewhere_after_a_dropout_is_a_jump(wrapper):
    """While the reading was lost the piston was held: if it comes back farther
    than the piston can have travelled while the valve closed (restart bound),
    the reading is not where the piston is."""
    for shift, jump in ((0.5 * LIMITS.restart_bound, False), (1.5 * LIMITS.restart_bound, True)):
        ctl = running(wrapper)
        for _ in range(10):
            wrapper.step(ctl, (math.nan, P_A, P_B), REF)
        code, out = wrapper.step(ctl, (X0 + shift, P_A, P_B), REF)
        assert bool(out["status"] & BIT["POSITION_JUMP"]) == jump, hex(out["status"])


# ---------------------------------------------------------------- mass balances
def test_a_frozen_reading_while_the_valve_passes_oil_is_a_mass_balance_fault(wrapper):
    """A reference 1 mm ahead makes the controller open the valve; neither the
    reading nor the pressures move (the piston runs away unseen, the
    transducers stuck): the chambers' balances flag it within 30 ms and the
    fault latches with the shut-off valve closed."""
    ctl = running(wrapper)
    ref = (X0 + 1e-3, 0.0, 0.0)
    samples = 0
    while samples < 200:
        code, out = wrapper.step(ctl, MEAS, ref)
        check_step(code, out, ctl, wrapper)
        samples += 1
        if out["status"] & FAULT_MASK:
            break
    assert out["status"] & (BIT["MASS_BALANCE_A"] | BIT["MASS_BALANCE_B"]), hex(out["status"])
    assert samples <= 30 and out["enable"] == 0 and out["u"] == 0.0


def test_pressures_that_follow_the_flow_are_consistent_with_a_blocked_piston(wrapper):
    """The same kind of command with the piston blocked (an obstacle): the
    pressures change by what the valve's oil compresses, V/E' dp = tau Q of
    the design model (the monitor's own model, integrated here in Python), so
    no balance is violated over 0.3 s of a valve pushing against the block
    (a reference 1 mm ahead: within the jump bound, so it is not held)."""
    ctl = running(wrapper)
    from design.monitor import spool_lag_discrete
    a_d, b_d = spool_lag_discrete(PARAMS)
    spool = np.zeros(2)
    p_a, p_b, u = P_A, P_B, 0.0
    area_b = PARAMS.area_ratio * PARAMS.piston_area
    volume_a = PARAMS.dead_volume_a + PARAMS.piston_area * X0
    volume_b = PARAMS.dead_volume_b + area_b * (PARAMS.stroke - X0)
    opened = 0.0
    for _ in range(300):
        following = a_d @ spool + b_d * u
        opening = 0.5 * (spool[0] + following[0])
        spool = following
        drop_a = (PARAMS.supply_pressure - p_a) if opening >= 0 else (p_a - PARAMS.tank_pressure)
        drop_b = (p_b - PARAMS.tank_pressure) if opening >= 0 else (PARAMS.supply_pressure - p_b)
        tau_q = PARAMS.sample_time * PARAMS.flow_coefficient * opening
        p_a += PARAMS.bulk_modulus / volume_a * tau_q * math.sqrt(max(drop_a, 0.0))
        p_b -= PARAMS.bulk_modulus / volume_b * tau_q * math.sqrt(max(drop_b, 0.0))
        code, out = wrapper.step(ctl, (X0, p_a, p_b), (X0 + 1e-3, 0.0, 0.0))
        assert not out["status"] & FAULT_MASK, hex(out["status"])
        u = out["u"]
        opened = max(opened, abs(u))
    assert opened > 0.01                       # the valve really was opened against the block


@pytest.mark.parametrize("channel, bit", [(1, "MASS_BALANCE_A"), (2, "MASS_BALANCE_B")])
def test_a_pressure_step_at_rest_is_flagged_by_its_chamber_alone(wrapper, channel, bit):
    """At rest, a pressure reading that jumps by 5 bar: no oil flowed, the
    piston did not move, so the chamber's compression is unexplained; only
    that chamber's bit is set (the other balance holds)."""
    ctl = running(wrapper)
    meas = list(MEAS)
    meas[channel] += 5e5
    code, out = wrapper.step(ctl, meas, REF)
    other = "MASS_BALANCE_B" if bit == "MASS_BALANCE_A" else "MASS_BALANCE_A"
    assert out["status"] & BIT[bit] and not out["status"] & BIT[other]
    assert code == CODE["ERR_FAULT"] and out["enable"] == 0


def test_a_corrupted_sum_of_the_monitor_is_memory_not_a_blind_monitor(wrapper):
    """A huge value written into a leaky sum of the allowances would make the
    threshold huge (detection off): the wrapper reports MEMORY instead."""
    ctl = running(wrapper)
    ctl.flow_sum_A = wrapper.real(1e6).value
    code, out = wrapper.step(ctl, MEAS, REF)
    assert out["status"] & BIT["MEMORY"] and code == CODE["ERR_FAULT"]
    check_step(code, out, ctl, wrapper)


# ---------------------------------------------------------------- timing
def test_one_missed_cycle_is_bridged_and_the_second_soon_after_is_a_fault(wrapper):
    """Counter +2 once: CYCLE_BRIDGED (warning, u computed, the observer stepped
    over both samples); +2 again within BRIDGE_SPACING cycles: TIMING, the
    shut-off valve closed; RECOVERY_SAMPLES on-time cycles later control resumes."""
    ctl = running(wrapper, samples=BRIDGE_SPACING)
    code, out = wrapper.step(ctl, MEAS, REF, cycle=ctl.last_cycle + 2)
    assert code == CODE["OK"] and out["status"] == BIT["CYCLE_BRIDGED"] and out["enable"] == 1
    code, out = wrapper.step(ctl, MEAS, REF, cycle=ctl.last_cycle + 2)
    assert code == CODE["ERR_FAULT"] and out["status"] & BIT["TIMING"] and out["enable"] == 0
    for _ in range(RECOVERY_SAMPLES):
        code, out = wrapper.step(ctl, MEAS, REF)
        assert out["status"] == BIT["RECOVERING"] and out["u"] == 0.0
    code, out = wrapper.step(ctl, MEAS, REF)
    assert code == CODE["OK"] and out["status"] == 0


@pytest.mark.parametrize("advance", [0, 3, 2 ** 31, 2 ** 32 - 1])
def test_a_repeated_late_or_backwards_counter_is_a_timing_fault(wrapper, advance):
    """The same cycle twice, three cycles on, half the counter range, one back."""
    ctl = running(wrapper, samples=BRIDGE_SPACING)
    code, out = wrapper.step(ctl, MEAS, REF, cycle=ctl.last_cycle + advance)
    assert code == CODE["ERR_FAULT"] and out["status"] & BIT["TIMING"] and out["enable"] == 0


def test_the_counter_may_wrap(wrapper):
    """2^32 - 1 -> 0 is one cycle on."""
    ctl = wrapper.started(X0)
    code, out = wrapper.step(ctl, MEAS, REF, cycle=2 ** 32 - 1)
    code, out = wrapper.step(ctl, MEAS, REF, cycle=0)
    assert not out["status"] & BIT["TIMING"]


# ---------------------------------------------------------------- soft limits
@pytest.mark.parametrize("x_d", [LIMITS.soft_max + 1e-4, PARAMS.stroke, PARAMS.stroke + 0.05,
                                 LIMITS.soft_min - 1e-4, 0.0, -0.05, math.nan, math.inf])
def test_a_reference_beyond_the_soft_limits_is_refused_and_the_piston_held(wrapper, x_d):
    """A reference outside the band (at or beyond an end included) or not
    finite: REFERENCE, u = 0 (the valve locks the piston where it is, the
    shut-off valve stays open), never a drive towards it; the observer runs on."""
    edge = LIMITS.soft_max if not (x_d < X0) else LIMITS.soft_min
    start = edge - math.copysign(0.5 * LIMITS.jump_bound, edge - X0)
    ctl, twin = running(wrapper, start), running(wrapper, start)
    code, out = wrapper.step(ctl, (start, P_A, P_B), (x_d, 0.0, 0.0))
    assert code == CODE["ERR_FAULT"] and out["status"] == BIT["REFERENCE"]
    assert out["u"] == 0.0 and out["enable"] == 1
    assert ctl.ref_holding == 1 and ctl.ref_hold == wrapper.real(start).value
    wrapper.step(twin, (start, P_A, P_B), (start, 0.0, 0.0))    # a valid reference instead
    assert state_of(ctl).tolist() == state_of(twin).tolist()   # the observer ran the same


def test_a_reference_that_cannot_stop_before_the_soft_limit_is_held(wrapper):
    """Inside the band but moving towards its edge faster than it can stop at
    the soft-limit deceleration v_max^2 / margin: held. The same speed away
    from the edge, or towards it from far enough, is accepted."""
    distance = 0.2 * PARAMS.soft_limit_margin
    x_d = LIMITS.soft_max - distance
    speed = math.sqrt(2.0 * distance / LIMITS.soft_stop_factor)      # would stop 2 x distance on
    for velocity, held in ((speed, True), (-speed, False), (0.5 * speed, False)):
        ctl = running(wrapper, x_d)
        code, out = wrapper.step(ctl, (x_d, P_A, P_B), (x_d, velocity, 0.0))
        assert bool(out["status"] & BIT["REFERENCE"]) == held, (velocity, hex(out["status"]))


def test_a_held_reference_is_taken_again_only_near_the_held_position(wrapper):
    """A reference that jumped is refused; a valid one far from the held
    piston is not taken (no step back into motion); one within the jump bound
    of it is, once it is also continuous (the sample after the jump back is
    still a jump from the one before)."""
    ctl = running(wrapper)
    far = X0 + 0.05
    assert wrapper.step(ctl, MEAS, (far, 0.0, 0.0))[1]["status"] == BIT["REFERENCE"]
    assert wrapper.step(ctl, MEAS, (far, 0.0, 0.0))[1]["status"] == BIT["REFERENCE"]
    near = (X0 + 0.5 * LIMITS.jump_bound, 0.0, 0.0)
    assert wrapper.step(ctl, MEAS, near)[1]["status"] == BIT["REFERENCE"]
    code, out = wrapper.step(ctl, MEAS, near)
    assert code == CODE["OK"] and out["status"] == 0 and ctl.ref_holding == 0


def test_a_corrupted_held_reference_is_memory(wrapper):
    """The held position must be a valid position (the structs are public)."""
    ctl = running(wrapper)
    wrapper.step(ctl, MEAS, (math.nan, 0.0, 0.0))
    ctl.ref_hold = wrapper.real(LIMITS.position_max + 0.01).value
    code, out = wrapper.step(ctl, MEAS, REF)
    assert out["status"] & BIT["MEMORY"]
    check_step(code, out, ctl, wrapper)
