"""The fault monitor's model (design/monitor.py) and the wrapper's hand-written C of it.

The C evaluates the spool lag and both chambers' mass balances itself
(templates/hydrosmc_monitor.c.in); here one sample of it, read back from the
controller's leaky sums started at zero, is compared with the symbolic
:func:`design.monitor.chamber_balance_function` on random readings.
"""
from __future__ import annotations

import numpy as np
import pytest
from fuzz.wrapper_fuzz import PARAMS, Wrapper

from codegen.safety import RECOVERY_SAMPLES
from design.monitor import chamber_balance_function, spool_lag_discrete
from support.codegen import PRECISIONS

X0 = 0.5 * PARAMS.stroke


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
