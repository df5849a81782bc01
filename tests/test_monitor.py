"""The fault monitor's model (design/monitor.py) and the wrapper's hand-written C of it.

The C evaluates the spool lag and both chambers' mass balances itself
(templates/hydrosmc_monitor.c.in); here one sample of it, read back from the
controller's leaky sums started at zero, is compared with the symbolic
:func:`design.monitor.chamber_balance_function` on random readings, and the
long chamber-sum balance with :func:`design.monitor.drift_sums` and with its
derived detectable drift.
"""
from __future__ import annotations

import numpy as np
import pytest
from fuzz.wrapper_fuzz import PARAMS, Wrapper, healthy_sample

from codegen.limits import safety_limits
from codegen.safety import RECOVERY_SAMPLES, STATUS_BITS
from design.monitor import DRIFT_FIELDS, chamber_balance_function, drift_sums, spool_lag_discrete
from support.codegen import PRECISIONS

X0 = 0.5 * PARAMS.stroke
LIMITS = safety_limits(PARAMS)
STATUS_BIT = {name: 1 << bit for name, (bit, _, _) in STATUS_BITS.items()}
FAULT_BITS = sum(1 << bit for bit, kind, _ in STATUS_BITS.values() if kind == "fault")
RECOVERING_BIT = STATUS_BIT["RECOVERING"]


def test_the_discrete_spool_lag_is_the_held_input_response(params):
    """A_d, b_d against RK4 with 2000 substeps of s'' = w^2 (u - s) - 2 z w s'
    over one sample, u held: equal to 1e-12 (RK4's error at that step)."""
    a_d, b_d = spool_lag_discrete(params)
    omega, zeta, tau = (params.valve_natural_frequency, params.valve_damping_ratio,
                        params.sample_time)

    def rhs(state, u):
        return np.array([state[1], omega ** 2 * (u - state[0]) - 2 * zeta * omega * state[1]])

    rng = np.random.default_rng(3)
    for _ in range(5):
        state, u = rng.uniform(-1, 1, 2) * [1.0, omega], rng.uniform(-1, 1)
        x, h = state.copy(), tau / 2000
        for _ in range(2000):
            k1 = rhs(x, u)
            k2 = rhs(x + h / 2 * k1, u)
            k3 = rhs(x + h / 2 * k2, u)
            k4 = rhs(x + h * k3, u)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        np.testing.assert_allclose(a_d @ state + b_d * u, x, rtol=0, atol=1e-12 * omega)


@pytest.mark.parametrize("precision", PRECISIONS)
def test_the_c_monitor_is_the_design_model(precision, c_libraries):
    """One sample of the C's mass balances equals the symbolic residuals, flow
    and compression parts and the spool model's next state (double: to 1e-12
    relative, the C folds V/(E' A) into two constants; float: to its rounding)."""
    wrapper = Wrapper(c_libraries[precision])
    balance = chamber_balance_function(PARAMS)
    a_d, b_d = spool_lag_discrete(PARAMS)
    rtol = 1e-12 if precision == "double" else 2e-6
    rng = np.random.default_rng(11)
    for _ in range(40):
        ctl = wrapper.started(X0)
        for _ in range(RECOVERY_SAMPLES + 5):
            wrapper.step(ctl, (X0, 2e6, 3e6), (X0, 0.0, 0.0))
        previous = np.array([rng.uniform(0.05, 0.42), rng.uniform(1e5, 5.9e6),
                             rng.uniform(1e5, 5.9e6)])
        meas = previous + [rng.uniform(-5e-4, 5e-4), rng.uniform(-3e5, 3e5),
                           rng.uniform(-3e5, 3e5)]
        spool, rate, u = rng.uniform(-1, 1), rng.uniform(-300, 300), rng.uniform(-1, 1)
        real = wrapper.real
        previous = np.array([real(v).value for v in previous])
        meas = np.array([real(v).value for v in meas])
        spool, rate, u = real(spool).value, real(rate).value, real(u).value
        ctl.last_x_p, ctl.last_p_A, ctl.last_p_B = previous
        ctl.spool, ctl.spool_rate, ctl.last_u = spool, rate, u
        ctl.state.z0 = meas[0]                       # no jump: only the balances are compared
        for name in ("balance_A", "balance_B", "flow_sum_A", "flow_sum_B", "compression_A",
                     "compression_B"):
            setattr(ctl, name, 0.0)
        wrapper.step(ctl, meas, (X0, 0.0, 0.0))
        following = a_d @ [spool, rate] + b_d * u
        e_a, e_b, f_a, f_b, c_a, c_b, _, _ = (float(v) for v in balance(
            previous, meas, 0.5 * (spool + following[0])))
        got = [ctl.balance_A, ctl.balance_B, ctl.flow_sum_A, ctl.flow_sum_B, ctl.compression_A,
               ctl.compression_B]
        scale = max(abs(v) for v in (e_a, e_b, f_a, f_b, c_a, c_b)) + 1e-9
        np.testing.assert_allclose(got, [e_a, e_b, f_a, f_b, c_a, c_b], rtol=0,
                                   atol=rtol * scale * 10)
        np.testing.assert_allclose([ctl.spool, ctl.spool_rate], following, rtol=rtol * 10,
                                   atol=rtol * 10)


