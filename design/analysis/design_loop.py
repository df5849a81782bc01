"""The sampled closed loop on the *design* model as one casadi.Function.

Used to verify the observers and estimators quickly: one sample (controller
step, then the design plant over tau with the plant's own friction (21)
evaluated at every RK4 stage) is a casadi.Function, and ``mapaccum`` turns it
into a Function over N samples that runs without a Python loop. The truth
plant with its extra effects lives in ``sim/``; this is the model the
paper's controller was designed for. The design model has no valve, so the
loop closes it with the paper's law (``Design.controller_step_paper``, gains
design.controller.paper_gains): the default law presumes the valve lag it is
derived for (design/valve_aware.py) and is analysed with its valve in
design.analysis.sampled_loop.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from design.controller import VARIANT_MODES, initial_state
from design.discretization import DEFAULT_PLANT_SUBSTEPS, rk4_step
from design.friction import friction_force
from design.model import hydraulic_force

LOOP_LOG_NAMES = ("v_hat", "F_ext_hat", "F_r_hat", "u")


def plant_step_with_friction_function(design, viscous: float, coulomb: float,
                                      substeps: int = DEFAULT_PLANT_SUBSTEPS) -> ca.Function:
    """``plant_step_friction(x, u, F_ext) -> x_next``: one sample of the design plant.

    Friction ``viscous * v + coulomb * sign(v)`` [N] is evaluated at every
    RK4 stage (not held over the sample), so the plant reverses friction
    exactly when its velocity crosses zero (to the substep).
    """
    x, u, f_ext = ca.SX.sym("x", 4), ca.SX.sym("u"), ca.SX.sym("F_ext")
    rhs = design.plant_rhs

    def rhs_friction(state, u_in, f_in):
        return rhs(state, u_in, f_in, friction_force(state[1], viscous, coulomb))

    h = design.params.sample_time / substeps
    x_next = x
    for _ in range(substeps):
        x_next = rk4_step(rhs_friction, x_next, (u, f_ext), h)
    return ca.Function("plant_step_friction", [x, u, f_ext], [x_next],
                       ["x", "u", "F_ext"], ["x_next"])


def closed_loop_sample_function(design, viscous: float, coulomb: float) -> ca.Function:
    """``closed_loop_sample(xc, ref, F_ext, noise, gains, modes) -> (xc_next, log)``.

    ``xc`` (10,) stacks the plant state [x_p, v_p, p_A, p_B] and the controller
    memory (6,); ``noise`` (3,) is added to the measurements [x_p (m), p_A,
    p_B (Pa)]; ``log`` (4,) holds :data:`LOOP_LOG_NAMES` of this sample.
    """
    xc, ref, f_ext = ca.SX.sym("xc", 10), ca.SX.sym("ref", 3), ca.SX.sym("F_ext")
    noise, gains, modes = ca.SX.sym("noise", 3), ca.SX.sym("gains", 9), ca.SX.sym("modes", 3)
    x, state = xc[0:4], xc[4:10]
    meas = ca.vertcat(x[0], x[2], x[3]) + noise
    u, state_next, v_hat, f_ext_hat, f_r_hat, _ = design.controller_step_paper(
        meas, ref, state, gains, modes)
    plant = plant_step_with_friction_function(design, viscous, coulomb)
    x_next = plant(x, u, f_ext)
    return ca.Function("closed_loop_sample", [xc, ref, f_ext, noise, gains, modes],
                       [ca.vertcat(x_next, state_next), ca.vertcat(v_hat, f_ext_hat, f_r_hat, u)],
                       ["xc", "ref", "F_ext", "noise", "gains", "modes"], ["xc_next", "log"])


def simulate_closed_loop(design, x0, controller_state0, reference, load, gains, modes,
                         noise=None, viscous=None, coulomb=None):
    """Run the design-model loop over N samples.

    Parameters
    ----------
    design : Design
    x0 : array (4,)
        Plant state at t = 0.
    controller_state0 : array (6,)
    reference : array (N, 3)
        x_d [m], dx_d [m/s], ddx_d [m/s^2] per sample.
    load : array (N,)
        F_ext [N] per sample (held over the sample).
    gains : array (9,), modes : array (3,)
    noise : array (N, 3), optional
        Measurement noise added to x_p [m], p_A, p_B [Pa].
    viscous, coulomb : float, optional
        Plant friction; default the parameter file's identified values.

    Returns
    -------
    states : ndarray (N+1, 10)
        Plant state and controller memory at t_0 .. t_N.
    log : ndarray (N, 4)
        :data:`LOOP_LOG_NAMES` at t_0 .. t_(N-1).
    """
    p = design.params
    viscous = p.friction_viscous if viscous is None else viscous
    coulomb = p.friction_coulomb if coulomb is None else coulomb
    reference = np.asarray(reference, dtype=float)
    n = reference.shape[0]
    noise = np.zeros((n, 3)) if noise is None else np.asarray(noise, dtype=float)
    sample = closed_loop_sample_function(design, viscous, coulomb)
    run = sample.mapaccum("closed_loop", n)
    xc0 = np.concatenate([np.asarray(x0, float), np.asarray(controller_state0, float)])
    xc, log = run(xc0, reference.T, np.asarray(load, float)[None, :], noise.T,
                  np.repeat(np.asarray(gains, float)[:, None], n, axis=1),
                  np.repeat(np.asarray(modes, float)[:, None], n, axis=1))
    states = np.vstack([xc0, np.array(xc).T])
    return states, np.array(log).T


def identification_sample_function(design, id_gains, velocity_source: str = "observer"
                                   ) -> ca.Function:
    """``identification_sample(xs, ref, noise, gains) -> (xs_next, log)``: on-line identification.

    The controller of Fig. 5 (mode "proposed") runs with the *current*
    friction estimates as its friction gains (certainty equivalence, clipped
    at zero) while :attr:`Design.friction_id_step` is updated from the
    measured F_L and a velocity estimate: ``"observer"`` = the load observer's
    v_hat = z_1 (controller output), ``"differentiator"`` = the model-free
    :attr:`Design.position_differentiator` with the observer's gains.

    ``xs`` (17,) = plant (4), controller memory (6), estimator state (3),
    position-differentiator state (4); ``gains`` (9,) the controller gains whose
    friction entries are replaced by the estimates; ``log`` (4,) =
    [v_hat used by the estimator, true v_p, nu_hat, F_c0_hat].
    """
    p = design.params
    xs, ref = ca.SX.sym("xs", 17), ca.SX.sym("ref", 3)
    noise, gains = ca.SX.sym("noise", 3), ca.SX.sym("gains", 9)
    x, state, theta, z_diff = xs[0:4], xs[4:10], xs[10:13], xs[13:17]
    meas = ca.vertcat(x[0], x[2], x[3]) + noise
    adapted = ca.vertcat(gains[0:3], ca.fmax(theta[1], 0), ca.fmax(theta[2], 0), gains[5:9])
    u, state_next, v_hat, _, _, _ = design.controller_step_paper(
        meas, ref, state, adapted, ca.DM(VARIANT_MODES["proposed"]))
    z_diff_next, v_diff = design.position_differentiator(z_diff, meas[0], gains[5:9])
    velocity = v_hat if velocity_source == "observer" else v_diff
    if velocity_source not in ("observer", "differentiator"):
        raise ValueError(f"unknown velocity source {velocity_source!r}")
    f_l = hydraulic_force(p, ca.vertcat(meas[0], 0.0, meas[1], meas[2]))
    theta_next = design.friction_id_step(theta, velocity, f_l, ca.DM(id_gains))
    plant = plant_step_with_friction_function(design, p.friction_viscous, p.friction_coulomb)
    x_next = plant(x, u, 0.0)
    return ca.Function(
        "identification_sample", [xs, ref, noise, gains],
        [ca.vertcat(x_next, state_next, theta_next, z_diff_next),
         ca.vertcat(velocity, x[1], theta[1], theta[2])],
        ["xs", "ref", "noise", "gains"], ["xs_next", "log"])


def simulate_identification(design, x0, reference, gains, id_gains, noise=None,
                            velocity_source: str = "observer"):
    """Run :func:`identification_sample_function` over N samples, unloaded.

    Parameters
    ----------
    x0 : array (4,)
        Plant state at t = 0 (at rest).
    reference : array (N, 3)
    gains : array (9,)
        Controller gains; the friction entries are ignored (estimated).
    id_gains : array (7,)
        Estimator gains (:func:`design.friction_id.friction_id_gains`).
    noise : array (N, 3), optional

    Returns
    -------
    states : ndarray (N+1, 17)
    log : ndarray (N, 4)
        [v_hat fed to the estimator, true v_p, nu_hat, F_c0_hat] at t_0 .. t_(N-1).
    """
    reference = np.asarray(reference, dtype=float)
    n = reference.shape[0]
    noise = np.zeros((n, 3)) if noise is None else np.asarray(noise, dtype=float)
    x0 = np.asarray(x0, dtype=float)
    xs0 = np.concatenate([x0, initial_state(design.params, x0[0]), np.zeros(3),
                          [x0[0], 0.0, 0.0, 0.0]])
    run = identification_sample_function(design, id_gains, velocity_source).mapaccum(
        "identification", n)
    xs, log = run(xs0, reference.T, noise.T, np.repeat(np.asarray(gains, float)[:, None], n, 1))
    return np.vstack([xs0, np.array(xs).T]), np.array(log).T
