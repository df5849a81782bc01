"""Static friction model (21): F_r = nu v + F_c0 sign(v)."""
from __future__ import annotations

import casadi as ca
import numpy as np

_CASADI_TYPES = (ca.SX, ca.MX, ca.DM)


def friction_force(velocity, viscous, coulomb, sign=None):
    """Friction force [N] of model (21) at ``velocity`` [m/s].

    ``viscous`` is nu [N s/m], ``coulomb`` is F_c0 [N]. CasADi arguments give a
    CasADi expression; floats and numpy arrays give numpy results of the same
    shape (not a casadi.DM). sign(0) = 0, so a piston at rest gets no Coulomb
    compensation. ``sign`` replaces sign(v) (the sampled-loop analysis passes
    its describing function, design.analysis.sampled_loop).
    """
    if sign is None:
        symbolic = any(isinstance(a, _CASADI_TYPES) for a in (velocity, viscous, coulomb))
        sign = ca.sign if symbolic else np.sign
    return viscous * velocity + coulomb * sign(velocity)


def friction_model_function() -> ca.Function:
    """``friction_model(v, nu, F_c0) -> F_r``: model (21) as a named function."""
    v, nu, f_c0 = ca.SX.sym("v"), ca.SX.sym("nu"), ca.SX.sym("F_c0")
    return ca.Function("friction_model", [v, nu, f_c0], [friction_force(v, nu, f_c0)],
                       ["v", "nu", "F_c0"], ["F_r"])
