"""How the truth plant's step integrates one sample: the pieces, with run-time parameters.

Each piece is a ``casadi.Function`` of the state, the held inputs and the
run-time parameters ``theta`` (:mod:`sim.plant.runtime`); the C loop links
them and chooses between them per sample (``sim/templates/c_loop.c.in``,
``hydrosmc_truth_sample``), and :func:`sample_function` composes the same
choice as one ``casadi.Function`` for Python (the symbolic loop, CVODES
comparisons). Both evaluate the same pieces in the same order, so they give
the same doubles (tests/test_c_loop_matches_python_loop.py).

Schemes (:data:`SCHEMES`):

* ``rk4`` -- classic RK4, ``substeps`` steps per sample, the cavitation clamp
  after each (the former step, same doubles).
* ``two-regime`` -- where the stiff and non-smooth parts of the plant are
  inactive, Butcher's 7-stage 6th-order Runge-Kutta method with
  :data:`COARSE_STEPS` steps per sample (21 right-hand sides instead of 60),
  with the spool and the load cylinder (linear, held input) taken exactly;
  everywhere else RK4 with the substeps ``rk4`` uses, bit for bit ``rk4``.
  The coarse set: every stage in the working region (piston between the
  stops, pressures between the air-release pressure and
  :data:`COARSE_SUPPLY_MARGIN` smoothing pressures below supply), the piston
  sliding (|v| above :data:`COARSE_VELOCITY_BANDS` stick bands at every
  stage: the friction's stick slope, 1.06e4 1/s, is what limits RK4) and the
  spool on one side of zero inside its travel limit (the metering opening's
  kinks). Outside it, the RK4 substeps first run with the right-hand side of
  the working region (the same doubles where it holds, 69 % of the
  instructions of the right-hand side) and again with the full one if a stage leaves the region.

* ``stick-slide`` -- ``two-regime`` with its coarse steps from
  :data:`STICK_SLIDE_COARSE_BANDS` stick bands, and a third branch, tried
  after the coarse one: while the piston sticks (|v| below
  :data:`STICK_VELOCITY_FRACTION` of the band at every stage, every stage in
  the working region below the coarse top pressure) RK4 with the region's
  right-hand side at the stick steps of theta
  (:func:`sim.plant.stiffness.stick_substeps_for`: the stick rate's stability,
  5 for the shipped plant instead of 15). The stuck piston's velocity is
  slaved to the forces, so its fast mode only needs to be damped. Break-aways
  fall back to the region's RK4 at the plant's substeps.

Why these (measured on experiment 1 against CVODES; docs/simulator.md,
"Integration"): the RK4 error comes from the stick band, not from the oil
column; linearly implicit (Rosenbrock) and exponential schemes are no more
accurate per operation there (ROS34PW2 with the exact Jacobian: 1e-6 m off at 6
steps per sample), and Dormand-Prince 5 at 3 steps leaves up to
7.5e-9 m of its own outside it, where the 6th-order method stays below 1e-9 m.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from design.discretization import rk4_step

from .equations import N_TRUTH, amplified_rhs_expr, valve_amplifier
from .parameters import INTEGRATION_SCHEMES, TruthParams
from .runtime import Registry, parametric_truth
from .stiffness import oil_column_rate_of, stick_rate_of, stick_substeps_for

SCHEMES = INTEGRATION_SCHEMES

#: Butcher's 7-stage Runge-Kutta method of order 6 (J. C. Butcher, "On Runge-Kutta
#: processes of high order", J. Austral. Math. Soc. 4, 1964): nodes, coefficients,
#: weights (tests/test_truth_integration.py checks the order conditions).
COARSE_C = (0.0, 1 / 3, 2 / 3, 1 / 3, 1 / 2, 1 / 2, 1.0)
COARSE_A = ((), (1 / 3,), (0.0, 2 / 3), (1 / 12, 1 / 3, -1 / 12),
            (-1 / 16, 9 / 8, -3 / 16, -3 / 8), (0.0, 9 / 8, -3 / 8, -3 / 4, 1 / 2),
            (9 / 44, -9 / 11, 63 / 44, 18 / 11, 0.0, -16 / 11))
COARSE_B = (11 / 120, 0.0, 27 / 40, 27 / 40, -4 / 15, -4 / 15, 11 / 120)
#: 6th-order steps per sample in the coarse set.
COARSE_STEPS = 3
#: The coarse steps are taken only while |v| stays above this many stick bands
#: (15/8 v_eps each) at every stage: at 1.0 one noise seed of experiment 1 was
#: 7.5e-9 m off CVODES, at 1.25 at most 3.7e-9 m (the integration study of docs/simulator.md).
COARSE_VELOCITY_BANDS = 1.25
#: stick-slide takes them from 2 bands: at 1.25 experiment 1 with twice the friction
#: was 1.3e-8 m and 37 Pa off CVODES (two-regime the same), at 2 6.1e-9 m and 12.9 Pa.
STICK_SLIDE_COARSE_BANDS = 2.0
#: ... and the pressures this many flow-smoothing pressures below supply: the
#: orifice's linear range near dp = 0 is stiff (E' c_v / (V sqrt(dp_s)), up to
#: 8.8e3 1/s at full opening), where a 333 us explicit step is not accurate.
COARSE_SUPPLY_MARGIN = 10.0
#: stick-slide: the stick steps are taken only while |v| stays below this share of
#: the stick band (15/8 v_eps) at every stage, away from the band's edge where the
#: friction's slope falls from F_s/v_eps to 0 (break-away): measured on
#: experiment 1, 68 % of its samples (docs/simulator.md, "Integration").
STICK_VELOCITY_FRACTION = 0.5
#: Times (in coarse steps h) at which the exact spool and load are needed: the
#: stage nodes and the step's end, and the half steps of the start check.
_SPOOL_TIMES = tuple(sorted({c for c in COARSE_C if c > 0}
                            | {k / 2 for k in range(1, 2 * COARSE_STEPS + 1)}))


def _spool_transition(registry: Registry, truth: TruthParams) -> list[list[ca.SX]]:
    """theta entries of the spool's and the load's exact transition at :data:`_SPOOL_TIMES`.

    Per time t (in coarse steps): the 2x2 transition matrix of ``x_s'' = w^2 (u - x_s)
    - 2 zeta w x_s'`` (the deviation from the held input, row-major, from the
    run-time omega and zeta) and ``exp(-t / T_L)`` of the load cylinder (0 for
    an ideal source; T_L is compiled in).
    """
    h = truth.sample_time / COARSE_STEPS
    lag_time = truth.load_time_constant

    def entry(t: float, index: int):
        def compute(env) -> float:
            if index == 4:
                return math.exp(-t * h / lag_time) if lag_time > 0 else 0.0
            return spool_transition_matrix(env["plant.valve_natural_frequency"],
                                           env["plant.valve_damping_ratio"], t * h)[index]
        return registry.add(f"spool_transition[{t!r}][{index}]", compute)

    return [[entry(t, i) for i in range(5)] for t in _SPOOL_TIMES]


@functools.lru_cache(maxsize=256)
def spool_transition_matrix(omega: float, zeta: float, t: float) -> tuple[float, ...]:
    """``expm([[0, 1], [-w^2, -2 zeta w]] t)`` row-major, in closed form [-, s, 1/s^2, -].

    The spool's deviation from a held input over ``t`` seconds. Closed form
    instead of ``scipy.linalg.expm``: a campaign computes theta per run, and
    the Pade approximant of 32 matrices took longer than the run's C loop
    (tests/test_truth_plant.py checks it against expm).
    """
    a = zeta * omega
    decay = math.exp(-a * t)
    square = omega * omega * (1.0 - zeta * zeta)         # damped frequency squared
    if square > 0.0:
        damped = math.sqrt(square)
        even, odd = math.cos(damped * t), math.sin(damped * t) / damped
    elif square < 0.0:
        damped = math.sqrt(-square)
        even, odd = math.cosh(damped * t), math.sinh(damped * t) / damped
    else:
        even, odd = 1.0, t
    return (decay * (even + a * odd), decay * odd, -decay * omega * omega * odd,
            decay * (even - a * odd))


def clamp_state(truth: TruthParams, x, f_load_ref):
    """Cavitation clamp p >= 0; an ideal load source sits at its reference."""
    f_load = f_load_ref if truth.load_time_constant == 0 else x[6]
    return ca.vertcat(x[0], x[1], ca.fmax(x[2], 0), ca.fmax(x[3], 0), x[4], x[5], f_load)


@dataclass(frozen=True)
class StepPieces:
    """The functions one sample is made of (every one takes theta; SX, emitted as C).

    Attributes
    ----------
    registry : Registry
        What each entry of theta is and how to compute it for a truth.
    start : casadi.Function
        ``truth_start(x, u, F_load_ref) -> (x_clamped, u_valve)``.
    rk4_substep : casadi.Function
        ``truth_rk4_substep(x, u_valve, F_load_ref, theta, h) -> x_next``.
    region_substep, coarse_start, coarse_sample : casadi.Function or None
        two-regime and stick-slide: ``(x, u_valve, F_load_ref, theta, h) -> (x_next, ok)``,
        ``(x, u_valve, F_load_ref, theta) -> ok`` and ``-> (x_next, ok)``.
    stick_substep : casadi.Function or None
        stick-slide only: ``(x, u_valve, F_load_ref, theta, h) -> (x_next, ok)``, the
        region's RK4 substep, ok while every stage is in the working region below
        the coarse set's top pressure and sticks (|v| below
        :data:`STICK_VELOCITY_FRACTION` of the band).
    """

    scheme: str
    registry: Registry
    start: ca.Function
    rk4_substep: ca.Function
    region_substep: ca.Function | None = None
    coarse_start: ca.Function | None = None
    coarse_sample: ca.Function | None = None
    stick_substep: ca.Function | None = None
    #: stick-slide: the entry of theta holding the stick steps per sample
    stick_index: int | None = None

    @property
    def theta_size(self) -> int:
        """Entries of theta."""
        return self.registry.size

    def theta(self, truth: TruthParams) -> np.ndarray:
        """theta of a numeric ``truth`` of this structure."""
        return self.registry.values(truth)

    def functions(self) -> list[ca.Function]:
        """Every piece, in the order the C loop declares them."""
        return [f for f in (self.start, self.rk4_substep, self.region_substep,
                            self.coarse_start, self.coarse_sample, self.stick_substep)
                if f is not None]

    def stick_substeps(self, truth: TruthParams) -> int:
        """stick-slide: RK4 steps per sample while the piston sticks (from theta)."""
        if self.stick_index is None:
            raise ValueError(f"the {self.scheme} scheme has no stick steps")
        return int(self.theta(truth)[self.stick_index])


class _Envelope:
    """Running bounds of the states a step visits, checked once against the coarse set."""

    def __init__(self, x, velocity=False, spool=False):
        self.velocity, self.spool = velocity, spool
        # CasADi expressions (None where the bound is not tracked)
        self.v_low: Any
        self.s_low: Any
        self.s_high: Any
        self.x_low = self.x_high = x[0]
        self.p_low, self.p_high = ca.fmin(x[2], x[3]), ca.fmax(x[2], x[3])
        self.v_low = ca.fabs(x[1]) if velocity else None
        self.s_low = self.s_high = x[4] if spool else None

    def add(self, x):
        self.x_low, self.x_high = ca.fmin(self.x_low, x[0]), ca.fmax(self.x_high, x[0])
        self.p_low = ca.fmin(self.p_low, ca.fmin(x[2], x[3]))
        self.p_high = ca.fmax(self.p_high, ca.fmax(x[2], x[3]))
        if self.velocity:
            self.v_low = ca.fmin(self.v_low, ca.fabs(x[1]))
        if self.spool:
            self.s_low, self.s_high = ca.fmin(self.s_low, x[4]), ca.fmax(self.s_high, x[4])

    def inside(self, truth, max_pressure=None, min_speed=None):
        """1 if every visited state is in the working region (and the extra conditions)."""
        top = truth.relief_cracking_pressure if max_pressure is None else max_pressure
        ok = ca.logic_and(ca.logic_and(self.x_low >= 0, self.x_high <= truth.plant.stroke),
                          ca.logic_and(self.p_low >= truth.air_release_pressure,
                                       self.p_high <= top))
        if self.velocity:
            ok = ca.logic_and(ok, self.v_low > min_speed)
        if self.spool:
            limit = truth.spool_travel_limit
            one_side = ca.logic_or(self.s_low > 0, self.s_high < 0)
            ok = ca.logic_and(ok, ca.logic_and(one_side, ca.logic_and(self.s_high < limit,
                                                                      self.s_low > -limit)))
        return ok


def _spool_and_load(transition, x, u_valve, f_ref, time_index: int):
    """Spool position, its rate and the load ``_SPOOL_TIMES[time_index]`` steps after ``x``."""
    phi = transition[time_index]
    e0, e1 = x[4] - u_valve, x[5]
    spool = phi[0] * e0 + phi[1] * e1 + u_valve
    spool_rate = phi[2] * e0 + phi[3] * e1
    load = f_ref + phi[4] * (x[6] - f_ref)
    return spool, spool_rate, load


def _coarse_limits(truth: TruthParams, bands: float = COARSE_VELOCITY_BANDS):
    """(top pressure, least |v|) of the coarse set, from a (parametric) truth."""
    band = 15.0 / 8.0 * truth.smoothing_velocity * bands
    top = ca.fmin(truth.relief_cracking_pressure,
                  truth.plant.supply_pressure
                  - COARSE_SUPPLY_MARGIN * truth.flow_smoothing_pressure)
    return top, band


def build_pieces(truth: TruthParams, scheme: str) -> StepPieces:
    """The step's pieces for ``scheme``, with theta as an input (structure from ``truth``)."""
    if scheme not in SCHEMES:
        raise ValueError(f"unknown integration scheme {scheme!r}; choose one of {SCHEMES}")
    registry = Registry()
    sym = parametric_truth(truth, registry)
    x, u, f_ref = ca.SX.sym("x_truth", N_TRUTH), ca.SX.sym("u"), ca.SX.sym("F_load_ref")
    u_valve, h = ca.SX.sym("u_valve"), ca.SX.sym("h")
    start = ca.Function("truth_start", [x, u, f_ref],
                        [clamp_state(truth, x, f_ref), valve_amplifier(u)],
                        ["x_truth", "u", "F_load_ref"], ["x_clamped", "u_valve"])
    rhs = amplified_rhs_expr(sym, x, u_valve, f_ref)
    theta_rhs = registry.theta()
    full = ca.Function("truth_rhs_amplified", [x, u_valve, f_ref, theta_rhs], [rhs])
    step_length: Any = h          # a symbol: one substep function for any h
    rk4_next = clamp_state(truth, rk4_step(full, x, (u_valve, f_ref, theta_rhs), step_length),
                           f_ref)
    names_in = ["x_truth", "u_valve", "F_load_ref", "theta", "h"]
    if scheme == "rk4":
        theta = registry.theta()
        rk4 = ca.Function("truth_rk4_substep", [x, u_valve, f_ref, theta, h], [rk4_next],
                          names_in, ["x_next"])
        return StepPieces(scheme, registry, start, rk4)

    region_rhs = amplified_rhs_expr(sym, x, u_valve, f_ref, region=True)
    theta_region = registry.theta()
    region_fn = ca.Function("truth_rhs_region", [x, u_valve, f_ref, theta_region], [region_rhs])

    def region(state, valve, load):
        return region_fn(state, valve, load, theta_region)

    # the same operations as design.discretization.rk4_step, stage states kept
    k1 = region(x, u_valve, f_ref)
    y2 = x + h / 2 * k1
    k2 = region(y2, u_valve, f_ref)
    y3 = x + h / 2 * k2
    k3 = region(y3, u_valve, f_ref)
    y4 = x + h * k3
    k4 = region(y4, u_valve, f_ref)
    envelope = _Envelope(x)
    for y in (y2, y3, y4):
        envelope.add(y)
    x_fine = clamp_state(truth, x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4), f_ref)
    fine_ok = envelope.inside(sym)

    top, band = _coarse_limits(sym, STICK_SLIDE_COARSE_BANDS if scheme == "stick-slide"
                               else COARSE_VELOCITY_BANDS)
    transition = _spool_transition(registry, truth)
    # start: in the coarse set, and the spool (exact, known for the whole sample) on
    # one side of 0 inside its limit at the coarse steps' ends and midpoints
    spool = _Envelope(x, spool=True)
    for k in range(1, 2 * COARSE_STEPS + 1):
        spool.add(ca.vertcat(x[:4], *_spool_and_load(transition, x, u_valve, f_ref,
                                                      _SPOOL_TIMES.index(k / 2))))
    start_ok = ca.logic_and(spool.inside(sym, max_pressure=top), ca.fabs(x[1]) > band)
    x_coarse, coarse_ok = _coarse_sample(sym, region, transition, x, u_valve, f_ref, top,
                                         band)
    stick: dict[str, Any] = {}
    if scheme == "stick-slide":
        # the same substep with its velocity checked: below a share of the stick band
        # at the start, every stage and the end (and below the coarse top pressure)
        slow = 15.0 / 8.0 * sym.smoothing_velocity * STICK_VELOCITY_FRACTION
        fastest = ca.fabs(x[1])
        for y in (y2, y3, y4, x_fine):
            fastest = ca.fmax(fastest, ca.fabs(y[1]))
        envelope.add(x_fine)
        stick_ok = ca.logic_and(envelope.inside(sym, max_pressure=top), fastest < slow)
        stick["stick_index"] = registry.size
        registry.add("stick_substeps", _stick_substeps_entry(truth))
    theta = registry.theta()
    if stick:
        stick["stick_substep"] = ca.Function(
            "truth_stick_substep", [x, u_valve, f_ref, theta, h], [x_fine, stick_ok], names_in,
            ["x_next", "ok"])
    return StepPieces(
        scheme, registry, start,
        ca.Function("truth_rk4_substep", [x, u_valve, f_ref, theta, h], [rk4_next],
                    names_in, ["x_next"]),
        ca.Function("truth_region_substep", [x, u_valve, f_ref, theta, h],
                    [x_fine, fine_ok], names_in, ["x_next", "ok"]),
        ca.Function("truth_coarse_start", [x, u_valve, f_ref, theta], [start_ok],
                    names_in[:4], ["ok"]),
        ca.Function("truth_coarse_sample", [x, u_valve, f_ref, theta], [x_coarse, coarse_ok],
                    names_in[:4], ["x_next", "ok"]), **stick)


