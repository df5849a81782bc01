"""Levant's arbitrary-order robust exact differentiator, Eqs. (27)-(33).

Continuous non-recursive form (28), with sigma = z_0 - f and the signed power
``|s|^p sign(s)`` written ``[s]^p``::

    z_i' = -mu_i [sigma]^((n-i)/(n+1)) + z_{i+1} + b_i,   i = 0 .. n-1
    z_n' = -mu_n sign(sigma)

``b_i`` is an optional known input (zero for the pure differentiator; the load
observer (35) feeds ``(F_L - F_r_hat)/m_k`` into ``z_1``'s row).

Proper discretization (32) with sample time tau: every state is advanced by
its own Taylor polynomial built from the *full* derivative chain, and each
state has its own gain (errata (32): the print uses mu_0 in every row and no
gain in the last one)::

    z_i+ = z_i - tau mu_i [sigma]^((n-i)/(n+1))
               + sum_{j=1}^{n-i} tau^j / j! (z_{i+j} + b_{i+j-1})
    z_n+ = z_n - tau mu_n sign(sigma)

``D^j x_i = x_{i+j} + b_{i+j-1}`` holds for a known input held constant over the
sample (zero-order hold, as the PLC holds F_L), which is what the Taylor
terms need. With these terms the sampled accuracy (33) is
``|sigma_i| <= c_i L tau^(n-i+1)``; with plain Euler the errors of z_1 and
z_2 degrade to ``O(tau)`` (measured slopes about 1 instead of 3 and 2,
tests/test_differentiator.py, docs/observer.md).

Gain rules (``mu_i = lambda~_(n-i) L^((i+1)/(n+1))``, L the Lipschitz constant of
f^(n), i.e. ``|f^(n+1)| <= L``):

* :func:`levant_gains` -- Levant's recursive sequence lambda = (1.1, 1.5, 2, 3,
  5, 8) (A. Levant, "Higher-order sliding modes, differentiation and
  output-feedback control", Int. J. Control 76(9/10), 924-941, 2003),
  converted exactly to the non-recursive form (28) by
  :func:`non_recursive_coefficients`.  For n = 3 this gives
  (3, 4.16, 3.06, 1.1), the values tabulated for the non-recursive form
  (e.g. Levant & Livne, Automatica 2016; Reichhartinger et al. RED toolbox).
* :func:`pole_placement_gains` -- eigenvalue placement of the homogeneous
  approximation: the degree-0 (linear) member of the homogeneous differentiator
  family has the characteristic polynomial
  ``s^(n+1) + mu_0 s^n + ... + mu_n``; all its eigenvalues are put at
  ``-omega``, ``omega = r L^(1/(n+1))`` (binomial coefficients), and the same
  numbers are used in the degree -1 differentiator (28).  The family and the
  eigenvalue argument are those of W. Perruquetti, T. Floquet, E. Moulay,
  "Finite-time observers: application to secure communication", IEEE TAC
  53(1), 2008, and E. Cruz-Zavala, J. A. Moreno, "Levant's arbitrary-order
  exact differentiator: a Lyapunov approach", IEEE TAC 64(7), 2019.  Hurwitz
  eigenvalues alone do not prove convergence of the degree -1 member; the
  ratio r is therefore checked by simulation (finite-time convergence test).
* :func:`paper_preset_gains` -- the printed mu = (15, 85, 212.8, 200).
"""
from __future__ import annotations

import math
from collections.abc import Sequence

import casadi as ca
import numpy as np

from .parameters import Params

#: Levant (2003), recursive form: lambda_0 .. lambda_5 (lambda_0 multiplies L in
#: the last row); "suitable for n <= 5".
LEVANT_2003_RECURSIVE_LAMBDA = (1.1, 1.5, 2.0, 3.0, 5.0, 8.0)

#: Default eigenvalue ratio r of :func:`pole_placement_gains`: r^(n+1) = 1.1, so the
#: last gain is mu_n = 1.1 L like Levant's lambda_0 (mu_n > L is necessary: z_n
#: must outrun f^(n+1)). With r^(n+1) = 2 the lower gains grow ~1.5x and the
#: sampled errors exceed the convergence test's band (tests/test_differentiator.py).
DEFAULT_POLE_RATIO_POWER = 1.1


#: Deepest square-root chain :func:`abs_power` builds: exponents k / 2^m, m <= this.
MAX_ROOT_DEPTH = 4


