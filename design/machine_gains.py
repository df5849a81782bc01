"""Gains of the paper's law (the reference variant) on a machine: the paper's cascade rule.

A machine folder's ``[controller]`` keys (``hydrosmc machine new``) hold
these: the gains the paper's structure would get on the machine by its own
cascade rules, so the ``paper`` variants (``controller_step_paper``) can be
compared on any machine. They are not the designed gains: those are the
default law's, design/gain_rules.py, analysed by ``hydrosmc design``
(design/analysis/gain_design.py, docs/gain-design.md). The result's
attribute names (``force_gain``, ``position_gain``, ``velocity_gain``,
``lipschitz``) are those of design.gain_rules.ValveAwareDesign.

Rules (the paper's cascade (14)-(19) on the design model, SI):

* force loop (14), ``k_0``: a quarter of the valve's natural frequency, so
  the spool's lag stays outside the force loop, and at most a tenth of the
  Nyquist frequency ``pi / tau``, so the sampled loop stays near the
  continuous one: ``k_0 = min(omega_v / 4, pi / (10 tau))``. On the paper's
  bench (80 Hz valve, 1 ms) this gives 125.7 1/s, the paper's k_0 = 125;
* position loop (16), rule (19) (critically damped error, erratum E-20)
  at ``omega_0 = k_0 / 4``: ``k_p = m_k omega_0^2``, ``k_v = 2 m_k omega_0``.
  With ``omega_0 = k_0/4`` the cascade's cubic ``m s^3 + m k_0 s^2 + k_0 k_v s
  + k_0 k_p`` has the roots ``k_0 (-0.176, -0.412 +- 0.430j)``: damping 0.69
  (the paper's printed gains, k_0 / omega_0 = 0.92, give 0.15:
  docs/cascade.md);
* observer, L of (37): the load's bandwidth and amplitude,
  :func:`design.hosm_observer.load_lipschitz_bound`.

What these rules do not see, and why the paper's law with them tracks a
machine's move only to 5-20 % (docs/your-machine.md): the valve's lag inside
the linearizing law, whose residual acts as an apparent mass ``K_h T / k_0``
far above m_k on a stiff oil column, and the sensor noise in L.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .hosm_observer import load_lipschitz_bound
from .parameters import Params

#: k_0 <= omega_v / VALVE_SEPARATION: the force loop well inside the valve's bandwidth.
VALVE_SEPARATION = 4.0
#: k_0 <= (pi / tau) / NYQUIST_SEPARATION: the force loop well inside the sampling.
NYQUIST_SEPARATION = 10.0
#: omega_0 = k_0 / POSITION_SEPARATION: the position loop well inside the force loop.
POSITION_SEPARATION = 4.0


@dataclass(frozen=True)
class DesignedGains:
    """Gains of one machine (SI).

    Attributes
    ----------
    force_gain : float
        k_0 [1/s].
    position_gain : float
        k_p [N/m].
    velocity_gain : float
        k_v [N s/m].
    lipschitz : float
        L of the observer [m/s^4] (the observer gains are Levant's sequence for it).
    limited_by : str
        What set k_0: ``"valve"`` or ``"sampling"``.
    """

    force_gain: float
    position_gain: float
    velocity_gain: float
    lipschitz: float
    limited_by: str

    def as_dict(self) -> dict[str, float]:
        """``{"k0", "kp", "kv", "L"}``, the names of the simulator's JSON."""
        return {"k0": self.force_gain, "kp": self.position_gain, "kv": self.velocity_gain,
                "L": self.lipschitz}


def design_gains(params: Params, valve_natural_frequency: float | None = None) -> DesignedGains:
    """k_0, k_p, k_v and L of the paper's law for ``params`` (rules of the module docstring).

    Parameters
    ----------
    params : Params
        The machine's parameters; its own gain keys are not read.
    valve_natural_frequency : float, optional
        omega_v [rad/s], the valve's -90 deg frequency. Default: the parameter
        file's (``params.valve_natural_frequency``, once the file has the
        valve's dynamics).
    """
    omega_v = (valve_natural_frequency if valve_natural_frequency is not None
               else getattr(params, "valve_natural_frequency", None))
    if omega_v is None or not omega_v > 0:
        raise ValueError("design_gains needs the valve's natural frequency [rad/s]")
    by_valve = omega_v / VALVE_SEPARATION
    by_sampling = math.pi / params.sample_time / NYQUIST_SEPARATION
    force_gain = min(by_valve, by_sampling)
    omega_0 = force_gain / POSITION_SEPARATION
    return DesignedGains(
        force_gain=force_gain, position_gain=params.moving_mass * omega_0 ** 2,
        velocity_gain=2.0 * params.moving_mass * omega_0,
        lipschitz=load_lipschitz_bound(params),
        limited_by="valve" if by_valve <= by_sampling else "sampling")