def _stick_substeps_entry(truth: TruthParams):
    """theta's entry of the stick steps per sample: a function of the run-time leaves.

    :func:`sim.plant.stiffness.stick_substeps` of the friction's stick rate, so a
    campaign's plant with more friction takes more stick steps in the same build.
    """
    sample_time, design = truth.sample_time, truth.design
    share = (1.0 - STICK_VELOCITY_FRACTION ** 2) ** 2     # sigma'(s w) / sigma'(0)

    def compute(env) -> float:
        rate = stick_rate_of(env["plant.friction_viscous"], env["plant.friction_coulomb"],
                             env["truth.static_to_coulomb_ratio"],
                             env["truth.smoothing_velocity"], env["plant.moving_mass"])
        oil = oil_column_rate_of(env["plant.bulk_modulus"], design.piston_area,
                                 design.area_ratio, design.stroke, env["plant.dead_volume_a"],
                                 env["plant.dead_volume_b"], env["plant.moving_mass"])
        return float(stick_substeps_for(sample_time, rate, oil, share))
    return compute


def _coarse_sample(sym, rhs, transition, x0, u_valve, f_ref, top, band):
    """The 6th-order method over one sample on (x_p, v_p, p_A, p_B), spool and load exact."""
    x = x0
    envelope = _Envelope(x, velocity=True, spool=True)
    h = sym.sample_time / COARSE_STEPS
    for _ in range(COARSE_STEPS):
        core = x[:4]
        stages: list = []
        for node, row in zip(COARSE_C, COARSE_A, strict=True):
            y = core
            for j, a in enumerate(row):
                if a != 0:
                    y = y + (h * a) * stages[j]
            if node == 0:
                state = ca.vertcat(y, x[4:])
            else:
                state = ca.vertcat(y, *_spool_and_load(transition, x, u_valve, f_ref,
                                                       _SPOOL_TIMES.index(node)))
                envelope.add(state)
            stages.append(rhs(state, u_valve, f_ref)[:4])
        for b, k in zip(COARSE_B, stages, strict=True):
            if b != 0:
                core = core + (h * b) * k
        x = clamp_state(sym, ca.vertcat(core, *_spool_and_load(transition, x, u_valve, f_ref,
                                                               _SPOOL_TIMES.index(1.0))), f_ref)
        envelope.add(x)
    return x, envelope.inside(sym, top, band)


