"""The truth plant's actuator faults: the load-holding shut-off valve and a jammed spool.

:func:`sim.plant.build_actuated_step` is the truth step with two more inputs
held over the sample, the shut-off valve's opening and ``spool_free``;
:class:`sim.plant.ShutoffValve` ramps the opening over the truth file's
switching time. The healthy step must be the actuated one at (1, 1), bit
for bit, so the experiments are untouched.
"""
from __future__ import annotations

import numpy as np
import pytest

from sim.plant import (
    ShutoffValve,
    build_actuated_step,
    build_truth_plant,
    equilibrium_state,
)


@pytest.fixture(scope="module")
def actuated(truth):
    return build_actuated_step(truth)


def _run(step, x0, samples: int, u: float, load: float, opening: float, free: float):
    x = np.asarray(x0, dtype=float)
    states = [x]
    for _ in range(samples):
        x = np.asarray(step(x, u, load, opening, free)).ravel()
        states.append(x)
    return np.array(states)


def test_the_open_free_actuated_step_is_the_healthy_step_bit_for_bit(truth, actuated):
    """Opening 1 and a free spool fold away: the same numbers as truth_plant_step."""
    healthy = build_truth_plant(truth).step
    rng = np.random.default_rng(7)
    for _ in range(20):
        x = np.array(equilibrium_state(truth, rng.uniform(0.05, 0.4), rng.uniform(-300, 800)))
        x[1], x[4], x[5] = rng.uniform(-0.3, 0.3), rng.uniform(-1, 1), rng.uniform(-50, 50)
        u = rng.uniform(-1, 1)
        assert np.array_equal(np.asarray(healthy(x, u, 400.0)).ravel(),
                              np.asarray(actuated(x, u, 400.0, 1.0, 1.0)).ravel())


def test_a_closed_shutoff_valve_holds_the_piston_with_the_spool_wide_open(params, truth,
                                                                          actuated):
    """Spool at +1 under a 500 N load: open, the piston runs out; closed, the
    trapped oil holds it: in 1 s it creeps by less than the piston seal's
    leakage K_li (p_A - p_B) can move it through the smaller area."""
    x0 = np.array(equilibrium_state(truth, 0.2, 500.0))
    x0[4] = 1.0                                        # spool already at full opening
    opened = _run(actuated, x0, 200, 1.0, 500.0, 1.0, 1.0)
    closed = _run(actuated, x0, 1000, 1.0, 500.0, 0.0, 1.0)
    assert opened[-1, 0] - x0[0] > 0.05                # 0.2 s open: it runs
    creep = params.leakage_coefficient * (x0[2] - x0[3]) * 1.0 / (
        params.area_ratio * params.piston_area)
    assert 0.0 < abs(closed[-1, 0] - x0[0]) < creep    # 1 s closed: leakage only (0.23 mm)
    assert np.all(np.isfinite(closed))


def test_a_jammed_spool_stays_where_it_is_whatever_the_command(truth, actuated):
    """spool_free = 0: position and velocity of the spool do not change."""
    x0 = np.array(equilibrium_state(truth, 0.2, 100.0))
    x0[4], x0[5] = 0.3, 0.0
    states = _run(actuated, x0, 100, -1.0, 100.0, 1.0, 0.0)
    assert np.all(states[:, 4] == 0.3) and np.all(states[:, 5] == 0.0)
    assert states[-1, 0] > x0[0] + 0.005               # and it keeps extending at 0.3


def test_the_shutoff_valve_strokes_linearly_in_its_switching_time(truth):
    """Closing from open takes switching_time / tau samples of equal steps, and
    reopening the same; the opening never leaves [0, 1]."""
    valve = ShutoffValve(truth)
    steps = round(truth.shutoff_switching_time / truth.sample_time)
    closing = [valve(0) for _ in range(steps + 5)]
    assert closing[steps - 1] == pytest.approx(0.0, abs=1e-12) and closing[-1] == 0.0
    assert np.allclose(np.diff(closing[:steps]), -1.0 / steps)
    opening = [valve(1) for _ in range(steps + 5)]
    assert opening[steps - 1] == pytest.approx(1.0, abs=1e-12) and opening[-1] == 1.0
    assert min(closing + opening) >= 0.0 and max(closing + opening) <= 1.0
