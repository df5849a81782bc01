"""Gains of the default (valve-aware) controller, derived from the parameter file alone.

``valve_aware_design(params)`` applies the rules below; nothing is tuned per
bench. Symbols: T the valve-plus-hold lag (V1) and K_h(x) the oil column's
stiffness (V2) of design/valve.py, omega_h = sqrt(K_h / m_k), m = m_k.
The law they are made for is design/valve_aware.py (docs/cascade.md has the
mechanism and the plots).

(R1) Force loop. With the valve lag ``G ~ 1/(1 + s T)`` the force loop
     (14) through law (11) is ``F_L (T s^2 + s + k_0) = k_0 F_Ld``: damping
     1/sqrt(2) for ``k_0 = 1/(2 T)``. The lag model holds only well below the
     oil column, hence a separation from the slowest one:

         k_0 = min(1 / (2 T), omega_h,min / OIL_COLUMN_SEPARATION).

(R2) Position loop. The law feeds the oil column's own stiffness the tracking
     error (L_f h at the reference velocity), so the force loop becomes
     ``F_L (T s^2 + s + k_0) = k_0 F_Ld - K_h (1 + s T) s e``; with Newton and
     (16) the error obeys the quartic

         (T s^2 + s + k_0)(m s^2 + k_v s + k_p) + K_h s (1 + s T) = 0.

     Its slow pair is ``a_2 s^2 + a_1 s + a_0`` with ``a_2 ~ T (K_h + k_p)``,
     ``a_1 ~ K_h + k_p``, ``a_0 = k_0 k_p`` (m, k_v small against K_h T, K_h),
     i.e. with ``kappa = k_p / K_h``:

         zeta^2 = (1 + kappa) / (4 k_0 T kappa),   omega^2 = k_0 kappa / (T (1 + kappa)).

     ``k_p = K_h`` (kappa = 1) makes it critically damped at k_0 = 1/(2 T)
     (a double pole at -k_0) and keeps zeta >= 1 for any smaller k_0; a larger
     k_p buys little speed (omega^2 saturates at k_0 / T) for more noise:

         k_p(x) = K_h(x).

     ``kp`` (the run-time gain) is the value at mid-stroke x_ref; the law
     schedules it with ``K_h(x) / K_h(x_ref)``.

(R3) Velocity gain: rule (19) with omega_0 = k_0, ``k_v = 2 m k_0`` (a small
     term: K_h already damps the error; a large k_v would bring the noisy
     v_hat back into a high-gain path) when the valve is clearly slower than
     the oil column, phi_h <= -120 deg (c_a >= VELOCITY_FEEDBACK_MIN_FACTOR of
     (R4)); else ``k_v = 0``. With the valve near the oil column (phi_h
     between -90 and -120 deg) the k_0 k_v v_hat term reaches the oil column
     with a phase that removes the damping (R4) adds: the sampled loop
     (design.analysis.sampled_loop) of the mobile boom example, 30 Hz valve
     on a 32-71 Hz oil column, phi_h = -101 deg, has its oil column at
     zeta -0.055 at mid-stroke with 2 m k_0 and is stable without it, and on
     its frictionless truth plant the move saturates 47 % of the time
     against 0 % (docs/gain-design.md has the numbers).

(R4) Oil-column damping. At omega_h the observer's acceleration estimate
     follows F_L / m, so the force feedback there is ``-(1 - c_a) k_0``; it
     damps through the valve-plus-hold phase phi_h = phase at omega_h(x_ref)
     when its gain is ``-k_0 cos phi_h``:

         c_a = 1 - cos phi_h.

     For a valve slower than the oil column (phi_h below -90 deg) this is
     positive force feedback at omega_h, the sign that damps through such a
     lag; for a fast valve it tends to 0 (the paper's -k_0).

(R5) Observer. L = min(load bound (37), noise bound): the load bound is
     design.hosm_observer.load_lipschitz_bound; the noise bound keeps Levant's
     velocity accuracy ``L^(1/4) eps^(3/4)`` (order-one constant, eps =
     NOISE_PEAK_FACTOR x the position reading's RMS error) within ``[observer]
     velocity_noise_budget_mm_s``: ``L = (v_b / eps^(3/4))^4``. mu from
     Levant's sequence.

(R6) Coulomb compensation ramped at reversals over the force loop's own
     time, 2/k_0, with its rate fed forward (design.valve_aware.coulomb_ramp):
     no extra number.

(R7) The super-twisting variant (approach 1, design/super_twisting.py) by the
     same rules: k_0, k_p, k_v, nu, F_c0 and mu are (R1)-(R6) unchanged (the
     same gain vector); its own numbers come from the SAME load class the
     observer is made for, {F: |F - F_mid| <= F_amp, band-limited to omega_b},
     with F_amp capped exactly as (R5) caps L. The observer needs
     ``|d^2/dt^2 (F/m)| <= L = omega_b^2 F_amp / m`` (37); the super-twisting
     law needs one derivative less (Bernstein again),

         C = |d/dt (F/m)| <= omega_b F_amp / m = L / omega_b,

     with L the observer's (R5) value, and its gains are Levant's sequence for
     that bound, the same sequence the observer's mu come from:
     ``(k_1, k_2) = levant_gains(1, C) = (1.5 sqrt(C), 1.1 C)``. Its sliding
     surface ``sigma = e' + lambda e`` has the position loop's bandwidth,
     ``lambda = K_v`` of (R2) (= k_0): both variants close the position loop at
     the same bandwidth and are designed for the same load bound.

What a parameter set needs for the rules to hold is in docs/cascade.md
("When the rules hold").
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from .differentiator import levant_gains
from .hosm_observer import OBSERVER_ORDER, load_lipschitz_bound
from .parameters import Params
from .valve import (
    hydraulic_stiffness_function,
    oil_column_frequency,
    slowest_oil_column,
    stiffness_at,
    valve_lag,
    valve_phase,
)

#: (R1) k_0 <= omega_h,min / 4: the lag model of the valve (and the quartic of
#: (R2)) treats the oil column as fast against the force loop; a factor 4 keeps
#: it so. Not active on the paper's bench (1/(2T) = 152 1/s < 725/4).
OIL_COLUMN_SEPARATION = 4.0
#: (R3) c_a = 1 - cos phi_h from which on the velocity gain 2 m k_0 is kept:
#: phi_h <= -120 deg, the valve clearly slower than the oil column.
VELOCITY_FEEDBACK_MIN_FACTOR = 1.0 - math.cos(math.radians(-120.0))
#: (R5) Noise amplitude over RMS for the observer's accuracy law (Gaussian: 3 sigma).
NOISE_PEAK_FACTOR = 3.0


@dataclass(frozen=True)
class ValveAwareDesign:
    """The numbers of rules (R1)-(R5) for one parameter set (SI units)."""

    lag: float                    #: T of (V1) [s]
    reference_position: float     #: x_ref [m], mid-stroke: where kp and phi_h are taken
    stiffness_reference: float    #: K_h(x_ref) [N/m]
    oil_column_min: float         #: omega_h,min over the stroke [rad/s]
    oil_column_min_position: float  #: where it is [m]
    oil_column_reference: float   #: omega_h(x_ref) [rad/s]
    force_gain: float             #: k_0 [1/s] (R1)
    position_loop_gain: float     #: K_v = k_0 k_p / K_h [1/s] (R2)
    position_gain: float          #: k_p at x_ref [N/m] (R2)
    velocity_gain: float          #: k_v [N s/m] (R3)
    valve_phase_reference: float  #: phi_h [rad] (R4)
    acceleration_factor: float    #: c_a [-] (R4)
    load_lipschitz: float         #: L of the load bound (37) [m/s^4]
    noise_lipschitz: float        #: L of the noise bound [m/s^4] (R5)

    @property
    def lipschitz(self) -> float:
        """L of the observer (R5) [m/s^4]: the smaller bound."""
        return min(self.load_lipschitz, self.noise_lipschitz)


def noise_limited_lipschitz(params: Params) -> float:
    """Largest L whose velocity-estimate noise stays within the budget [m/s^4] (R5).

    ``L = (v_b / eps^(3/4))^4`` with ``eps = NOISE_PEAK_FACTOR sigma_x``, sigma_x
    the RMS error of one position reading (noise and ADC rounding,
    :attr:`Params.position_noise_rms`) and v_b = ``[observer]
    velocity_noise_budget_mm_s``.
    """
    eps = NOISE_PEAK_FACTOR * params.position_noise_rms
    return (params.observer_velocity_budget / eps ** 0.75) ** 4


@functools.lru_cache(maxsize=32)
def valve_aware_design(params: Params) -> ValveAwareDesign:
    """Rules (R1)-(R5) of the module docstring applied to ``params``."""
    stiffness = hydraulic_stiffness_function(params)
    lag = valve_lag(params)
    x_ref = 0.5 * params.stroke
    stiffness_ref = stiffness_at(params, stiffness, x_ref)
    omega_min, x_min = slowest_oil_column(params, stiffness)
    omega_ref = oil_column_frequency(params, stiffness, x_ref)
    force_gain = min(1.0 / (2.0 * lag), omega_min / OIL_COLUMN_SEPARATION)      # (R1)
    loop_gain = force_gain                   # (R2): K_v = k_0 k_p / K_h with k_p = K_h
    phase = valve_phase(params, omega_ref)
    acceleration_factor = 1.0 - math.cos(phase)                                 # (R4)
    velocity_gain = (2.0 * params.moving_mass * force_gain                       # (R3)
                     if acceleration_factor >= VELOCITY_FEEDBACK_MIN_FACTOR else 0.0)
    return ValveAwareDesign(
        lag=lag, reference_position=x_ref, stiffness_reference=stiffness_ref,
        oil_column_min=omega_min, oil_column_min_position=float(x_min),
        oil_column_reference=omega_ref, force_gain=force_gain,
        position_loop_gain=loop_gain, position_gain=stiffness_ref,               # (R2)
        velocity_gain=velocity_gain,                                           # (R3)
        valve_phase_reference=phase, acceleration_factor=acceleration_factor,    # (R4)
        load_lipschitz=load_lipschitz_bound(params),
        noise_lipschitz=noise_limited_lipschitz(params))                        # (R5)


def observer_lipschitz(params: Params) -> float:
    """L of the default controller's observer (R5) [m/s^4]."""
    return valve_aware_design(params).lipschitz