def sample_function(pieces: StepPieces, truth: TruthParams) -> ca.Function:
    """``truth_plant_step(x_truth, u, F_load_ref) -> x_next``: one sample of ``truth``.

    The pieces called with theta and the substeps of the (resolved, numeric)
    ``truth``, chosen per sample as the C loop's ``hydrosmc_truth_sample``
    chooses. An MX function whose calls evaluate the pieces with theta as
    their run-time input, exactly as the C does: inlined with theta as
    constants, CasADi would fold products of constants (``(h/2) (1/m_k)``)
    into one rounding where the C makes two. Its conditionals evaluate only
    the branch taken.
    """
    if truth.substeps is None:
        raise ValueError("the truth's substeps must be resolved (sim.plant.stiffness)")
    theta = ca.MX(ca.DM(pieces.theta(truth)))
    h = ca.MX(truth.sample_time / truth.substeps)
    names = (["x_truth", "u", "F_load_ref"], ["x_next"])
    X, U, F = ca.MX.sym("x_truth", N_TRUTH), ca.MX.sym("u"), ca.MX.sym("F_load_ref")
    start, u_valve = pieces.start(X, U, F)
    full = start
    for _ in range(truth.substeps):
        full = pieces.rk4_substep(full, u_valve, F, theta, h)
    full_fn = ca.Function("truth_rk4", [X, U, F], [full])
    if pieces.scheme == "rk4":
        return ca.Function("truth_plant_step", [X, U, F], [full_fn(X, U, F)], *names)

    if pieces.region_substep is None or pieces.coarse_sample is None \
            or pieces.coarse_start is None:
        raise ValueError(f"the {pieces.scheme} pieces lack the two-regime functions")
    fine, fine_ok = start, ca.MX(1)
    for _ in range(truth.substeps):
        fine, ok = pieces.region_substep(fine, u_valve, F, theta, h)
        fine_ok = ca.logic_and(fine_ok, ok)
    coarse, coarse_ok = pieces.coarse_sample(start, u_valve, F, theta)
    starts = pieces.coarse_start(start, u_valve, F, theta)
    XN = ca.MX.sym("x_candidate", N_TRUTH)
    fine_fn = ca.Function("truth_rk4_region", [X, U, F], [fine, fine_ok])
    coarse_fn = ca.Function("truth_coarse", [X, U, F], [coarse, coarse_ok])
    starts_fn = ca.Function("truth_coarse_starts", [X, U, F], [starts])
    # the pass-through case as an SX function (element-wise copies)
    x, u, f_ref = ca.SX.sym("x_truth", N_TRUTH), ca.SX.sym("u"), ca.SX.sym("F_load_ref")
    xn_sx = ca.SX.sym("x_candidate", N_TRUTH)
    keep = ca.Function("keep", [x, u, f_ref, xn_sx], [xn_sx])
    redo = ca.Function("redo_full", [X, U, F, XN], [full_fn(X, U, F)])
    accept_fine = ca.Function.conditional("accept_region", [redo], keep)
    x_fine, ok_fine = fine_fn(X, U, F)
    rk4_region = ca.Function("truth_region_or_full", [X, U, F],
                             [accept_fine(ok_fine, X, U, F, x_fine)])
    if pieces.scheme == "stick-slide":
        rk4_region = _stick_or(pieces, truth, theta, rk4_region, keep)
    x_coarse, ok_coarse = coarse_fn(X, U, F)
    fall_back = ca.Function("fall_back", [X, U, F, XN], [rk4_region(X, U, F)])
    accept_coarse = ca.Function.conditional("accept_coarse", [fall_back], keep)
    try_coarse = ca.Function("try_coarse", [X, U, F],
                             [accept_coarse(ok_coarse, X, U, F, x_coarse)])
    choose = ca.Function.conditional("choose_scheme", [rk4_region], try_coarse)
    return ca.Function("truth_plant_step", [X, U, F], [choose(starts_fn(X, U, F), X, U, F)],
                       *names)



