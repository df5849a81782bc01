"""Assemble the whole symbolic design: one named ``casadi.Function`` per concept."""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from .baseline import velocity_filter_function
from .cascade import force_loop_function, force_reference_function
from .controller import controller_step_function
from .differentiator import position_differentiator_function
from .discretization import plant_step_function, valve_plant_step_function
from .friction import friction_model_function
from .friction_id import friction_id_function
from .hosm_observer import hosm_observer_function
from .linearization import LieDerivatives, build_lie_derivatives, lie_functions
from .model import CylinderModel, build_cylinder_model, plant_rhs_function
from .parameters import Params
from .super_twisting import TUNED_FACTORS, TUNED_LAW, super_twisting_step_function
from .valve import hydraulic_stiffness_function
from .valve_aware import valve_aware_step_function


@dataclass(frozen=True)
class Design:
    """The symbolic design derived from one parameter set.

    Every attribute of type ``casadi.Function`` has named inputs and outputs
    and is what code generation emits.
    """

    params: Params
    model: CylinderModel
    lie: LieDerivatives
    plant_rhs: ca.Function          #: (x, u, F_ext, F_r) -> dx
    lie_f_h: ca.Function            #: (x) -> Lf  [N/s]
    lie_g_h: ca.Function            #: (x, u) -> Lg  [N/s], branch by sign(u)
    linearizing_input: ca.Function  #: (x, v) -> u, law (11), unsaturated
    force_reference: ca.Function    #: (x_p, v_p, x_d, dx_d, ddx_d, F_ext, F_r, kp, kv) -> F_Ld
    force_loop: ca.Function         #: (F_Ld, F_L, k0) -> v, law (14)
    friction_model: ca.Function     #: (v, nu, F_c0) -> F_r, model (21)
    hosm_observer: ca.Function      #: (z, x_p, F_L, F_r, mu) -> (z_next, v_hat, F_ext_hat), (39)
    velocity_filter: ca.Function    #: (x_p, x_prev, v_prev) -> v, filter (41)
    plant_step: ca.Function         #: (x, u, F_ext, F_r) -> x_next, one sample, RK4
    valve_plant_step: ca.Function   #: the same behind the spool lag, x (6,) (design/valve.py)
    controller_step: ca.Function    #: (meas, ref, state, gains, modes) -> (u, state_next, ...)
    controller_step_paper: ca.Function  #: the same signature: the paper's law (reference)
    controller_step_sta: ca.Function  #: the same signature: super-twisting outer loop (approach 1)
    controller_step_sta_tuned: ca.Function  #: the same at the grid search's C and lambda
    hydraulic_stiffness: ca.Function  #: (x) -> K_h [N/m], -dL_f h/dv (V2)
    friction_id_step: ca.Function   #: (state, v, F_L, gains) -> state_next, estimator (24)
    position_differentiator: ca.Function  #: (z, x_p, mu) -> (z_next, v_hat), model-free (32)

    def functions(self) -> dict[str, ca.Function]:
        """All named functions of the design, by name."""
        return {name: value for name, value in vars(self).items()
                if isinstance(value, ca.Function)}


def build_design(params: Params) -> Design:
    """Derive the complete symbolic design from ``params``."""
    model = build_cylinder_model(params)
    lie = build_lie_derivatives(model)
    laws = lie_functions(model, lie)
    plant_rhs = plant_rhs_function(model)
    return Design(
        params=params, model=model, lie=lie,
        plant_rhs=plant_rhs,
        **laws,
        force_reference=force_reference_function(params),
        force_loop=force_loop_function(),
        friction_model=friction_model_function(),
        hosm_observer=hosm_observer_function(params),
        velocity_filter=velocity_filter_function(params),
        plant_step=plant_step_function(model, plant_rhs),
        valve_plant_step=valve_plant_step_function(model, plant_rhs),
        controller_step=valve_aware_step_function(params, laws["linearizing_input"]),
        controller_step_paper=controller_step_function(params, laws["linearizing_input"]),
        controller_step_sta=super_twisting_step_function(params, laws["linearizing_input"]),
        controller_step_sta_tuned=super_twisting_step_function(
            params, laws["linearizing_input"], name=TUNED_LAW, rate_factor=TUNED_FACTORS[0],
            surface_factor=TUNED_FACTORS[1]),
        hydraulic_stiffness=hydraulic_stiffness_function(params),
        friction_id_step=friction_id_function(params),
        position_differentiator=position_differentiator_function(params),
    )
