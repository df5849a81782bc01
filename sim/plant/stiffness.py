"""The truth plant's stiffest mode, from its Jacobian: what bounds the RK4 substep.

The classic RK4 step multiplies a linear mode ``exp(lambda t)`` by
``R(h lambda) = 1 + z + z^2/2 + z^3/6 + z^4/24`` per step; it is stable for
``|R| <= 1`` (on the real axis down to ``h lambda = -2.785``). The truth
file's check asks for ``h |lambda| <= 2`` for every eigenvalue: there
``R(-2) = 1/3``, so even the stiffest mode is still damped threefold per
step, whereas at -2.5 it keeps 0.65 and at -2.785 all of it -- a mode that
barely decays rings around its equilibrium, and the step map can get a
spurious fixed point (found once on an end stop: a piston "at rest" at
1 mm/s).

The eigenvalues are those of the Jacobian ``d truth_rhs / d x_truth`` (7x7,
CasADi, exact) at the corners of the operating envelope where the stiff
effects act together:

* position: on each end stop at the deepest static penetration
  ``A_k p_s / k`` (the full hydraulic push) and at first contact, and at
  mid-stroke; the smallest chamber volumes are at the stops;
* velocity: at rest (friction regularization at its steepest), and at the
  valve's no-load speeds ``c_v sqrt(p_s) / A`` out and in (an impact: the
  Hunt-Crossley spring ``k + c d'``; a chamber emptying fast);
* each chamber just above empty (the air-release guard at its steepest) or
  just above the relief's cracking pressure (relief open and the feeding
  orifice in its linear region, ``dp ~ 0``);
* the spool at either travel limit (metering edges fully open).

The check is an upper bound over these states, not an estimate along one
trajectory: the piston may never visit some of the combinations.

The stick band's rate ``r = (nu + F_s / v_eps) / m_k`` (:func:`stick_rate`)
sets the stick-slide scheme's steps while the piston sticks
(:func:`stick_substeps_for`), where only stability is needed: it bounds the
stuck piston's eigenvalues.

The same stiffest mode bounds the substeps from above. More substeps make the plant
more accurate only while the integration error is something the controller
could see; it sees the plant through the ADC. RK4's local error on a mode
is ``|exp(z) - R(z)| ~ |z|^5 / 120`` relative (``z = h lambda``), so over one
sample (``tau |lambda| / |z|`` steps) the stiffest mode is off by
``tau |lambda| |z|^4 / 120`` of its amplitude, at most the full scale. At
``|z| <= z_adc = (120 * 2^-bits / (tau |lambda|))^(1/4)`` that is below one
ADC step (``2^-bits`` of the full scale) even for the stiffest mode, so a
finer step cannot change a reading by more than the quantizer's rounding:
``substeps <= ceil(tau |lambda| / z_adc)``. For the bench (16 bits,
|lambda| = 1.77e4 1/s) that is 175, against 9 needed and 12 used; the
truth step costs ~580 instructions per substep, unrolled into its
function and its C, so the bound also keeps a typo like ``substeps =
1000000000`` from building a graph that never finishes.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from design.parameters import ParameterError

from .equations import N_TRUTH, truth_rhs_expr
from .parameters import TruthParams

#: h |lambda| allowed for the stiffest eigenvalue (see the module docstring).
MAX_STEP_EIGENVALUE = 2.0
#: 1/120: RK4's local error on a linear mode, ``exp(z) - R(z) = z^5/120 + O(z^6)``,
#: as the reciprocal (the substeps' upper bound, module docstring).
RK4_ERROR_CONSTANT = 120.0
#: h |lambda| the plant chooses for its stiffest eigenvalue: accuracy, not only
#: stability. Measured on experiment 1 (the default controller's valve command
#: replayed open loop, RK4 against CVODES): the error peaks where the piston
#: breaks away from the stick band, and it is within the tests' bound (1e-8 m,
#: 20 Pa) below h |lambda| = 1.4 with the shipped friction (12 substeps, 1.47:
#: 20.3 Pa) and below 1.2 with twice it (24 substeps: 6.3e-9 m, 17.6 Pa); RK4's
#: error falls with (h |lambda|)^4 (docs/simulator.md, "Integration").
ACCURATE_STEP_EIGENVALUE = 1.2
#: h * stick rate allowed for the RK4 substeps (:func:`stick_rate`, the stuck
#: piston's fastest mode, 1.06e4 1/s on the bench): the accuracy where the piston
#: breaks away, which the stiffest mode (on a stop) does not see. Measured on
#: experiment 1 (the default controller's valve command replayed open loop, RK4
#: against CVODES, ``python -m reports.break_away_study``), the break-away error
#: is one function of h * stick rate at friction x1 and x2 (x1: 0.70 -> 9.4 Pa,
#: 0.88 -> 22.6 Pa; x2: 0.73 -> 8.9 Pa, 0.84 -> 19.1 Pa), falling with its 4th power, and
#: reaches the tests' 20 Pa near 0.85: 0.75 keeps it near 12 Pa.
STICK_STEP_EIGENVALUE = 0.75
#: stick-slide's stick steps: h * stick rate at most this (RK4 is stable to 2.785 and
#: still damps the mode 2.4x per step at 2.2, R(-2.2) = 0.42; the stuck piston's
#: velocity is slaved to the forces, so this mode barely moves and only needs to be
#: damped). Experiment 1 at friction x1 against CVODES: 6 steps (h * rate = 1.76)
#: 2.8e-9 m and 6.1 Pa, 5 (2.11) 3.3e-9 m and 6.4 Pa (tests/test_truth_plant.py).
STICK_STABLE_STEP_EIGENVALUE = 2.2
#: ... and at least this many (h = 167 us), for what the stick rate does not see:
#: without friction experiment 1 was 2.6e-8 m and 68 Pa off CVODES at 4, 4.8e-9 m
#: and 12.9 Pa at 6 (tests/test_truth_plant.py; the shipped friction needs 6 anyway).
STICK_MIN_SUBSTEPS = 6
#: ... and this many where the friction damps the oil column beyond critical
#: (h = 200 us for the spool, 500 rad/s, and the pressures): at half the friction 3
#: steps (its stick rate's count) were 1.2e-8 m off CVODES on experiment 1.
STICK_OVERDAMPED_MIN_SUBSTEPS = 5
#: First contact, as a share of the deepest static penetration (inside the
#: contact, where the Hunt-Crossley force is differentiable).
TOUCH_FRACTION = 1e-3


@dataclass(frozen=True)
class StiffestMode:
    """The eigenvalue of largest magnitude over the envelope's corners."""

    magnitude: float        #: |lambda| [1/s]
    eigenvalue: complex     #: lambda [1/s]
    state: tuple            #: x_truth where it occurs (7 values, SI)

    def describe(self) -> str:
        x_p, v_p, p_a, p_b, x_s = self.state[:5]
        return (f"lambda = {self.eigenvalue.real:.4g}{self.eigenvalue.imag:+.4g}j 1/s at "
                f"x_p = {x_p:.6g} m, v_p = {v_p:.3g} m/s, p_A = {p_a:.4g} Pa, "
                f"p_B = {p_b:.4g} Pa, x_spool = {x_s:.3g}")