def _held_piston_readings(wrapper, steps, drift_rate=0.0, seed=5):
    """A piston at rest at X0 holding a load (the fuzz's healthy sample), each
    reading with one standard deviation of its sensor noise (seeded), p_A
    drifting at ``drift_rate`` [Pa/s] from the first sample on."""
    rng = np.random.default_rng(seed)
    (x, p_a, p_b), ref = healthy_sample(X0)
    tau = PARAMS.sample_time
    for k in range(steps):
        noise = rng.standard_normal(3) * [PARAMS.position_noise_rms, PARAMS.pressure_noise_rms,
                                          PARAMS.pressure_noise_rms]
        meas = np.array([x, p_a + drift_rate * k * tau, p_b]) + noise
        yield np.array([wrapper.real(v).value for v in meas]), ref


@pytest.mark.parametrize("precision", PRECISIONS)
def test_the_c_chamber_sum_balance_is_the_design_model(precision, c_libraries):
    """Three blocks and a part of the long chamber-sum balance of the C (its
    drift_* memory) equal design.monitor.drift_sums over the same samples, the
    per-sample terms from chamber_balance_function (double: to 1e-9 of the
    largest term summed, float: to its rounding over a block's sums)."""
    wrapper = Wrapper(c_libraries[precision])
    limits = LIMITS
    balance = chamber_balance_function(PARAMS)
    a_d, b_d = spool_lag_discrete(PARAMS)
    ctl = wrapper.started(X0)
    samples = limits.drift_samples
    steps = RECOVERY_SAMPLES + 3 * samples + samples // 2
    rows, previous = [], None
    for k, (meas, ref) in enumerate(_held_piston_readings(wrapper, steps)):
        spool, rate, u = ctl.spool, ctl.spool_rate, ctl.last_u
        code, out = wrapper.step(ctl, meas, ref)
        assert out["status"] & FAULT_BITS == (0 if k >= RECOVERY_SAMPLES + 1 else out["status"]
                                              & FAULT_BITS & RECOVERING_BIT)
        if previous is not None:     # the first step restarts the monitor at its reading
            following = a_d @ [spool, rate] + b_d * u
            rows.append([float(v) for v in balance(previous, meas, 0.5 * (spool + following[0]))])
        previous = meas
    terms = {name: np.array([r[i] for r in rows]) for i, name in enumerate(
        ("e_A", "e_B", "f_A", "f_B", "c_A", "c_B", "g_A", "g_B"))}
    memory, blocks = drift_sums(terms, PARAMS.area_ratio, limits.leak, limits.drift_leak,
                                samples, limits.edge_scale)
    assert len(blocks) == 3 and ctl.drift_count == memory["drift_count"] == len(rows) - 3 * samples
    scale = max(np.max(np.abs(v)) for v in terms.values() if v is not terms["g_A"]
                and v is not terms["g_B"]) * len(rows)
    atol = scale * (1e-9 if precision == "double" else 1e-5)
    for name in DRIFT_FIELDS[1:]:
        assert getattr(ctl, name) == pytest.approx(memory[name], abs=atol), name


def _detectable_rate():
    """The slowest p_A drift [Pa/s] the long chamber-sum balance flags on a
    piston at rest at X0 with a closed valve (docs/safety.md): its compression
    g_A d times the sum of the weights, less the compliance tolerance's share,
    equals the noise floor."""
    lim = LIMITS
    g_a = lim.compliance_a0 + lim.compliance_x * X0
    weights = ((1 - lim.leak ** lim.drift_samples) / (1 - lim.leak) / (1 - lim.drift_leak)
               * PARAMS.sample_time)                               # [s]
    return lim.drift_floor / ((1 - lim.compliance_tolerance) * g_a * weights)


@pytest.mark.parametrize(("factor", "flagged"), [(2.0, True), (0.5, False)])
def test_a_drift_above_the_detectable_rate_is_flagged_by_the_chamber_sum(factor, flagged,
                                                                         c_libraries):
    """A p_A reading drifting at twice the derived detectable rate on a piston
    held with the valve closed (a reference far from it: the wrapper holds the
    piston with u = 0 and keeps monitoring) is flagged by the long chamber-sum
    balance (both chamber bits: the sum cannot tell which) within 3 s; at half
    of it no balance is flagged in 5 s (the sensor noise alone, seeded, stays
    under the floor)."""
    wrapper = Wrapper(c_libraries["double"])
    ctl = wrapper.started(X0)
    rate = factor * _detectable_rate()
    steps = int(round((3.0 if flagged else 5.0) / PARAMS.sample_time))
    both = STATUS_BIT["MASS_BALANCE_A"] | STATUS_BIT["MASS_BALANCE_B"]
    far = (X0 + 0.2 * PARAMS.stroke, 0.0, 0.0)
    first = None
    for meas, _ in _held_piston_readings(wrapper, steps, rate):
        _, out = wrapper.step(ctl, meas, far)
        assert out["u"] == 0.0
        if out["status"] & both:
            first = out["status"]
            break
    assert (first is not None) == flagged, (rate, first)
    if flagged:
        assert first & both == both, bin(first)