def _stick_or(pieces: StepPieces, truth: TruthParams, theta, otherwise: ca.Function,
              keep: ca.Function) -> ca.Function:
    """``(x, u, F_load_ref) -> x_next``: the stick steps if every one stays stuck, else
    ``otherwise`` (the C loop's order: after the coarse attempt, before the region RK4)."""
    if pieces.stick_substep is None:
        raise ValueError(f"the {pieces.scheme} pieces lack the stick substep")
    X, U, F = ca.MX.sym("x_truth", N_TRUTH), ca.MX.sym("u"), ca.MX.sym("F_load_ref")
    XN = ca.MX.sym("x_candidate", N_TRUTH)
    count = pieces.stick_substeps(truth)
    h = ca.MX(truth.sample_time / count)      # as the C: duration / (double) stick
    state, u_valve = pieces.start(X, U, F)
    ok = ca.MX(1)
    for _ in range(count):
        state, step_ok = pieces.stick_substep(state, u_valve, F, theta, h)
        ok = ca.logic_and(ok, step_ok)
    stick_fn = ca.Function("truth_stick", [X, U, F], [state, ok])
    other = ca.Function("not_stuck", [X, U, F, XN], [otherwise(X, U, F)])
    accept = ca.Function.conditional("accept_stick", [other], keep)
    x_stick, ok_stick = stick_fn(X, U, F)
    return ca.Function("truth_stick_or_region", [X, U, F],
                       [accept(ok_stick, X, U, F, x_stick)])