def corner_states(truth: TruthParams) -> np.ndarray:
    """(7, n) truth states at the corners listed in the module docstring."""
    plant = truth.plant
    deepest = plant.max_piston_force / truth.stop_stiffness
    touch = TOUCH_FRACTION * deepest
    positions = (-deepest, -touch, 0.5 * plant.stroke, plant.stroke + touch,
                 plant.stroke + deepest)
    full_opening = plant.flow_coefficient * np.sqrt(plant.supply_pressure)
    extend_speed = full_opening / plant.piston_area
    retract_speed = full_opening / (plant.area_ratio * plant.piston_area)
    velocities = (0.0, extend_speed, -retract_speed)
    # 1 Pa above empty; just above cracking (relative 1e-9: beyond the kink)
    pressures = (plant.tank_pressure + 1.0, truth.relief_cracking_pressure * (1 + 1e-9))
    spools = (-truth.spool_travel_limit, truth.spool_travel_limit)
    corners = [(x_p, v_p, p_a, p_b, x_s, 0.0, 0.0) for x_p, v_p, p_a, p_b, x_s
               in itertools.product(positions, velocities, pressures, pressures, spools)]
    return np.array(corners).T


def stiffest_mode(truth: TruthParams) -> StiffestMode:
    """Largest-magnitude eigenvalue of the truth rhs Jacobian over :func:`corner_states`."""
    x, u, f_ref = ca.SX.sym("x", N_TRUTH), ca.SX.sym("u"), ca.SX.sym("F_load_ref")
    jacobian = ca.Function("truth_jacobian", [x, u, f_ref],
                           [ca.jacobian(truth_rhs_expr(truth, x, u, f_ref), x)])
    states = corner_states(truth)
    count = states.shape[1]
    # u = spool position: the spool at rest at its corner
    blocks = np.asarray(jacobian.map(count)(states, states[4], np.zeros(count)))
    best: StiffestMode | None = None
    for i in range(count):
        values = np.linalg.eigvals(blocks[:, i * N_TRUTH:(i + 1) * N_TRUTH])
        k = int(np.argmax(np.abs(values)))
        if best is None or abs(values[k]) > best.magnitude:
            best = StiffestMode(float(abs(values[k])), complex(values[k]),
                                tuple(float(v) for v in states[:, i]))
    if best is None:
        raise ValueError("no corner states to search")
    return best


