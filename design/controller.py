"""The controller step of the paper (Fig. 5), the variants and their gains.

Two laws with one signature. ``controller_step`` (design/valve_aware.py) is
the default: the paper's structure with the valve's lag in the derivation, so
the loop does not borrow its damping from the seal friction (docs/cascade.md);
its gains come from design/gain_rules.py. ``controller_step_paper``
(:func:`controller_step_function`, this module) is the paper's law as
printed, with the paper's gains: the reference variant that reproduces the
paper's experiments. Both share the observer, the filter and the gain layout. A third law,
``controller_step_sta`` (design/super_twisting.py), is the default law with a
super-twisting outer loop that rejects the load instead of compensating the
observer's estimate (approach 1 of the paper's open question, variant
``super-twisting``); it runs the default law's gain vector (rule (R7)).

The paper's step, per sample k, from the measured position and chamber pressures:

1. velocity estimate: HOSM observer z_1 (default) or the linear filter (41);
2. friction compensation F_r_hat from the static model (21) at that velocity;
3. load estimate F_ext_hat = -m_k z_2 (errata (38));
4. force reference (16), inner force loop (14), linearizing law (11);
5. saturation of u to [-1, 1];
6. observer update (39, corrected) and filter memory for step k+1.

The observer always subtracts the friction model from its known input (so z_2
sees the load alone); the mode flags only decide what the control law uses.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from .baseline import filter_velocity
from .cascade import force_loop_function, force_reference_function
from .friction import friction_force
from .gain_rules import valve_aware_gains
from .hosm_observer import default_observer_gains, hosm_observer_update, load_force_estimate
from .model import hydraulic_force
from .nonlinearities import EXACT, Nonlinearities
from .parameters import Params
from .super_twisting import SUPER_TWISTING_LAW, TUNED_LAW

MEAS_NAMES = ("x_p", "p_A", "p_B")
REF_NAMES = ("x_d", "dx_d", "ddx_d")
CONTROLLER_STATE_NAMES = ("z0", "z1", "z2", "z3", "filter_x_prev", "filter_v_prev")
GAIN_NAMES = ("k0", "kp", "kv", "nu", "F_c0", "mu0", "mu1", "mu2", "mu3")
MODE_NAMES = ("load_compensation", "friction_compensation", "velocity_from_filter")

#: The default law's design function (and generated C); the paper's law; the
#: super-twisting law (approach 1, design/super_twisting.py).
DEFAULT_LAW = "controller_step"
PAPER_LAW = "controller_step_paper"

#: Mode flags of the variants compared in the experiments: the paper's three
#: comparisons, each with the default law and (``paper-`` prefix, "paper" for
#: the proposed one) with the paper's law and gains.
VARIANT_MODES = {
    "proposed": (1.0, 1.0, 0.0),
    "no-compensation": (0.0, 1.0, 0.0),
    "linear-filter": (0.0, 1.0, 1.0),
    "paper": (1.0, 1.0, 0.0),
    "paper-no-compensation": (0.0, 1.0, 0.0),
    "paper-linear-filter": (0.0, 1.0, 1.0),
    # approach 1: the load rejected by the super-twisting outer loop, never compensated
    "super-twisting": (0.0, 1.0, 0.0),
    "super-twisting-tuned": (0.0, 1.0, 0.0),
}
#: Variant -> law of the super-twisting variants (approach 1).
SUPER_TWISTING_VARIANTS = {"super-twisting": SUPER_TWISTING_LAW,
                           "super-twisting-tuned": TUNED_LAW}
#: The variants of the paper's three comparisons (what the experiments run by default).
PAPER_COMPARISONS = tuple(v for v in VARIANT_MODES if v not in SUPER_TWISTING_VARIANTS)


def variant_law(variant: str) -> str:
    """Name of the design function (and generated C) that ``variant`` runs."""
    if variant not in VARIANT_MODES:
        raise KeyError(f"unknown variant {variant!r}; choose one of {', '.join(VARIANT_MODES)}")
    if variant in SUPER_TWISTING_VARIANTS:
        return SUPER_TWISTING_VARIANTS[variant]
    return PAPER_LAW if variant.startswith("paper") else DEFAULT_LAW


def law_gains(params: Params, law: str, observer_gains=None) -> np.ndarray:
    """Default gain vector (9,) of ``law`` (:data:`DEFAULT_LAW`, :data:`PAPER_LAW` or
    :data:`SUPER_TWISTING_LAW`).

    The super-twisting laws run the default law's vector: the same rules
    (R1)-(R6) (design/gain_rules.py); their own constants (R7) are compiled in.
    """
    if law in (DEFAULT_LAW, *SUPER_TWISTING_VARIANTS.values()):
        return default_gains(params, observer_gains)
    if law == PAPER_LAW:
        return paper_gains(params, observer_gains)
    raise KeyError(f"unknown law {law!r}; choose {DEFAULT_LAW}, {PAPER_LAW}, "
                   f"{SUPER_TWISTING_LAW} or {TUNED_LAW}")


def default_gains(params: Params, observer_gains=None) -> np.ndarray:
    """Gain vector (9,) of the default controller, in the order of :data:`GAIN_NAMES`.

    Derived from the parameter file by design/gain_rules.py (k_0, k_p, k_v and
    the observer's L); friction values from the file; the observer gains
    ``observer_gains`` instead of the designed ones if given.
    """
    return valve_aware_gains(params, observer_gains)


def paper_gains(params: Params, observer_gains=None) -> np.ndarray:
    """Gain vector (9,) of the paper's law (``controller_step_paper``), :data:`GAIN_NAMES` order.

    Cascade gains and friction values come from the parameter file (the
    paper's printed k_0, k_p, k_v); the observer gains default to the designed
    ones (:func:`design.hosm_observer.default_observer_gains`: Levant's sequence
    with L from the bench's load limits) unless given. The paper's printed
    preset diverges on this plant in SI with loads of a few hundred N
    (tests/test_hosm_observer.py).
    """
    mu = default_observer_gains(params) if observer_gains is None else observer_gains
    return np.array([params.force_gain, params.position_gain, params.velocity_gain,
                     params.friction_viscous, params.friction_coulomb, *mu], dtype=float)


def initial_state(params: Params, x_p0: float | ca.SX) -> np.ndarray:
    """Controller memory (6,) for a piston at rest at ``x_p0`` [m].

    ``params`` supplies the stroke: a numeric start position that is not
    finite or outside ``[0, stroke]`` is a wiring or unit error (mm for m)
    and raises :class:`ValueError` instead of starting the observer far off.
    A casadi symbol is passed through unchecked (codegen traces this function
    into ``controller_initial_state``; the C wrapper checks its input itself).
    """
    if isinstance(x_p0, (int, float, np.integer, np.floating)):
        if not np.isfinite(x_p0) or not 0.0 <= x_p0 <= params.stroke:
            raise ValueError(f"start position {x_p0!r} m is not within the stroke "
                             f"[0, {params.stroke!r}] m")
    return np.array([x_p0, 0.0, 0.0, 0.0, x_p0, 0.0])


def controller_step_function(params: Params, linearizing_input: ca.Function,
                             nonlinear: Nonlinearities = EXACT,
                             name: str = PAPER_LAW) -> ca.Function:
    """``controller_step_paper(meas, ref, state, gains, modes) -> (u, state_next, ...)``.

    The paper's law. Outputs in order: ``u, state_next, v_hat, F_ext_hat,
    F_r_hat, u_unsat``. ``nonlinear`` replaces the observer's signed powers
    and the Coulomb sign (design/nonlinearities.py; only the sampled-loop
    analysis does).

    Shapes: meas (3,) [m, Pa, Pa]; ref (3,) [m, m/s, m/s^2]; state (6,);
    gains (9,); modes (3,) flags, 1 = on. Outputs: u in [-1, 1], the next
    state (6,), v_hat [m/s], F_ext_hat [N], F_r_hat [N], u before saturation.
    ``linearizing_input`` is the design's law (11), ``(x, v) -> u``; the
    estimated state [x_p, v_hat, p_A, p_B] is fed to it.
    """
    meas, ref, state = ca.SX.sym("meas", 3), ca.SX.sym("ref", 3), ca.SX.sym("state", 6)
    gains, modes = ca.SX.sym("gains", 9), ca.SX.sym("modes", 3)
    x_p, p_a, p_b = meas[0], meas[1], meas[2]
    k0, kp, kv, nu, f_c0 = (gains[i] for i in range(5))
    mu = gains[5:9]
    z = state[0:4]

    x_meas = ca.vertcat(x_p, 0, p_a, p_b)
    f_l = hydraulic_force(params, x_meas)
    v_filter = filter_velocity(params, x_p, state[4], state[5])
    v_hat = ca.if_else(modes[2] > 0.5, v_filter, z[1])
    f_r_hat = friction_force(v_hat, nu, f_c0, nonlinear.sign)
    f_ext_hat = load_force_estimate(params, z)

    f_ld = force_reference_function(params)(
        x_p, v_hat, ref[0], ref[1], ref[2],
        modes[0] * f_ext_hat, modes[1] * f_r_hat, kp, kv)
    v = force_loop_function()(f_ld, f_l, k0)
    u_unsat = linearizing_input(ca.vertcat(x_p, v_hat, p_a, p_b), v)
    u = ca.fmin(ca.fmax(u_unsat, -1), 1)

    observer_friction = friction_force(z[1], nu, f_c0, nonlinear.sign)
    known_accel = (f_l - observer_friction) / params.moving_mass
    z_next = hosm_observer_update(params, z, x_p, known_accel, mu, nonlinear.signed_power)
    state_next = ca.vertcat(z_next, x_p, v_filter)
    return ca.Function(
        name, [meas, ref, state, gains, modes],
        [u, state_next, v_hat, f_ext_hat, f_r_hat, u_unsat],
        ["meas", "ref", "state", "gains", "modes"],
        ["u", "state_next", "v_hat", "F_ext_hat", "F_r_hat", "u_unsat"],
        nonlinear.function_options())