def dyadic_split(exponent: float) -> tuple[int, tuple[int, ...]] | None:
    """``(n, (d_1, .., d_m))`` with ``exponent = n + sum_j d_j 2^-j``, or None.

    None unless ``exponent >= 0`` is a multiple of ``2^-MAX_ROOT_DEPTH`` (the
    digits d_j are 0 or 1, trailing zeros dropped): 0.75 -> (0, (1, 1)),
    0.25 -> (0, (0, 1)), 1.5 -> (1, (1,)), 0.3 -> None.
    """
    scaled = float(exponent) * 2 ** MAX_ROOT_DEPTH
    if not (math.isfinite(scaled) and scaled >= 0 and scaled == int(scaled)):
        return None
    integer, rest = divmod(int(scaled), 2 ** MAX_ROOT_DEPTH)
    digits = [(rest >> (MAX_ROOT_DEPTH - j)) & 1 for j in range(1, MAX_ROOT_DEPTH + 1)]
    while digits and digits[-1] == 0:
        digits.pop()
    return integer, tuple(digits)


def abs_power(value, exponent):
    """``|value|^exponent`` from correctly rounded operations where it can be.

    A dyadic exponent ``p = n + sum_j d_j 2^-j`` (the observer's 3/4, 1/2 and
    1/4) is the product ``|x|^n * prod_{d_j = 1} r_j`` over the square-root
    chain ``r_1 = sqrt|x|, r_j = sqrt(r_(j-1))``: only ``*`` and ``sqrt``,
    which IEEE 754 rounds correctly, so every target computes the same bits.
    ``pow`` is a library function whose last bit differs between libraries
    (glibc and newlib's single-precision ``powf`` give different results, and
    the loop amplifies one ulp). So ``|x|^(1/4) = sqrt(sqrt|x|)`` and
    ``|x|^(3/4) = sqrt|x| * sqrt(sqrt|x|)``; CasADi shares ``sqrt|x|`` between
    the rows. Exponent 0 gives 1. Other exponents fall back to
    ``fabs(value) ** exponent`` (pow).
    """
    split = dyadic_split(exponent)
    magnitude = ca.fabs(value)
    if split is None:
        return magnitude ** exponent
    integer, digits = split
    factors = [magnitude] * integer
    root = magnitude
    for digit in digits:
        root = ca.sqrt(root)
        if digit:
            factors.append(root)
    if not factors:
        return 1.0
    result = factors[0]
    for factor in factors[1:]:
        result = result * factor
    return result


def signed_power(value, exponent):
    """``|value|^exponent * sign(value)``; zero at zero for every exponent >= 0.

    ``|value|^exponent`` by :func:`abs_power` (square-root chains, no ``pow``,
    for the observer's exponents).
    """
    return ca.sign(value) * abs_power(value, exponent)


def homogeneous_exponents(order: int) -> tuple[float, ...]:
    """Exponents ``(n-i)/(n+1)``, i = 0 .. n, of the injection terms of (28)."""
    _check_order(order)
    return tuple((order - i) / (order + 1) for i in range(order + 1))


def _check_order(order: int) -> None:
    if int(order) != order or order < 1:
        raise ValueError(f"differentiator order must be an integer >= 1, got {order!r}")


def _known(known_input, order: int):
    if known_input is None:
        return [0.0] * order
    if len(known_input) != order:
        raise ValueError(f"known_input needs {order} entries (b_0 .. b_(n-1)), "
                         f"got {len(known_input)}")
    return list(known_input)


def differentiator_rhs_expr(z, f, mu, known_input=None, exponents=None):
    """Right-hand side (28) of the order-n differentiator (n = len(z) - 1).

    Parameters
    ----------
    z : casadi.SX (n+1,)
        Estimates of f, f', ..., f^(n) (units of f times s^-i).
    f : casadi.SX
        Measured signal.
    mu : sequence of n+1 gains
    known_input : sequence of n, optional
        b_i added to row i (a known part of the derivative of x_i).
    exponents : sequence of n+1, optional
        Injection exponents; default :func:`homogeneous_exponents`. Only the
        errata tests pass other values (the printed ones).

    Returns
    -------
    casadi.SX (n+1,)
    """
    order = z.numel() - 1
    exponents = homogeneous_exponents(order) if exponents is None else exponents
    b = _known(known_input, order)
    sigma = z[0] - f
    rows = [-mu[i] * signed_power(sigma, exponents[i]) + z[i + 1] + b[i] for i in range(order)]
    rows.append(-mu[order] * signed_power(sigma, exponents[order]))
    return ca.vertcat(*rows)