def stick_rate_of(viscous: float, coulomb: float, static_ratio: float,
                  smoothing_velocity: float, mass: float) -> float:
    """The stick band's rate ``(nu + F_s / v_eps) / m_k`` [1/s] (``F_s = ratio F_c``).

    ``-d accel / d v`` at rest: the friction's slope in the stick band over the
    moving mass; the stuck piston's eigenvalue is at most this in magnitude (the
    oil columns' stiffness k pulls the fast root of ``m s^2 + c s + k`` below c/m).
    """
    return (viscous + coulomb * static_ratio / smoothing_velocity) / mass


def stick_rate(truth: TruthParams) -> float:
    """:func:`stick_rate_of` of a numeric ``truth`` (with its mismatch) [1/s]."""
    plant = truth.plant
    return stick_rate_of(plant.friction_viscous, plant.friction_coulomb,
                         truth.static_to_coulomb_ratio, truth.smoothing_velocity,
                         plant.moving_mass)


def oil_column_rate_of(bulk_modulus: float, area: float, ratio: float, stroke: float,
                       dead_a: float, dead_b: float, mass: float) -> float:
    """The oil column's natural frequency [rad/s], at the stiffer end of the stroke.

    ``sqrt(E' A^2 (1/V_A + alpha^2/V_B) / m_k)`` with the chamber volumes of
    :func:`design.model.chamber_volume_a` and ``_b`` at x_p = 0 and at the stroke.
    """
    def column(x_p: float) -> float:
        volume_a = dead_a + area * x_p
        volume_b = dead_b + ratio * area * (stroke - x_p)
        return bulk_modulus * area * area * (1 / volume_a + ratio * ratio / volume_b) / mass
    return math.sqrt(max(column(0.0), column(stroke)))


def stick_substeps_for(sample_time: float, rate: float, oil_rate: float,
                       band_slope_share: float) -> int:
    """stick-slide's RK4 steps per sample while the piston sticks.

    ``ceil(tau rate / STICK_STABLE_STEP_EIGENVALUE)`` (the stuck piston's fast mode
    needs stability only), at least :data:`STICK_OVERDAMPED_MIN_SUBSTEPS` where
    the friction damps the oil column beyond critical even at the stick
    branch's edge (``band_slope_share * rate > 2 oil_rate``, ``band_slope_share``
    the friction's slope there over its slope at rest: the stuck piston has no
    oscillation to resolve), else at least :data:`STICK_MIN_SUBSTEPS` (little or
    no friction: the oil column rings).
    """
    stable = math.ceil(sample_time * rate / STICK_STABLE_STEP_EIGENVALUE)
    if band_slope_share * rate > 2.0 * oil_rate:
        return max(STICK_OVERDAMPED_MIN_SUBSTEPS, stable)
    return max(STICK_MIN_SUBSTEPS, stable)


def most_substeps(truth: TruthParams, mode: StiffestMode | None = None) -> int:
    """Most substeps that can still change a sensor reading (module docstring).

    ``ceil(tau |lambda| / z_adc)`` with ``z_adc = (120 * 2^-bits / (tau |lambda|))^(1/4)``,
    and at least one.
    """
    mode = stiffest_mode(truth) if mode is None else mode
    stiffness = truth.sample_time * mode.magnitude            # tau |lambda|, > 0
    step = (RK4_ERROR_CONSTANT * 2.0 ** -truth.adc_bits / stiffness) ** 0.25
    return max(1, math.ceil(stiffness / step))


