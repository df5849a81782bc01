"""Model-based HOSM observer of velocity and load force, Eqs. (34)-(39), n = 3.

The piston obeys ``x_p'' = (F_L - F_r - F_ext) / m_k``. The observer is the
3rd-order Levant differentiator of the measured position in which z_1 carries
the known acceleration ``a_known = (F_L - F_r_hat) / m_k``, so that
``z_2 -> -F_ext / m_k`` and ``z_3 -> -F_ext' / m_k`` (error definitions of (36)).

The update is :func:`design.differentiator.differentiator_step_expr` (one source of
truth for (32)) with the known input ``b = (0, a_known, 0)``. Compared with the
print:

* exponents ``(3/4, 2/4, 1/4, 0)`` of |e_0| as in (36) (errata (35): the print's
  (35) has 1/4 in the z_0 row);
* every Taylor term uses the full derivative of the state it advances: the
  second derivative of x_1 is ``z_2 + a_known``, not z_2 alone (errata (39));
  ``a_known`` is held over the sample (its own derivative is not available
  from one sample and is neglected: a half-sample lag ``tau/2 dF_L/dt`` of the
  force estimate);
* ``F_ext_hat = -m_k z_2``, the sign that ``e_2 = z_2 + F_ext/m_k`` implies
  (errata (38): printed ``+m_k z_2``).

Default gains (:func:`default_observer_gains`): Levant's sequence with the
Lipschitz constant of (37) derived from the bench (:func:`load_lipschitz_bound`,
derivation in docs/observer.md).
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from .differentiator import differentiator_step_expr, levant_gains, signed_power
from .parameters import Params

OBSERVER_ORDER = 3


def hosm_observer_update(params: Params, z, x_p, known_acceleration, mu, power=signed_power):
    """One sample of the discrete observer (39), corrected.

    Parameters
    ----------
    params : Params
        Supplies the sample time tau [s].
    z : casadi.SX (4,)
        Observer state [z_0 (m), z_1 (m/s), z_2 (m/s^2), z_3 (m/s^3)] at step k.
    x_p : casadi.SX
        Measured position at step k [m].
    known_acceleration : casadi.SX
        ``(F_L - F_r_hat) / m_k`` at step k [m/s^2].
    mu : casadi.SX (4,)
        Gains mu_0 .. mu_3.
    power : callable
        The injections' signed power (design.differentiator.differentiator_step_expr).

    Returns
    -------
    casadi.SX (4,)
        State at step k+1.
    """
    return differentiator_step_expr(z, x_p, params.sample_time, [mu[i] for i in range(4)],
                                    known_input=[0.0, known_acceleration, 0.0], power=power)


def load_force_estimate(params: Params, z):
    """F_ext_hat = -m_k z_2 [N]: the sign that e_2 = z_2 + F_ext/m_k implies (errata (38))."""
    return -params.moving_mass * z[2]


def hosm_observer_function(params: Params) -> ca.Function:
    """``hosm_observer(z, x_p, F_L, F_r, mu) -> (z_next, v_hat, F_ext_hat)``.

    ``F_L`` is the measured hydraulic force and ``F_r`` the friction
    compensation [N]; ``v_hat = z_1`` [m/s] and ``F_ext_hat`` [N] are the
    estimates at step k (from the state before the update).
    """
    z, mu = ca.SX.sym("z", 4), ca.SX.sym("mu", 4)
    x_p, f_l, f_r = ca.SX.sym("x_p"), ca.SX.sym("F_L"), ca.SX.sym("F_r")
    known = (f_l - f_r) / params.moving_mass
    return ca.Function(
        "hosm_observer", [z, x_p, f_l, f_r, mu],
        [hosm_observer_update(params, z, x_p, known, mu), z[1], load_force_estimate(params, z)],
        ["z", "x_p", "F_L", "F_r", "mu"], ["z_next", "v_hat", "F_ext_hat"])


def load_amplitude_bound(params: Params) -> float:
    """Largest load deviation from its mid value the observer is designed for [N].

    ``[observer] load_force_amplitude`` of the parameter file: ``|F_ext -
    F_mid| <= F_amp``. It is the load's bound, not a sensor's: nothing caps it
    (a machine file takes it from the datasheet's ``[load] max_force_n``,
    :mod:`design.datasheet`). On the paper's bench it is half the range of
    loads the piston balances, ``(F_push + F_pull) / 2`` with
    ``F_push = A_k (p_s - alpha p_t)`` (:attr:`Params.max_piston_force`) and
    ``F_pull = A_k (alpha p_s - p_t)`` (:attr:`Params.max_pull_force`): a
    load outside that range drives the piston into an end stop.
    """
    return params.observer_load_amplitude


def lipschitz_bound(params: Params, force_amplitude: float) -> float:
    """L of (37) for forces of amplitude ``force_amplitude`` [N]: ``omega_b^2 F_amp / m_k`` [m/s^4].

    Bernstein's inequality: a force band-limited to ``omega_b`` (the load
    cylinder's force-loop bandwidth, ``[observer] load_bandwidth_hz``) whose
    deviation from its mid value is at most ``F_amp`` has
    ``|F''| <= omega_b^2 F_amp``; z_2 of the observer tracks ``-F / m_k``.
    One rule for every run: the loaded experiments
    (:func:`load_lipschitz_bound`) and the unloaded identification run
    (``sim.friction_id.identification_observer_gains``).
    """
    if not force_amplitude > 0:
        raise ValueError(f"force amplitude must be positive, got {force_amplitude!r} N")
    return params.observer_load_bandwidth ** 2 * force_amplitude / params.moving_mass


def load_lipschitz_bound(params: Params) -> float:
    """L of (37) for the bench's whole load range [m/s^4].

    :func:`lipschitz_bound` with ``F_amp`` = :func:`load_amplitude_bound`.
    """
    return lipschitz_bound(params, load_amplitude_bound(params))


def default_observer_gains(params: Params) -> np.ndarray:
    """mu_0 .. mu_3: Levant's (2003) sequence scaled with :func:`load_lipschitz_bound`."""
    return levant_gains(OBSERVER_ORDER, load_lipschitz_bound(params))