def differentiator_step_expr(z, f, tau, mu, known_input=None, exponents=None, taylor=True,
                             power=signed_power):
    """One sample of the proper discretization (32) of (28).

    Parameters
    ----------
    z : casadi.SX (n+1,)
        State at step k.
    f : casadi.SX
        Sample f_k.
    tau : float or casadi.SX
        Sample time [s].
    mu : sequence of n+1 gains
        Each row i uses its own mu_i, the last one included.
    known_input : sequence of n, optional
        b_i, held over the sample; enters row i and, through the derivative
        chain ``D^j x_i = x_{i+j} + b_{i+j-1}``, every Taylor term above it.
    exponents : sequence of n+1, optional
        Default :func:`homogeneous_exponents`.
    taylor : bool
        False drops the terms tau^j/j! for j >= 2 (plain Euler of (28)); only
        for demonstrating the accuracy loss.
    power : callable
        ``power(sigma, p)`` for the injections ``[sigma]^p``; default
        :func:`signed_power`. The sampled-loop analysis passes its describing
        function (design.analysis.sampled_loop); nothing else changes it.

    Returns
    -------
    casadi.SX (n+1,)
        State at step k+1.
    """
    order = z.numel() - 1
    exponents = homogeneous_exponents(order) if exponents is None else exponents
    b = _known(known_input, order) + [0.0]
    sigma = z[0] - f
    # full derivative chain: derivative[m] = d^m x / dt^m estimate at level m >= 1
    derivative = [None] + [z[m] + b[m - 1] for m in range(1, order + 1)]
    rows = []
    for i in range(order + 1):
        row = z[i] - tau * mu[i] * power(sigma, exponents[i])
        last_j = order - i if taylor else min(1, order - i)
        for j in range(1, last_j + 1):
            row = row + tau ** j / math.factorial(j) * derivative[i + j]
        rows.append(row)
    return ca.vertcat(*rows)


def _gains_vector(order: int, gains) -> list[float]:
    values = [float(g) for g in np.asarray(gains, dtype=float).ravel()]
    if len(values) != order + 1:
        raise ValueError(f"order {order} needs {order + 1} gains, got {len(values)}")
    if any(not math.isfinite(g) or g <= 0 for g in values):
        raise ValueError(f"differentiator gains must be finite and positive, got {values}")
    return values


def differentiator(order: int, gains) -> ca.Function:
    """``differentiator<n>(z[n+1], f, tau) -> z_next``: one step of (32).

    Parameters
    ----------
    order : int
        n >= 1, the highest derivative estimated.
    gains : sequence of n+1 positive floats
        mu_0 .. mu_n (for a signal in metres: mu_i in m^((i+1)/(n+1)) s^-(i+1),
        from mu_i ~ L^((i+1)/(n+1)) with L in m s^-(n+1)).

    Returns
    -------
    casadi.Function
        Inputs ``z`` (n+1,), ``f``, ``tau`` [s]; output ``z_next`` (n+1,).
    """
    _check_order(order)
    mu = _gains_vector(order, gains)
    z, f, tau = ca.SX.sym("z", order + 1), ca.SX.sym("f"), ca.SX.sym("tau")
    return ca.Function(f"differentiator{order}", [z, f, tau],
                       [differentiator_step_expr(z, f, tau, mu)],
                       ["z", "f", "tau"], ["z_next"])


def differentiator_rhs(order: int, gains) -> ca.Function:
    """``differentiator<n>_rhs(z, f) -> dz``: the continuous right-hand side (28)."""
    _check_order(order)
    mu = _gains_vector(order, gains)
    z, f = ca.SX.sym("z", order + 1), ca.SX.sym("f")
    return ca.Function(f"differentiator{order}_rhs", [z, f],
                       [differentiator_rhs_expr(z, f, mu)], ["z", "f"], ["dz"])


