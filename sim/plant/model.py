"""The simulator's truth plant in CasADi SX: richer than the design model.

State ``x_truth`` (7,) = [x_p (m), v_p (m/s), p_A (Pa), p_B (Pa),
x_spool (-), v_spool (1/s), F_load (N)]. Inputs: the valve command u (clipped
to [-1, 1] by the valve amplifier) and the load cylinder's force reference
F_load_ref [N], both held over the sample (zero-order hold, as a PLC's analog
outputs).

Physics beyond the design model (numbers in ``sim/plant/truth_plant.toml``):

* spool: ``x_s'' = omega_n^2 (u - x_s) - 2 zeta omega_n x_s'``; the metering
  opening is ``x_s`` clipped at the travel limit (mechanical stop);
* orifice flow for any pressure: ``Q = c_v x dp / (dp^2 + dp_s^2)^(1/4)``,
  i.e. ``sign(dp) sqrt(|dp|)`` for ``|dp| >> dp_s`` (reverse flow included),
  linear below ``dp_s`` so the right-hand side stays Lipschitz;
* cavitation guard: while a pressure falls, ``E_eff = E' (1 - (1 - p/p_r)^3)``
  below the air-release pressure p_r and ``E'`` above it, so p = 0 is never
  crossed by the continuous dynamics; while it rises at least ``e_min E'``;
  after every RK4 substep ``p = max(p, 0)`` removes what the integrator's
  stages overshoot;
* port relief valves to tank above the supply pressure;
* end stops at 0 and the stroke, Hunt-Crossley ``max(0, k d + c d d')``;
* friction ``nu v + (F_c + (F_s - F_c) / (1 + (v/v_s)^2)) sigma(v)``, sigma a
  regularized sign with slope ``1/v_eps`` at 0 that is exactly +-1 beyond
  ``15/8 v_eps``;
* load: ``F_load' = (F_load_ref - F_load) / T_L`` (or ``F_load = F_load_ref``);
* for the fault campaign (:func:`build_actuated_step`): a load-holding
  shut-off valve in both port lines (its opening, 1 open .. 0 closed, scales
  both valve flows; :class:`ShutoffValve` ramps it over the truth file's
  switching time) and a spool that can jam (``spool_free`` = 0 freezes it).

Integration (``sim/plant/integration.py``): classic RK4, ``substeps`` steps per
sample (the file's accuracy floor, 12, or more, as the stiffest mode needs:
``sim/plant/stiffness.py``), or a 6th-order method outside the friction's
stick band (``two-regime``), and with that fewer RK4 steps while the piston
sticks (``stick-slide``); ``[integration] scheme`` in the truth file. The
step's parameters are run-time inputs of its C (``sim/plant/runtime.py``):
one build serves any truth plant.

Every nonlinearity is a rational or polynomial expression with square roots
(no exp, tanh or pow): emitted as C they are a few instructions each, which
is what lets the simulator run experiment 1 several hundred times faster
than real time (docs/benchmarks.md).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from design.discretization import rk4_step

from .equations import N_TRUTH, amplified_rhs_expr, sensor_expr, truth_rhs_expr
from .integration import StepPieces, build_pieces, clamp_state, sample_function
from .parameters import TruthParams
from .runtime import Registry, parametric_truth
from .stiffness import resolve_substeps


@dataclass(frozen=True)
class TruthPlant:
    """Named functions of the truth plant.

    Attributes
    ----------
    rhs : casadi.Function
        ``truth_rhs(x_truth, u, F_load_ref) -> dx``, the continuous dynamics
        (no pressure clamp: what CVODES integrates).
    step : casadi.Function
        ``truth_plant_step(x_truth, u, F_load_ref) -> x_next``, one sample tau
        (:func:`sim.plant.integration.sample_function`: the pieces below with
        this plant's run-time values and substeps).
    sensors : casadi.Function
        ``truth_sensors(x_truth, noise_volt[3]) -> meas[3]``: transducers,
        saturation and ADC quantization; meas = [x_p, p_A, p_B] in SI.
    truth : TruthParams
    pieces : StepPieces
        The step's pieces with the run-time values theta as an input: what the
        C loop links, so one build serves any truth of the same structure.
    """

    rhs: ca.Function
    step: ca.Function
    sensors: ca.Function
    truth: TruthParams
    pieces: StepPieces

    def functions(self) -> dict[str, ca.Function]:
        """The three functions by name (for code generation)."""
        return {f.name(): f for f in (self.rhs, self.step, self.sensors)}

    @property
    def theta(self) -> np.ndarray:
        """This plant's run-time values (:meth:`sim.plant.integration.StepPieces.theta`)."""
        return self.pieces.theta(self.truth)


def truth_rhs_function(truth: TruthParams) -> ca.Function:
    """``truth_rhs(x_truth, u, F_load_ref) -> dx``: the continuous dynamics alone.

    No integration step is involved, so any parameters are accepted (a test
    may switch the plant's extras off with values no step could resolve).
    """
    x = ca.SX.sym("x_truth", N_TRUTH)
    u, f_ref = ca.SX.sym("u"), ca.SX.sym("F_load_ref")
    return ca.Function("truth_rhs", [x, u, f_ref], [truth_rhs_expr(truth, x, u, f_ref)],
                       ["x_truth", "u", "F_load_ref"], ["dx"])


def build_truth_plant(truth: TruthParams, pieces: StepPieces | None = None) -> TruthPlant:
    """Build the truth plant's named functions from ``truth``.

    The plant picks its substeps (:func:`sim.plant.stiffness.resolve_substeps`:
    the file's accuracy floor or more, as its stiffest mode needs); the
    returned :attr:`TruthPlant.truth` holds the number used. ``pieces`` (of a
    plant with the same structure: load source, scheme) saves building them
    again.

    Raises
    ------
    design.parameters.ParameterError
        If an explicit ``truth.substeps`` cannot resolve the plant's stiffest
        mode (:func:`sim.plant.stiffness.check_substeps`): no plant is built
        whose integration would be unstable.
    """
    truth = resolve_substeps(truth)
    if truth.substeps is None:                      # resolve_substeps always sets it
        raise RuntimeError("the truth plant's substeps were not resolved")
    if pieces is None or pieces.scheme != truth.scheme:
        pieces = build_pieces(truth, truth.scheme)
    x = ca.SX.sym("x_truth", N_TRUTH)
    noise = ca.SX.sym("noise_volt", 3)
    sensors = ca.Function("truth_sensors", [x, noise], [sensor_expr(truth, x, noise)],
                          ["x_truth", "noise_volt"], ["meas"])
    return TruthPlant(rhs=truth_rhs_function(truth), step=sample_function(pieces, truth),
                      sensors=sensors, truth=truth, pieces=pieces)


def actuated_step_with_theta(truth: TruthParams) -> tuple[ca.Function, np.ndarray, float]:
    """The actuated step as one SX unit with the truth values as run-time inputs.

    Returns ``(step, theta, h)``: ``step(x_truth, u, F_load_ref,
    shutoff_opening, spool_free, theta, h) -> x_next`` (the form emitted as C,
    :mod:`sim.fault_plant`), and the ``theta`` and substep ``h`` [s] of
    ``truth`` to call it with. Composed as
    :func:`sim.plant.integration.sample_function` composes the healthy
    ``rk4`` step: its start piece, then ``substeps`` RK4 substeps with theta
    an input (CasADi cannot fold products of constants, so each rounds as in
    the healthy step), the cavitation clamp after each.
    """
    truth = resolve_substeps(truth)         # the same substeps as build_truth_plant
    substeps = truth.substeps
    if substeps is None:                      # resolve_substeps always sets it
        raise RuntimeError("the truth plant's substeps were not resolved")
    registry = Registry()
    sym = parametric_truth(truth, registry)
    x, f_ref = ca.SX.sym("x_truth", N_TRUTH), ca.SX.sym("F_load_ref")
    u_valve, h = ca.SX.sym("u_valve"), ca.SX.sym("h")
    opening, free = ca.SX.sym("shutoff_opening"), ca.SX.sym("spool_free")
    rhs = amplified_rhs_expr(sym, x, u_valve, f_ref, opening, free)
    theta = registry.theta()
    step_length: Any = h          # a symbol: one substep function for any h (as integration)
    held = ca.Function("truth_rhs_actuated", [x, u_valve, f_ref, opening, free, theta], [rhs])
    substep = ca.Function(
        "truth_rk4_actuated_substep", [x, u_valve, f_ref, opening, free, theta, h],
        [clamp_state(truth, rk4_step(held, x, (u_valve, f_ref, opening, free, theta), step_length),
                     f_ref)])
    start = build_pieces(truth, "rk4").start   # the healthy step's clamp and amplifier
    u = ca.SX.sym("u")
    x_next, valve = start(x, u, f_ref)
    held_opening = ca.fmin(ca.fmax(opening, 0), 1)
    for _ in range(substeps):
        x_next = substep(x_next, valve, f_ref, held_opening, free, theta, h)
    step = ca.Function("truth_plant_actuated_step", [x, u, f_ref, opening, free, theta, h],
                       [x_next], ["x_truth", "u", "F_load_ref", "shutoff_opening",
                                  "spool_free", "theta", "h"], ["x_next"])
    return step, registry.values(truth), truth.sample_time / substeps


def build_actuated_step(truth: TruthParams) -> ca.Function:
    """``truth_plant_actuated_step(x_truth, u, F_load_ref, shutoff_opening, spool_free)``.

    The step of :func:`build_truth_plant` with the actuator's faults as inputs,
    held over the sample: ``shutoff_opening`` in [0, 1] (the load-holding
    valve, 1 = open) and ``spool_free`` (1 = the spool follows u, 0 = jammed
    where it is). With both at 1 it is the healthy ``rk4`` step bit for bit
    (:func:`actuated_step_with_theta`; the two factors multiply by exactly
    1.0). Built separately (the fault campaign needs it, the experiments do not).
    """
    step, theta, h = actuated_step_with_theta(truth)
    X, U, F = ca.MX.sym("x_truth", N_TRUTH), ca.MX.sym("u"), ca.MX.sym("F_load_ref")
    S, J = ca.MX.sym("shutoff_opening"), ca.MX.sym("spool_free")
    x_next = step(X, U, F, S, J, ca.MX(ca.DM(theta)), ca.MX(h))
    return ca.Function("truth_plant_actuated_step", [X, U, F, S, J], [x_next],
                       ["x_truth", "u", "F_load_ref", "shutoff_opening", "spool_free"],
                       ["x_next"])


class ShutoffValve:
    """The load-holding shut-off valve's opening, ramped over its switching time.

    ``opening(enable)`` advances one sample: the opening moves towards 1
    (enable nonzero) or 0 by at most ``tau / switching_time`` per sample, a
    linear stroke between open and closed (a seat valve's switching time on
    its data sheet). The value returned is held over the next sample.
    """

    def __init__(self, truth: TruthParams, opening: float = 1.0):
        self.rate = truth.sample_time / truth.shutoff_switching_time
        self.opening = float(opening)

    def __call__(self, enable) -> float:
        target = 1.0 if enable else 0.0
        step = max(-self.rate, min(self.rate, target - self.opening))
        self.opening = min(1.0, max(0.0, self.opening + step))
        return self.opening


def equilibrium_state(truth: TruthParams, x_p0: float | ca.SX, f_load0: float | ca.SX = 0.0):
    """A resting truth state at ``x_p0`` [m] holding the load ``f_load0`` [N].

    Numbers or CasADi symbols (the plant FMU emits it as C).

    The valve is closed; the chamber pressures balance the load (and are
    chosen so that the sum is the supply pressure, the centred valve's
    natural split): ``A_k p_A - alpha A_k p_B = F_load``.
    """
    plant = truth.plant
    area_a, alpha = plant.piston_area, plant.area_ratio
    p_s = plant.supply_pressure
    # p_A + p_B = p_s and A_k (p_A - alpha p_B) = F  ->  p_B = (p_s - F/A_k)/(1 + alpha)
    p_b = (p_s - f_load0 / area_a) / (1 + alpha)
    p_a = p_s - p_b
    return [x_p0, 0.0, p_a, p_b, 0.0, 0.0, f_load0]


def cvodes_step_function(plant: TruthPlant, rel_tol: float = 1e-10,
                         abs_tol: float = 1e-12) -> ca.Function:
    """``cvodes_step(x_truth, u, F_load_ref) -> x_next``: one sample by CVODES.

    Integrates the same continuous expressions as :attr:`TruthPlant.rhs` from 0
    to tau with SUNDIALS' variable-order BDF (no pressure clamp, no fixed step):
    the reference the RK4 step is checked against. One absolute tolerance
    serves all states: 1e-12 is far below the position scale (1e-9 m of
    interest) and negligible for pressures (~1e6 Pa, governed by rel_tol).
    """
    truth = plant.truth
    x = ca.SX.sym("x", N_TRUTH)
    inputs = ca.SX.sym("p", 2)
    dae = {"x": x, "p": inputs, "ode": plant.rhs(x, inputs[0], inputs[1])}
    options = {"reltol": rel_tol, "abstol": abs_tol, "max_num_steps": 100000}
    integrator = ca.integrator("truth_cvodes", "cvodes", dae, 0.0, truth.sample_time, options)
    xs, u, f_ref = ca.MX.sym("x_truth", N_TRUTH), ca.MX.sym("u"), ca.MX.sym("F_load_ref")
    start = xs if truth.load_time_constant > 0 else ca.vertcat(xs[:6], f_ref)
    x_next = integrator(x0=start, p=ca.vertcat(u, f_ref))["xf"]
    return ca.Function("cvodes_step", [xs, u, f_ref], [x_next],
                       ["x_truth", "u", "F_load_ref"], ["x_next"])
