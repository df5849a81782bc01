"""The default controller step: the paper's structure with the valve's lag in the derivation.

Why (docs/cascade.md has the evidence). Law (11) cancels the velocity term
``-K_h v`` of the force dynamics ``dF_L/dt = L_f h + L_g h u`` with the
estimate v_hat; K_h (design/valve.py, (V2)) is the oil column's stiffness,
5.5e5 N/m at mid-stroke, 25x the cascade's own ``k_0 k_v``. The spool and the
sample hold deliver that cancellation late by T (V1), so the residual
``K_h (1 - G_v) v ~ K_h T dv/dt``

* acts through the force loop as an apparent mass ``K_h T / k_0`` (14 kg on a
  0.6 kg piston): the paper's loop has a 4 Hz mode with zeta ~0.1, not the
  29 Hz cascade of the ideal valve;
* leaves the oil-column mode (115-230 Hz, above the 80 Hz valve) damped only
  by the seal friction: K_h multiplies the observer's phase error of v_hat at
  that frequency, and the force loop's ``-k_0 F_L`` comes back through the
  valve's -160 deg. Without friction the mode is unstable.

What changes (the paper's law itself stays ``controller_step_paper``,
design/controller.py):

1. ``L_f h`` is evaluated at the lag-advanced reference velocity
   ``dx_d + T ddx_d`` instead of v_hat: feed-forward, free of noise, exact
   through the lag for the reference. The oil column's own stiffness then acts
   on the tracking error, ``F_L (T s^2 + s + k_0) = k_0 F_Ld - K_h (1 + sT) e'``.
2. Position loop from that error dynamics, ``T s^2 + s + K_v``,
   ``K_v = k_0 k_p / K_h``; ``k_p(x) = kp K_h(x) / K_h(x_ref)`` keeps K_v the
   same over the stroke (design/gain_rules.py (R2)).
3. Oil-column damping: ``c_a k_0 m_k (a_hat - ddx_d)`` is added to the force
   rate command, a_hat the observer's acceleration ``(F_L - F_r_hat)/m_k + z_2``.
   At the oil column a_hat follows F_L / m_k, which turns the force loop's
   feedback there from ``-k_0`` into ``-k_0 cos phi_h`` (R4): damping for any
   valve phase. Below the observer's bandwidth a_hat is the true
   acceleration, zero on a stuck piston: no extra force feedback in stick.
4. Coulomb compensation from the reference velocity, in the law and in the
   observer's known input: no sign(v_hat) chattering, and no
   describing-function gain ``F_c0 sqrt(2/pi) / sigma_v`` (530 N s/m at 30 mm/s
   of noise) that comes and goes with the noise level. The sign is a ramp
   over the time the force loop needs, 2/k0, with its rate fed forward
   (:func:`coulomb_ramp`): at a reversal the force loop delivers the 2 F_c0
   swing on time instead of 1/k0 late. The observer's z_2 absorbs the rest of
   the friction, as it absorbs the load.

Same inputs, outputs, state, gains and mode flags as the paper's step; T,
x_ref, K_h(x_ref) and c_a are compiled in (they come from the parameter file,
like the plant constants).
"""
from __future__ import annotations

import casadi as ca

from .baseline import filter_velocity
from .cascade import force_loop_function, force_reference_function
from .gain_rules import valve_aware_design
from .hosm_observer import hosm_observer_update, load_force_estimate
from .model import hydraulic_force
from .nonlinearities import EXACT, Nonlinearities
from .parameters import Params
from .valve import hydraulic_stiffness_function

#: Smallest velocity over which the Coulomb ramp spreads [m/s]: a reference that
#: creeps below 1 um/s without accelerating gets no Coulomb compensation.
RAMP_VELOCITY_FLOOR = 1e-6


def coulomb_ramp(dx_d, ddx_d, k0, nonlinear: Nonlinearities = EXACT):
    """(s, ds/dt): the Coulomb compensation's sign of the reference velocity, as a ramp.

    ``s = sat(dx_d / v_r)`` with ``v_r = max(|ddx_d| / k0, RAMP_VELOCITY_FLOOR)``:
    at a reversal the reference covers v_r in 1/k0, so s goes from -1 to +1
    in 2/k0, the time the force loop needs to deliver a step anyway (rule
    (R6), design/gain_rules.py). Inside the ramp ``ds/dt = ddx_d / v_r``
    (= k0 sign(ddx_d); the reference's jerk is not known and neglected), fed
    forward into the force-rate command so that the loop delivers the ramp
    without lagging it. ``nonlinear.sign`` replaces the saturation's inner
    sign for the analysis (at rest the ramp and its rate are zero).
    """
    band = ca.fmax(ca.fabs(ddx_d) * (1.0 / k0), RAMP_VELOCITY_FLOOR)
    ratio = dx_d / band
    inside = ca.fabs(ratio) < 1
    s = ca.if_else(inside, ratio, nonlinear.sign(dx_d))
    return s, ca.if_else(inside, ddx_d / band, 0)