def non_recursive_coefficients(order: int,
                               recursive: Sequence[float] = LEVANT_2003_RECURSIVE_LAMBDA
                               ) -> np.ndarray:
    """Coefficients lambda~ of the non-recursive form, ordered like mu (i = 0 .. n).

    Levant's recursive differentiator uses ``v_{i-1}`` (the previous row's
    output) instead of sigma; inserting
    ``z_i - v_{i-1} = lambda~_(n-i+1) L^(i/(n+1)) [sigma]^((n-i+1)/(n+1))`` into
    row i gives exactly the non-recursive row with
    ``lambda~_n = lambda_n`` and ``lambda~_k = lambda_k lambda~_(k+1)^(k/(k+1))``.

    Returns
    -------
    ndarray (n+1,)
        ``c[i] = lambda~_(n-i)``, so that ``mu_i = c[i] L^((i+1)/(n+1))``.
    """
    _check_order(order)
    if order >= len(recursive):
        raise ValueError(f"the recursive sequence covers n <= {len(recursive) - 1}, got {order}")
    tilde = [0.0] * (order + 1)
    tilde[order] = recursive[order]
    for k in range(order - 1, -1, -1):
        tilde[k] = recursive[k] * tilde[k + 1] ** (k / (k + 1))
    return np.array([tilde[order - i] for i in range(order + 1)])


def scaled_gains(coefficients, lipschitz: float) -> np.ndarray:
    """``mu_i = c_i L^((i+1)/(n+1))``: the homogeneous scaling of unit-L gains."""
    if not (math.isfinite(lipschitz) and lipschitz > 0):
        raise ValueError(f"Lipschitz constant must be finite and positive, got {lipschitz!r}")
    c = np.asarray(coefficients, dtype=float)
    n = len(c) - 1
    return np.array([c[i] * lipschitz ** ((i + 1) / (n + 1)) for i in range(n + 1)])


def levant_gains(order: int, lipschitz: float) -> np.ndarray:
    """Gains mu_0 .. mu_n of (28) from Levant's (2003) sequence for ``|f^(n+1)| <= L``.

    Examples
    --------
    >>> levant_gains(3, 1.0).round(2).tolist()
    [3.0, 4.16, 3.06, 1.1]
    """
    return scaled_gains(non_recursive_coefficients(order), lipschitz)


def pole_placement_gains(order: int, lipschitz: float,
                         ratio_power: float = DEFAULT_POLE_RATIO_POWER) -> np.ndarray:
    """Gains from the eigenvalue placement of the homogeneous (degree 0) approximation.

    All n+1 eigenvalues of ``s^(n+1) + mu_0 s^n + ... + mu_n`` at ``-omega``,
    ``omega = r L^(1/(n+1))`` with ``r^(n+1) = ratio_power``, i.e.
    ``mu_i = binom(n+1, i+1) omega^(i+1)`` and ``mu_n = ratio_power * L``.
    For n = 3 and the default ratio: (4.10, 6.29, 4.29, 1.1) L^((i+1)/4),
    against Levant's (3, 4.16, 3.06, 1.1).

    Examples
    --------
    >>> pole_placement_gains(1, 1.0, ratio_power=4.0).tolist()   # (s + 2)^2
    [4.0, 4.0]
    """
    _check_order(order)
    if ratio_power <= 1.0:
        raise ValueError(f"ratio_power must exceed 1 (mu_n > L), got {ratio_power}")
    r = ratio_power ** (1.0 / (order + 1))
    coefficients = [math.comb(order + 1, i + 1) * r ** (i + 1) for i in range(order + 1)]
    return scaled_gains(coefficients, lipschitz)


def paper_preset_gains(params: Params) -> np.ndarray:
    """The printed observer gains mu = (15, 85, 212.8, 200) of Sect. 4.1."""
    return np.asarray(params.observer_paper_gains, dtype=float)


def position_differentiator_function(params: Params, order: int = 3) -> ca.Function:
    """``position_differentiator(z, x_p, mu) -> (z_next, v_hat)``: model-free (32) of x_p.

    The pure differentiator of the measured position [m] with run-time gains
    mu (n+1,) and the sample time tau of ``params``; ``v_hat = z_1`` [m/s] at
    step k. It feeds the friction identification (design.friction_id).
    """
    _check_order(order)
    z, mu, x_p = ca.SX.sym("z", order + 1), ca.SX.sym("mu", order + 1), ca.SX.sym("x_p")
    z_next = differentiator_step_expr(z, x_p, params.sample_time, [mu[i] for i in range(order + 1)])
    return ca.Function("position_differentiator", [z, x_p, mu], [z_next, z[1]],
                       ["z", "x_p", "mu"], ["z_next", "v_hat"])