def valve_aware_gains(params: Params, observer_gains=None) -> np.ndarray:
    """Gain vector (9,) of the default controller, order design.controller.GAIN_NAMES.

    k_0, k_p (at mid-stroke), k_v from (R1)-(R3); nu, F_c0 from the parameter
    file; mu from Levant's sequence with L of (R5) unless ``observer_gains``
    is given.
    """
    d = valve_aware_design(params)
    mu = levant_gains(OBSERVER_ORDER, d.lipschitz) if observer_gains is None else observer_gains
    return np.array([d.force_gain, d.position_gain, d.velocity_gain, params.friction_viscous,
                     params.friction_coulomb, *mu], dtype=float)


@dataclass(frozen=True)
class SuperTwistingDesign:
    """The numbers of rule (R7) for one parameter set (SI units)."""

    surface_gain: float      #: lambda of sigma = e' + lambda e [1/s], = K_v of (R2)
    rate_bound: float        #: C >= |d/dt (F_ext / m)| [m/s^3], = L / omega_b
    gain_1: float            #: k_1 = 1.5 sqrt(C) [m^(1/2)/s^2]
    gain_2: float            #: k_2 = 1.1 C [m/s^3]


def super_twisting_design(params: Params) -> SuperTwistingDesign:
    """Rule (R7): the super-twisting outer loop from the observer's own load bound."""
    d = valve_aware_design(params)
    rate_bound = d.lipschitz / params.observer_load_bandwidth
    gain_1, gain_2 = levant_gains(1, rate_bound)
    return SuperTwistingDesign(surface_gain=d.position_loop_gain, rate_bound=rate_bound,
                               gain_1=float(gain_1), gain_2=float(gain_2))