def valve_aware_step_function(params: Params, linearizing_input: ca.Function,
                              nonlinear: Nonlinearities = EXACT,
                              name: str = "controller_step",
                              outer_loop=None) -> ca.Function:
    """``controller_step(meas, ref, state, gains, modes) -> (u, state_next, ...)``.

    Outputs in order: ``u, state_next, v_hat, F_ext_hat, F_r_hat, u_unsat``;
    shapes and units as design.controller.controller_step_function. ``kp`` is
    the position gain at mid-stroke (scheduled with K_h(x), (R2)).
    ``linearizing_input`` is the design's law (11), ``(x, v) -> u``.
    ``nonlinear`` replaces the observer's signed powers and the Coulomb sign
    (design/nonlinearities.py; only the sampled-loop analysis does).

    ``outer_loop`` (default None: the observer's load estimate, compensated)
    replaces how the load enters the force reference: a callable
    ``(x_p, v_hat, ref, state, f_ext_hat, modes) -> (F_ext term [N], state[5]
    next, F_ext_hat output [N])``, for the super-twisting law
    (design/super_twisting.py) that rejects the load instead; everything else
    (inner force loop, observer, damping, feed-forward) is this law's. With an
    ``outer_loop`` the velocity is always the observer's z_1 (mode
    ``velocity_from_filter`` is ignored): the filter's memory slot holds the
    outer loop's state.
    """
    d = valve_aware_design(params)
    stiffness = hydraulic_stiffness_function(params)
    meas, ref, state = ca.SX.sym("meas", 3), ca.SX.sym("ref", 3), ca.SX.sym("state", 6)
    gains, modes = ca.SX.sym("gains", 9), ca.SX.sym("modes", 3)
    x_p, p_a, p_b = meas[0], meas[1], meas[2]
    k0, kp, kv, nu, f_c0 = (gains[i] for i in range(5))
    mu = gains[5:9]
    z = state[0:4]
    m = params.moving_mass

    x_meas = ca.vertcat(x_p, 0, p_a, p_b)
    f_l = hydraulic_force(params, x_meas)
    v_filter = filter_velocity(params, x_p, state[4], state[5])
    # the super-twisting law keeps its integrator where the filter's memory is: z_1 only
    v_hat = ca.if_else(modes[2] > 0.5, v_filter, z[1]) if outer_loop is None else z[1]
    # Coulomb part from the reference velocity, ramped over 2/k0 (4.); viscous at the estimate
    ramp, ramp_rate = coulomb_ramp(ref[1], ref[2], k0, nonlinear)
    coulomb = f_c0 * ramp
    f_r_hat = nu * v_hat + coulomb
    f_ext_hat = load_force_estimate(params, z)
    kp_here = kp * stiffness(x_meas) * (1.0 / d.stiffness_reference)        # (2.)
    if outer_loop is None:
        f_ext_term, memory_next = modes[0] * f_ext_hat, v_filter
    else:
        f_ext_term, memory_next, f_ext_hat = outer_loop(x_p, v_hat, ref, state, f_ext_hat,
                                                        modes)

    f_ld = force_reference_function(params)(
        x_p, v_hat, ref[0], ref[1], ref[2],
        f_ext_term, modes[1] * f_r_hat, kp_here, kv)
    known_accel = (f_l - (nu * z[1] + coulomb)) / m
    accel_hat = known_accel + z[2]                                           # a_hat
    v = (force_loop_function()(f_ld, f_l, k0)
         + d.acceleration_factor * k0 * m * (accel_hat - ref[2])             # (3.)
         + modes[1] * f_c0 * ramp_rate)                                      # (4.) its rate
    v_feedforward = ref[1] + d.lag * ref[2]                                  # (1.)
    u_unsat = linearizing_input(ca.vertcat(x_p, v_feedforward, p_a, p_b), v)
    u = ca.fmin(ca.fmax(u_unsat, -1), 1)

    z_next = hosm_observer_update(params, z, x_p, known_accel, mu, nonlinear.signed_power)
    state_next = ca.vertcat(z_next, x_p, memory_next)
    return ca.Function(
        name, [meas, ref, state, gains, modes],
        [u, state_next, v_hat, f_ext_hat, f_r_hat, u_unsat],
        ["meas", "ref", "state", "gains", "modes"],
        ["u", "state_next", "v_hat", "F_ext_hat", "F_r_hat", "u_unsat"],
        nonlinear.function_options())
