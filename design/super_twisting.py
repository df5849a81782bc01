"""Approach 1 of the paper's open question: a super-twisting outer loop that rejects the load.

The paper (Sect. 1) leaves open whether a sliding-mode controller that
*rejects* the perturbation (approach 1) or the exact perturbation estimate
*compensated* in a classical law (EOFS, approach 2, the paper's choice and
the default law) is better, "depending on [sampling step, noise bounds,
execution time]". This law is approach 1 with everything else equal to the
default law (design/valve_aware.py): the same inner force loop (exact
input-output linearization (11) of the pressure dynamics, force loop (14),
the oil-column damping and the feed-forward of the default law), the same
observer for the velocity, the same PD and friction compensation, the same
gain vector. Only the load term of the force reference (16) differs:

* default law: ``+ F_ext_hat = -m z_2``, the observer's estimate (EOFS);
* this law: ``+ m u_s`` with the super-twisting algorithm (Levant 1993) on
  ``sigma = (v_hat - dx_d) + lambda (x_p - x_d)``::

      u_s = -k_1 |sigma|^(1/2) sign(sigma) + w,   w' = -k_2 sign(sigma).

  With the force loop delivering F_Ld, ``m sigma' = m u_s - F_ext + ...``:
  ``w`` converges to ``F_ext / m`` in finite time for any load with
  ``|d/dt (F_ext / m)| <= C`` (k_1, k_2 Levant's choice for C). ``m w`` is
  output as this law's ``F_ext_hat``: the load the sliding mode has found.

Why super-twisting, not continuous twisting. With the force loop closed,
sigma (a velocity error plus lambda times the position error) has relative
degree one with respect to the force reference, the case the STA is made
for: it needs sigma alone (the velocity from the observer, as the default
law) and one integrator state, and it rejects exactly the class of
perturbations the design has a bound for, a bounded rate of the load
(Bernstein on the band-limited load, rule (R7)). The continuous-twisting
algorithm works on the position error (relative degree two), needs e' and a
two-state integrator and rejects Lipschitz perturbations of the same kind:
more memory and a second derivative of the noisy position, for no larger
class of loads.

Discretization: explicit Euler at the sample time, ``w_{k+1} = w_k - tau
k_2 sign(sigma_k)``, the implementation a PLC runs. Its chattering is the
STA's known discrete accuracy: sigma ~ k_2 tau^2, u_s jumps by ``tau k_2`` per
sample (docs/robustness.md, question 2, has the measured consequences).

Memory. The law keeps the signature and the 6-element memory of the other
laws (design.controller.CONTROLLER_STATE_NAMES), so the C loop, the
campaigns and the wrapper's signature check take it unchanged (re-entrant:
the integrator is an input and an output, never a static). It takes the
velocity from the observer only, so the linear filter's memory slot
``filter_v_prev`` holds ``w`` [m/s^2] and mode ``velocity_from_filter`` is
ignored. lambda, k_1 and k_2 are compiled in, from rule (R7) of
design/gain_rules.py, like the default law's T and c_a.

Rule (R7) is not this law's best on the nominal plant (the observer's L is:
its RMS is flat around the rule); ``controller_step_sta_tuned`` (variant
``super-twisting-tuned``) is the law at the best of a grid search over C and
lambda (:data:`TUNED_FACTORS`), so that the comparison can show whether the
verdict depends on the rule.
"""
from __future__ import annotations

from dataclasses import replace

import casadi as ca

from .gain_rules import super_twisting_design
from .nonlinearities import EXACT, Nonlinearities
from .parameters import Params
from .valve_aware import valve_aware_step_function

#: Name of the law's design function and generated C.
SUPER_TWISTING_LAW = "controller_step_sta"
#: The same law with C and lambda of rule (R7) times :data:`TUNED_FACTORS`.
TUNED_LAW = "controller_step_sta_tuned"
#: (C factor, lambda factor): the best of the 7 x 7 grid search of
#: ``python -m reports.approach_gains`` (C x1/16..4, lambda x1/2..32) on the
#: nominal plant at 1 ms, 0.068 mm against the rule's 0.138 mm. The search,
#: not a rule: for the check that the map's verdict does not hang on (R7).
TUNED_FACTORS = (0.25, 8.0)
#: Index of the memory slot that holds the integrator w (``filter_v_prev``).
INTEGRATOR_SLOT = 5


def super_twisting_step_function(params: Params, linearizing_input: ca.Function,
                                 nonlinear: Nonlinearities = EXACT,
                                 name: str = SUPER_TWISTING_LAW,
                                 rate_factor: float = 1.0,
                                 surface_factor: float = 1.0) -> ca.Function:
    """``controller_step_sta(meas, ref, state, gains, modes) -> (u, state_next, ...)``.

    Inputs, outputs, shapes and units as design.controller.controller_step_function;
    ``state[5]`` is the integrator w [m/s^2] and ``F_ext_hat`` is ``m w`` [N].
    The gains (9,) are the default law's; mode ``load_compensation`` is
    ignored (the load is rejected, never compensated), as is
    ``velocity_from_filter``. ``nonlinear`` replaces the sign and the signed
    power (design/nonlinearities.py), as in the other laws. ``rate_factor``
    and ``surface_factor`` scale C and lambda of rule (R7) (k_1 ~ sqrt(C),
    k_2 ~ C) for the check that the rule is near this law's best
    (reports/approach_map.py); the generated law has both at 1.
    """
    d = super_twisting_design(params)
    d = replace(d, surface_gain=surface_factor * d.surface_gain,
                rate_bound=rate_factor * d.rate_bound,
                gain_1=rate_factor ** 0.5 * d.gain_1, gain_2=rate_factor * d.gain_2)
    m, tau = params.moving_mass, params.sample_time

    def outer_loop(x_p, v_hat, ref, state, f_ext_hat, modes):
        w = state[INTEGRATOR_SLOT]
        sigma = (v_hat - ref[1]) + d.surface_gain * (x_p - ref[0])
        u_s = -d.gain_1 * nonlinear.signed_power(sigma, 0.5) + w
        w_next = w - tau * d.gain_2 * nonlinear.sign(sigma)
        return m * u_s, w_next, m * w

    return valve_aware_step_function(params, linearizing_input, nonlinear, name,
                                     outer_loop=outer_loop)
