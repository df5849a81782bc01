"""The controller step's non-smooth elements, named so that an analysis can replace them.

The step functions (design.controller, design.valve_aware) build their
expressions with a :class:`Nonlinearities`: :data:`EXACT` for the controller
that is emitted as C, a describing-function set for the sampled-loop
analysis (design.analysis.sampled_loop), which then linearizes the step with
CasADi's Jacobians. No other code changes them.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import casadi as ca

from .differentiator import signed_power


@dataclass(frozen=True)
class Nonlinearities:
    """The non-smooth functions of a controller step."""

    #: ``power(sigma, p)``: the observer's injections ``|sigma|^p sign(sigma)`` of (28)
    signed_power: Callable = signed_power
    #: ``sign(v)``: the Coulomb term of the friction compensation (21)
    sign: Callable = ca.sign
    #: True when the functions multiply by CasADi symbols the caller sets later (the
    #: analysis's describing-function gains): the step Function then allows them free
    symbolic_gains: bool = False

    def function_options(self) -> dict:
        """Options of the step's ``casadi.Function``."""
        return {"allow_free": True} if self.symbolic_gains else {}


#: The functions of the emitted controller.
EXACT = Nonlinearities()