def composed_step(pieces: StepPieces, truth: TruthParams) -> ca.Function:
    """``truth_plant_step(x, u, F_load_ref, theta, h) -> x_next``: rk4's sample as one SX unit.

    For a consumer that needs one plain unit (the plant FMU, export/fmu): the
    C loop's pieces composed symbolically, theta and h still inputs, so the C
    performs the same operations on the same doubles as the loop's
    ``hydrosmc_truth_sample`` (tests/test_export_fmu.py holds the FMU equal to
    the C loop bit for bit). ``truth`` gives the substeps.
    """
    if pieces.scheme != "rk4":
        raise ValueError(f"one SX step exists for the rk4 scheme only, not {pieces.scheme!r}")
    if truth.substeps is None:
        raise ValueError("the truth's substeps must be resolved (sim.plant.stiffness)")
    x, u, f_ref = ca.SX.sym("x_truth", N_TRUTH), ca.SX.sym("u"), ca.SX.sym("F_load_ref")
    theta, h = ca.SX.sym("theta", pieces.theta_size), ca.SX.sym("h")
    state, u_valve = pieces.start(x, u, f_ref)
    for _ in range(truth.substeps):
        state = pieces.rk4_substep(state, u_valve, f_ref, theta, h)
    return ca.Function("truth_plant_step", [x, u, f_ref, theta, h], [state],
                       ["x_truth", "u", "F_load_ref", "theta", "h"], ["x_next"])
