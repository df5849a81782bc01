"""Fixed-step integration of the design plant over one control sample.

``plant_step`` integrates the design model (2)-(8) as the paper states it
(the valve's flow follows u at once); ``valve_plant_step`` the same model
behind the data-sheet spool lag (design/valve.py), the plant the default
controller is derived for.
"""
from __future__ import annotations

from collections.abc import Callable

import casadi as ca

from .model import CylinderModel

# tau / 10 = 0.1 ms: the hydraulic eigenfrequency of the bench is about
# 1e3 rad/s, so omega*h ~ 0.1, where classic RK4 is accurate to ~1e-6 per step.
DEFAULT_PLANT_SUBSTEPS = 10


def rk4_step(rhs: Callable, x, inputs, h: float):
    """One classic Runge-Kutta step of ``dx = rhs(x, *inputs)`` of length ``h`` [s]."""
    k1 = rhs(x, *inputs)
    k2 = rhs(x + h / 2 * k1, *inputs)
    k3 = rhs(x + h / 2 * k2, *inputs)
    k4 = rhs(x + h * k3, *inputs)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def plant_step_function(model: CylinderModel, rhs: ca.Function,
                        substeps: int = DEFAULT_PLANT_SUBSTEPS) -> ca.Function:
    """``plant_step(x, u, F_ext, F_r) -> x_next``: one sample tau with RK4 substeps.

    Inputs are held constant over the sample (zero-order hold), as a PLC does.
    """
    if substeps < 1:
        raise ValueError(f"substeps must be at least 1, got {substeps}")
    x, u, f_ext, f_r = ca.SX.sym("x", 4), ca.SX.sym("u"), ca.SX.sym("F_ext"), ca.SX.sym("F_r")
    h = model.params.sample_time / substeps
    x_next = x
    for _ in range(substeps):
        x_next = rk4_step(rhs, x_next, (u, f_ext, f_r), h)
    return ca.Function("plant_step", [x, u, f_ext, f_r], [x_next],
                       ["x", "u", "F_ext", "F_r"], ["x_next"])


def valve_plant_rhs_function(model: CylinderModel, rhs: ca.Function) -> ca.Function:
    """``valve_plant_rhs(x, u, F_ext, F_r) -> dx``, x = [x_p, v_p, p_A, p_B, x_s, v_s].

    The design model's ``rhs`` with the spool position x_s as its valve
    opening, and the spool following u as the second-order lag of the
    parameter file: ``x_s'' = omega_v^2 (u - x_s) - 2 zeta_v omega_v x_s'``.
    """
    p = model.params
    x, u, f_ext, f_r = ca.SX.sym("x", 6), ca.SX.sym("u"), ca.SX.sym("F_ext"), ca.SX.sym("F_r")
    omega, zeta = p.valve_natural_frequency, p.valve_damping_ratio
    dx = ca.vertcat(rhs(x[0:4], x[4], f_ext, f_r), x[5],
                    omega * omega * (u - x[4]) - 2.0 * zeta * omega * x[5])
    return ca.Function("valve_plant_rhs", [x, u, f_ext, f_r], [dx],
                       ["x", "u", "F_ext", "F_r"], ["dx"])


def valve_plant_step_function(model: CylinderModel, rhs: ca.Function,
                              substeps: int = DEFAULT_PLANT_SUBSTEPS) -> ca.Function:
    """``valve_plant_step(x, u, F_ext, F_r) -> x_next``: :func:`valve_plant_rhs_function`
    over one sample tau with RK4 substeps (x (6,): plant and spool position, velocity)."""
    if substeps < 1:
        raise ValueError(f"substeps must be at least 1, got {substeps}")
    valve_rhs = valve_plant_rhs_function(model, rhs)
    x, u, f_ext, f_r = ca.SX.sym("x", 6), ca.SX.sym("u"), ca.SX.sym("F_ext"), ca.SX.sym("F_r")
    h = model.params.sample_time / substeps
    x_next = x
    for _ in range(substeps):
        x_next = rk4_step(valve_rhs, x_next, (u, f_ext, f_r), h)
    return ca.Function("valve_plant_step", [x, u, f_ext, f_r], [x_next],
                       ["x", "u", "F_ext", "F_r"], ["x_next"])