def required_substeps(truth: TruthParams, mode: StiffestMode | None = None,
                      limit: float = MAX_STEP_EIGENVALUE) -> int:
    """Fewest RK4 steps per sample with ``h |lambda| <= limit``.

    ``lambda`` is the stiffest eigenvalue over the envelope's corners
    (:func:`stiffest_mode`, computed unless ``mode`` is given): the friction
    regularization at rest (its slope F_s / v_eps grows with the friction and
    shrinks with the stick band), end-stop contact, orifice, relief and air
    release at their steepest. ``limit`` is :data:`MAX_STEP_EIGENVALUE` for
    stability (the module docstring says why 2) or
    :data:`ACCURATE_STEP_EIGENVALUE` for accuracy.
    """
    mode = stiffest_mode(truth) if mode is None else mode
    return max(1, math.ceil(truth.sample_time * mode.magnitude / limit))


def check_substeps(truth: TruthParams, key: str = "integration.substeps",
                   mode: StiffestMode | None = None) -> None:
    """Raise :class:`ParameterError` unless ``truth.substeps`` resolves the stiffest mode.

    The substep must satisfy ``h |lambda| <= MAX_STEP_EIGENVALUE`` for every
    eigenvalue of the rhs Jacobian over the envelope's corners (friction
    regularization at rest, end-stop contact, orifice, relief and air release
    at their steepest; the module docstring says why 2), and there must be
    no more substeps than :func:`most_substeps` (beyond it the readings
    cannot change; a huge count would only never finish building). For an
    explicit substep count (:meth:`TruthParams.with_overrides`); the
    automatic choice (:func:`resolve_substeps`) always resolves it.
    """
    if truth.substeps is None:
        raise ValueError("check_substeps needs an explicit count (resolve_substeps chooses one)")
    mode = stiffest_mode(truth) if mode is None else mode
    if not math.isfinite(mode.magnitude):
        raise ParameterError(
            f"{truth.source}: the plant's stiffest mode is not finite ({mode.describe()}): "
            f"its parameters overflow the simulation")
    most = most_substeps(truth, mode)
    if truth.substeps > most:
        raise ParameterError(
            f"{truth.source}: {key} = {truth.substeps} is too many: above "
            f"{most} even the stiffest mode ({mode.describe()}) is integrated to within one "
            f"step of the {truth.adc_bits}-bit ADC per sample, so more cannot change what the "
            f"sensors report, only the cost (sim/plant/stiffness.py)")
    if truth.substep * mode.magnitude > MAX_STEP_EIGENVALUE:
        raise ParameterError(
            f"{truth.source}: substeps = {truth.substeps} is too few: h*|lambda| = "
            f"{truth.substep * mode.magnitude:.2f} exceeds {MAX_STEP_EIGENVALUE} for the "
            f"stiffest mode, {mode.describe()} (RK4 is stable up to 2.78 on the real axis; "
            f"at 2 it still damps that mode threefold per step; leave substeps to the "
            f"plant: it needs {required_substeps(truth, mode)})")


def resolve_substeps(truth: TruthParams) -> TruthParams:
    """``truth`` with its substeps chosen from its stiffest mode, within the accuracy bound.

    ``max(min_substeps, required_substeps(..., ACCURATE_STEP_EIGENVALUE),
    ceil(tau stick_rate / STICK_STEP_EIGENVALUE))``: the stiffest mode
    (more friction, a narrower stick band, stiffer stops) sets the step for
    accuracy, which also keeps it stable (1.2 < 2), and the stick rate for
    the break-away (:func:`stick_rate`, closed form; it decides from about
    1.1 times the bench's friction on);
    ``integration.min_substeps`` is the floor for what the stiffest mode does
    not see (the oil column, ~1e3 rad/s, in a plant without friction). The
    integration tests of tests/test_truth_plant.py measure both. An explicit
    ``substeps`` is kept and checked for stability (:func:`check_substeps`).
    """
    if truth.substeps is not None:
        check_substeps(truth)
        return truth
    mode = stiffest_mode(truth)             # once: a campaign resolves every run's plant
    accurate = required_substeps(truth, mode, limit=ACCURATE_STEP_EIGENVALUE)
    break_away = math.ceil(truth.sample_time * stick_rate(truth) / STICK_STEP_EIGENVALUE)
    chosen = replace(truth, substeps=max(truth.min_substeps, accurate, break_away))
    # the floor of the file may still be too many (a count no build finishes)
    check_substeps(chosen, key="integration.min_substeps", mode=mode)
    return chosen
