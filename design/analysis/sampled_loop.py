"""The sampled closed loop, linearized with everything that matters, from the parameter file.

``analyse(params, law, gains, point)`` answers "is this loop stable, how well
damped, how noisy?" for one operating point, without a truth plant:

* plant: the design model (2)-(8) with the valve's second-order lag of the
  parameter file (``[valve] natural_frequency_hz``, ``damping_ratio``) in
  front of the flows, friction as a viscous slope ``b = dF_r/dv`` (a
  parameter from 0 up: sliding seals are ~nu, a stuck seal's pre-sliding
  slope is F_s/v_eps), linearized by CasADi at rest at x_p under a load, for
  one flow direction or their average (the describing function of the
  direction-dependent flow gain for a spool that dithers about zero);
* sample and hold: exact zero-order-hold discretization (matrix exponential);
  optional one sample of computation delay;
* controller: the design's own step (design.controller /
  design.valve_aware), built with :class:`design.nonlinearities.Nonlinearities`
  whose signed powers ``[e]^p`` and Coulomb ``sign(v)`` are their random-input
  describing functions (Bussgang: exact gain for a Gaussian input of RMS
  sigma), then linearized by CasADi's Jacobians;
* noise: the position and pressure readings' RMS errors
  (:attr:`design.parameters.Params.position_noise_rms`, noise and ADC
  rounding); the stationary covariance by the discrete Lyapunov equation,
  and the describing functions' sigma iterated until they agree with it.

Results (:class:`LoopAnalysis`): the closed-loop modes as ``s = ln(z)/tau``
(frequency, damping), the least-damped one, the predicted RMS of u and of
the velocity-estimate error, and the margins of the loop broken at the valve
command (python-control). :func:`stroke_sweep` repeats it over stroke points,
flow directions and friction slopes; docs/cascade.md shows what it says.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import casadi as ca
import control
import numpy as np
import scipy.linalg

from design.controller import DEFAULT_LAW, PAPER_LAW, VARIANT_MODES, controller_step_function
from design.linearization import build_lie_derivatives, lie_functions
from design.model import build_cylinder_model
from design.nonlinearities import Nonlinearities
from design.parameters import Params
from design.valve_aware import valve_aware_step_function

#: Law name -> step builder ``(params, linearizing_input, nonlinear) -> Function``.
LAW_BUILDERS = {DEFAULT_LAW: valve_aware_step_function, PAPER_LAW: controller_step_function}
#: Exponents (n - i)/(n + 1) of the observer's injections, n = 3.
INJECTION_EXPONENTS = (0.75, 0.5, 0.25, 0.0)
N_PLANT = 6                    #: x_p, v_p, p_A, p_B, spool position, spool velocity
#: Measured outputs of the plant state: x_p, p_A, p_B.
MEASURED = (0, 2, 3)
#: Modes slower than this are not "oscillation" modes (pressure level, slow filter poles) [rad/s].
SLOWEST_MODE = 2.0 * math.pi * 1.0
#: |z| above 1 that counts as unstable. The law (11) cancels the leakage term of
#: L_f h too, which leaves the pressure level (p_A, p_B together, F_L fixed:
#: unobservable from the force) neutral, z = 1 to 1e-11; a mode that grows by
#: 1e-9 per sample needs 8 days to double.
STABILITY_TOLERANCE = 1e-9
#: Frequencies of the margin grid.
MARGIN_GRID = 1200


def describing_gain(exponent: float, sigma: float) -> float:
    """Random-input describing function of ``|e|^p sign(e)`` for Gaussian e of RMS ``sigma``.

    ``N = E[e f(e)] / sigma^2 = sigma^(p-1) 2^((p+1)/2) Gamma((p+2)/2) / sqrt(pi)``
    (Bussgang); p = 0 is sign(e): ``sqrt(2/pi) / sigma``.
    """
    return (sigma ** (exponent - 1.0) * 2.0 ** ((exponent + 1.0) / 2.0)
            * math.gamma((exponent + 2.0) / 2.0) / math.sqrt(math.pi))


@dataclass(frozen=True)
class OperatingPoint:
    """Where the loop is linearized."""

    position: float                #: x_p [m] (at rest)
    load: float = 200.0            #: F_ext [N] held
    direction: int = 0             #: +1 extending, -1 retracting, 0 the average of both
    friction_slope: float = 0.0    #: b = dF_r/dv of the plant [N s/m]


@dataclass(frozen=True)
class Hooks:
    """What the analysis may change against the parameter file (explicit, no patching)."""

    valve_frequency: float | None = None   #: the plant's spool omega_n [rad/s] (None: the file's)
    valve_damping: float | None = None     #: its zeta (None: the file's)
    computation_delay: bool = False        #: u computed at k applied at k+1
    #: "noise": sign(v_hat) as its describing function at the loop's own noise level;
    #: "large": at large amplitude, where that gain vanishes (a limit cycle's view)
    coulomb: str = "noise"


@dataclass(frozen=True)
class Mode:
    """One closed-loop eigenvalue."""

    z: complex                     #: eigenvalue of the sampled loop
    s: complex                     #: ln(z) / tau [1/s]
    frequency_hz: float            #: |s| / (2 pi) [Hz]
    damping: float                 #: -Re(s)/|s| [-]


@dataclass
class LoopAnalysis:
    """The linearized sampled loop at one operating point."""

    point: OperatingPoint
    modes: list                    #: :class:`Mode`, least damped first
    stable: bool                   #: all |z| < 1 + STABILITY_TOLERANCE
    converged: bool                #: noise levels self-consistent (False when unstable)
    innovation_rms: float          #: sigma of z_0 - x_meas, the injections' input [m]
    velocity_hat_rms: float        #: sigma of v_hat = z_1 [m/s]
    velocity_error_rms: float      #: sigma of v_hat - v_p [m/s] (nan if unstable)
    u_rms: float                   #: sigma of the valve command [-] (nan if unstable)
    gain_margin: float             #: loop broken at u: the gain increase to instability [-]
    phase_margin_deg: float        #: [deg], the smallest over the |L| = 1 crossings
    modulus_margin: float          #: min |1 + L| [-]: 1 / peak sensitivity
    matrices: dict = field(repr=False, default_factory=dict)   #: A, W, R, layout

    @property
    def least_damped(self) -> Mode:
        """The mode faster than :data:`SLOWEST_MODE` with the smallest damping."""
        fast = [m for m in self.modes if 2 * math.pi * m.frequency_hz > SLOWEST_MODE]
        return fast[0]

    def psd(self, frequencies_hz, output_row) -> np.ndarray:
        """One-sided PSD of ``output_row @ X`` [unit^2/Hz] driven by the sensor noise."""
        a, w, r = self.matrices["A"], self.matrices["W"], self.matrices["R"]
        tau = self.matrices["tau"]
        eye = np.eye(a.shape[0])
        values = []
        for f in np.asarray(frequencies_hz, dtype=float):
            h = output_row @ np.linalg.solve(np.exp(2j * math.pi * f * tau) * eye - a, w)
            values.append(2.0 * tau * float(np.real(h @ r @ h.conj())))
        return np.array(values)


def rest_pressures(params: Params, load: float) -> tuple[float, float]:
    """(p_A, p_B) [Pa] holding ``load`` with p_A + p_B = p_s (a centred valve's split)."""
    p_b = (params.supply_pressure - load / params.piston_area) / (1.0 + params.area_ratio)
    return params.supply_pressure - p_b, p_b


def linear_plant(params: Params, point: OperatingPoint,
                 hooks: Hooks = Hooks()) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of the continuous plant with the spool lag, at ``point`` (one direction != 0)."""
    if point.direction == 0:
        plus = linear_plant(params, _with(point, direction=1), hooks)
        minus = linear_plant(params, _with(point, direction=-1), hooks)
        return 0.5 * (plus[0] + minus[0]), 0.5 * (plus[1] + minus[1])
    model = build_cylinder_model(params)
    spool, spool_rate, u = ca.SX.sym("x_s"), ca.SX.sym("v_s"), ca.SX.sym("u")
    g = model.g_extend if point.direction > 0 else model.g_retract
    omega = params.valve_natural_frequency if hooks.valve_frequency is None \
        else hooks.valve_frequency
    zeta = params.valve_damping_ratio if hooks.valve_damping is None else hooks.valve_damping
    friction = point.friction_slope * model.x[1]
    dx = ca.substitute(model.f + g * spool + model.perturbation,
                       ca.vertcat(model.F_r, model.F_ext), ca.vertcat(friction, point.load))
    state = ca.vertcat(model.x, spool, spool_rate)
    rhs = ca.vertcat(dx, spool_rate, omega ** 2 * (u - spool) - 2.0 * zeta * omega * spool_rate)
    jac = ca.Function("plant_jacobian", [state, u], [ca.jacobian(rhs, state), ca.jacobian(rhs, u)])
    p_a, p_b = rest_pressures(params, point.load)
    a, b = jac([point.position, 0.0, p_a, p_b, 0.0, 0.0], 0.0)
    return np.array(a), np.array(b)


def _with(point: OperatingPoint, **changes) -> OperatingPoint:
    values = {**point.__dict__, **changes}
    return OperatingPoint(**values)


def zero_order_hold(a: np.ndarray, b: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """(Ad, Bd) of ``dx = A x + B u`` with u held over tau (exact, matrix exponential)."""
    n = a.shape[0]
    block = np.zeros((n + 1, n + 1))
    block[:n, :n], block[:n, n:] = a, b
    e = scipy.linalg.expm(block * tau)
    return e[:n, :n], e[:n, n:]


class LinearController:
    """The controller step's Jacobians with describing-function gains as parameters."""

    def __init__(self, params: Params, law: str):
        model = build_cylinder_model(params)
        linearizing_input = lie_functions(model, build_lie_derivatives(model))["linearizing_input"]
        gains_p = ca.SX.sym("N", len(INJECTION_EXPONENTS))
        coulomb = ca.SX.sym("N_c")
        by_exponent = dict(zip(INJECTION_EXPONENTS, [gains_p[i] for i in range(4)], strict=True))
        nonlinear = Nonlinearities(signed_power=lambda e, p: by_exponent[p] * e,
                                   sign=lambda v: coulomb * v, symbolic_gains=True)
        step = LAW_BUILDERS[law](params, linearizing_input, nonlinear)
        meas, ref, state = ca.SX.sym("meas", 3), ca.SX.sym("ref", 3), ca.SX.sym("state", 6)
        gains, modes = ca.SX.sym("gains", 9), ca.SX.sym("modes", 3)
        out = step(meas, ref, state, gains, modes)
        u, state_next = out[5], out[1]          # u before saturation: small signals
        self.params = params
        self.jacobians = ca.Function(
            "controller_jacobians", [meas, ref, state, gains, modes, gains_p, coulomb],
            [ca.jacobian(state_next, state), ca.jacobian(state_next, meas),
             ca.jacobian(u, state), ca.jacobian(u, meas)])

    def matrices(self, point: OperatingPoint, gains, modes, sigma_e: float, coulomb_gain: float):
        """(As, Bs, Cu, Du) at rest at ``point`` for one flow direction (!= 0)."""
        p = self.params
        p_a, p_b = rest_pressures(p, point.load)
        # a 1 um reference offset puts the law's L_g h branch on the chosen direction
        ref = [point.position + 1e-6 * point.direction, 0.0, 0.0]
        state = [point.position, 0.0, -point.load / p.moving_mass, 0.0, point.position, 0.0]
        n_p = [describing_gain(e, sigma_e) for e in INJECTION_EXPONENTS]
        out = self.jacobians([point.position, p_a, p_b], ref, state, gains, modes, n_p,
                             coulomb_gain)
        return tuple(np.array(m) for m in out)


def _closed_loop(ad, bd, ctrl, delay: bool):
    a_s, b_s, c_u, d_u = ctrl
    c = np.zeros((3, N_PLANT))
    for row, column in enumerate(MEASURED):
        c[row, column] = 1.0
    n, m = N_PLANT, a_s.shape[0]
    if not delay:
        a = np.block([[ad + bd @ d_u @ c, bd @ c_u], [b_s @ c, a_s]])
        w = np.vstack([bd @ d_u, b_s])
        u_row = np.hstack([d_u @ c, c_u])
    else:
        a = np.block([[ad, np.zeros((n, m)), bd], [b_s @ c, a_s, np.zeros((m, 1))],
                      [d_u @ c, c_u, np.zeros((1, 1))]])
        w = np.vstack([np.zeros((n, 3)), b_s, d_u])
        u_row = np.hstack([np.zeros((1, n + m)), np.ones((1, 1))])
    return a, w, c, u_row


def _margins(ad, bd, c, ctrl, tau) -> tuple[float, float, float]:
    """(gain margin, phase margin [deg], modulus margin) of the loop broken at the valve command.

    The loop gain is ``L = -K(z) P(z)`` (u = K y, y = P u; python-control's
    negative-feedback convention), evaluated on a grid from
    :data:`SLOWEST_MODE` to the Nyquist frequency (a resonant oil column
    crosses |L| = 1 and -180 deg several times: every crossing counts).
    Modulus margin ``min |1 + L|`` = 1 / peak of the sensitivity.
    """
    a_s, b_s, c_u, d_u = ctrl
    plant = control.ss(ad, bd, c, np.zeros((3, 1)), tau)
    law = control.ss(a_s, b_s, c_u, d_u, tau)
    omega = np.geomspace(SLOWEST_MODE, 0.999 * math.pi / tau, MARGIN_GRID)
    response = control.frequency_response(-law * plant, omega)
    gain = np.asarray(response.magnitude).ravel()
    phase = np.degrees(np.asarray(response.phase).ravel())
    loop = gain * np.exp(1j * np.radians(phase))
    crossings = np.flatnonzero(np.diff(np.sign(gain - 1.0)))
    phase_margin = min((((phase[i] + 180.0) % 360.0 + 360.0) % 360.0 for i in crossings),
                       default=math.inf)
    phase_margin = phase_margin - 360.0 if phase_margin > 180.0 else phase_margin
    wrapped = np.angle(-loop)                       # 0 where L is on the negative real axis
    sign_changes = np.flatnonzero(np.diff(np.sign(wrapped)) != 0)
    flips = [i for i in sign_changes if abs(wrapped[i]) < math.pi / 2 and gain[i] < 1.0]
    gain_margin = min((1.0 / gain[i] for i in flips), default=math.inf)   # upward
    return float(gain_margin), float(phase_margin), float(np.min(np.abs(1.0 + loop)))


def analyse(params: Params, law: str, gains, point: OperatingPoint,
            modes=VARIANT_MODES["proposed"], hooks: Hooks = Hooks(),
            controller: LinearController | None = None, iterations: int = 80) -> LoopAnalysis:
    """The linearized sampled loop of ``law`` with ``gains`` at ``point``.

    ``controller`` may be passed to reuse its Jacobians (one per law and
    parameter set). The describing functions' sigma start at the observer's
    own noise level (plant at rest, :func:`observer_noise`) and are iterated
    (geometric mean) until they agree with the closed loop's stationary
    covariance to 1e-4. A loop that is unstable on the way is reported with
    the modes at the observer's noise level (``converged`` False).
    """
    controller = LinearController(params, law) if controller is None else controller
    tau = params.sample_time
    directions = (1, -1) if point.direction == 0 else (point.direction,)
    plant = [zero_order_hold(*linear_plant(params, _with(point, direction=d), hooks), tau=tau)
             for d in directions]
    ad = sum(p[0] for p in plant) / len(plant)
    bd = sum(p[1] for p in plant) / len(plant)
    r = np.diag([params.position_noise_rms ** 2, params.pressure_noise_rms ** 2,
                 params.pressure_noise_rms ** 2])

    def loop_at(sigma_e, sigma_v):
        coulomb = 0.0 if hooks.coulomb == "large" else describing_gain(0.0, sigma_v)
        mats = [controller.matrices(_with(point, direction=d), gains, modes, sigma_e, coulomb)
                for d in directions]
        ctrl = tuple(sum(m[i] for m in mats) / len(mats) for i in range(4))
        return ctrl, *_closed_loop(ad, bd, ctrl, hooks.computation_delay)

    start = observer_noise(controller, point, gains, modes, r, hooks)
    sigma_e, sigma_v = start
    converged, cov = False, None
    for _ in range(iterations):
        ctrl, a, w, c, u_row = loop_at(sigma_e, sigma_v)
        if np.max(np.abs(np.linalg.eigvals(a))) >= 1.0 + STABILITY_TOLERANCE:
            cov = None
            break
        cov = stationary_covariance(a, w @ r @ w.T)
        new_e = math.sqrt(_var(cov, {N_PLANT: 1.0, 0: -1.0}) + r[0, 0])
        new_v = math.sqrt(_var(cov, {N_PLANT + 1: 1.0}))
        if abs(new_e / sigma_e - 1) < 1e-4 and abs(new_v / sigma_v - 1) < 1e-4:
            converged = True
            break
        sigma_e, sigma_v = math.sqrt(sigma_e * new_e), math.sqrt(sigma_v * new_v)
    if cov is None:
        sigma_e, sigma_v = start
        ctrl, a, w, c, u_row = loop_at(sigma_e, sigma_v)
        if np.max(np.abs(np.linalg.eigvals(a))) < 1.0 + STABILITY_TOLERANCE:
            cov = stationary_covariance(a, w @ r @ w.T)      # stable at this level only
    eig = np.linalg.eigvals(a)
    found = [_mode(complex(z), tau) for z in eig if abs(z) > 1e-12 and z.imag >= 0]
    found.sort(key=lambda mode: mode.damping)
    stable = bool(np.max(np.abs(eig)) < 1.0 + STABILITY_TOLERANCE)
    v_err = math.sqrt(_var(cov, {N_PLANT + 1: 1.0, 1: -1.0})) if cov is not None else math.nan
    u_rms = (math.sqrt((u_row @ cov @ u_row.T).item() + _u_noise(ctrl, r, hooks))
             if cov is not None else math.nan)
    gm, pm, mm = _margins(ad, bd, c, ctrl, tau)
    return LoopAnalysis(point=point, modes=found, stable=stable, converged=converged,
                        innovation_rms=sigma_e, velocity_hat_rms=sigma_v,
                        velocity_error_rms=v_err, u_rms=u_rms, gain_margin=gm,
                        phase_margin_deg=pm, modulus_margin=mm,
                        matrices={"A": a, "W": w, "R": r, "tau": tau, "n_plant": N_PLANT})


def observer_noise(controller: LinearController, point: OperatingPoint, gains, modes, r,
                   hooks: Hooks = Hooks(), iterations: int = 80) -> tuple[float, float]:
    """(sigma of z_0 - x_meas [m], sigma of z_1 [m/s]) of the controller's memory alone.

    The plant held at rest and the readings noisy: ``s+ = As s + Bs n``, the
    describing gains iterated with the covariance as in :func:`analyse`. The
    noise level the injections and sign(v_hat) see before the loop adds its own.
    """
    directions = (1, -1) if point.direction == 0 else (point.direction,)
    sigma_e = 3.0 * math.sqrt(r[0, 0])
    sigma_v = sigma_e / controller.params.sample_time
    for _ in range(iterations):
        coulomb = 0.0 if hooks.coulomb == "large" else describing_gain(0.0, sigma_v)
        mats = [controller.matrices(_with(point, direction=d), gains, modes, sigma_e, coulomb)
                for d in directions]
        a_s, b_s = (sum(m[i] for m in mats) / len(mats) for i in range(2))
        if np.max(np.abs(np.linalg.eigvals(a_s))) >= 1.0 + STABILITY_TOLERANCE:
            break
        cov = stationary_covariance(a_s, b_s @ r @ b_s.T)
        new_e, new_v = math.sqrt(cov[0, 0] + r[0, 0]), math.sqrt(cov[1, 1])
        if abs(new_e / sigma_e - 1) < 1e-4 and abs(new_v / sigma_v - 1) < 1e-4:
            break
        sigma_e, sigma_v = math.sqrt(sigma_e * new_e), math.sqrt(sigma_v * new_v)
    return sigma_e, sigma_v


def stationary_covariance(a: np.ndarray, q: np.ndarray) -> np.ndarray:
    """P with ``P = A P A^T + Q`` (stable A): the state covariance under white noise of Q.

    Solved directly (Kronecker form, exact for these dozen states). The
    pressure-level mode sits at z = 1 - 3e-7 (the internal leakage's 28 s,
    docs/cascade.md), which makes the system ill-conditioned by design;
    scipy's warning about it is silenced here, the result is still finite.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", scipy.linalg.LinAlgWarning)
        return scipy.linalg.solve_discrete_lyapunov(a, q, method="direct")


def _mode(z: complex, tau: float) -> Mode:
    """The mode of eigenvalue ``z`` (z = 0, a deadbeat state, is left out by the caller)."""
    s = complex(np.log(z)) / tau
    return Mode(z, s, abs(s) / (2 * math.pi), -s.real / abs(s) if abs(s) > 0 else 1.0)


def _var(cov, weights: dict) -> float:
    row = np.zeros(cov.shape[0])
    for index, weight in weights.items():
        row[index] = weight
    return float(row @ cov @ row)


def _u_noise(ctrl, r, hooks: Hooks) -> float:
    """Variance of u from this sample's reading (enters u directly, not through the state)."""
    if hooks.computation_delay:
        return 0.0
    d_u = ctrl[3]
    return (d_u @ r @ d_u.T).item()


def stroke_sweep(params: Params, law: str, gains, positions, slopes=(0.0,), directions=(0,),
                 load: float = 200.0, modes=VARIANT_MODES["proposed"],
                 hooks: Hooks = Hooks()) -> list[LoopAnalysis]:
    """:func:`analyse` over every combination of stroke position, friction slope, direction."""
    controller = LinearController(params, law)
    return [analyse(params, law, gains, OperatingPoint(x, load, d, b), modes, hooks, controller)
            for x in positions for b in slopes for d in directions]
