"""A standalone C ``main`` that closes the loop without Python (rendered, not committed).

It runs the generated controller (``hydrosmc_step``) against the generated
design plant behind its valve lag (``hydrosmc_valve_plant_step``, friction
from ``hydrosmc_friction_model``) for the paper's experiment 2 and prints CSV.
It uses ``stdio.h`` for its output, so it is a test and demo program, not a
PLC file: it is rendered into a build folder, never into ``generated_c/``.

:class:`SinusoidRun` holds the scenario; :func:`sinusoid_signals` gives the
reference exactly as the C program computes it, so a Python-driven run of the
same library can reproduce the C run bit for bit.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from string import Template

import numpy as np

from codegen.wrapper import c_literal
from design import Params, build_design
from design.controller import GAIN_NAMES, default_gains

TEMPLATE = Path(__file__).with_name("standalone_main.c.in")

CSV_COLUMNS = ("t", "x_d", "x_p", "v_p", "p_A", "p_B", "u", "v_hat", "F_ext_hat",
               "F_r_hat", "status")


@dataclass(frozen=True)
class SinusoidRun:
    """Experiment 2 of the paper: x_d = offset + amplitude sin(2 pi frequency t).

    The load is constant: 300 N opposing extension, a quarter of what the
    cylinder can push at 60 bar (about 1.2 kN) and well inside the 300 kg
    load cell, i.e. a load the bench's load cylinder can hold. The plant is
    the design model with the nominal friction (21) behind the data-sheet
    valve lag (the default controller is derived for it).
    """

    duration: float = 2.0          #: [s]
    offset: float = 0.1            #: [m]
    amplitude: float = 0.02        #: [m]
    frequency: float = 1.0         #: [Hz]
    load: float = 300.0            #: F_ext [N], positive opposes extension
    modes: tuple = (1, 1, 0)       #: load, friction compensation, filter velocity
    observer_gains: tuple | None = None   #: mu_0..mu_3; None = the design's default

    def gains(self, params: Params) -> np.ndarray:
        """Run-time parameter vector (order of ``GAIN_NAMES``) of this run."""
        return default_gains(params, self.observer_gains)

    @property
    def omega(self) -> float:
        """Angular frequency [rad/s]."""
        return 2.0 * math.pi * self.frequency

    def samples(self, params: Params) -> int:
        """Number of control samples in ``duration``."""
        return int(round(self.duration / params.sample_time))

    def initial_plant_state(self, params: Params) -> list[float]:
        """Piston at rest at the reference's start, pressures holding the load,
        spool centred and at rest.

        p_B is put halfway between tank and supply; p_A follows from the
        force balance A_k (p_A - alpha p_B) = F_ext (at rest F_r = 0).
        """
        p_b = 0.5 * (params.supply_pressure + params.tank_pressure)
        p_a = params.area_ratio * p_b + self.load / params.piston_area
        return [self.offset, 0.0, p_a, p_b, 0.0, 0.0]


def sinusoid_signals(run: SinusoidRun, tau: float, k: int) -> tuple[float, float, float, float]:
    """``(t, x_d, dx_d, ddx_d)`` at sample ``k``, with the C program's operation order."""
    t = float(k) * tau
    omega = run.omega
    return (t, run.offset + run.amplitude * math.sin(omega * t),
            run.amplitude * omega * math.cos(omega * t),
            -run.amplitude * omega * omega * math.sin(omega * t))


def render_standalone_main(params: Params, precision: str, run: SinusoidRun = SinusoidRun()
                           ) -> str:
    """C source of the standalone closed-loop program for ``precision``."""
    design = build_design(params)
    if design.friction_model.name_in() != ["v", "nu", "F_c0"]:
        raise ValueError(f"friction_model inputs changed: {design.friction_model.name_in()}")
    if design.valve_plant_step.name_in() != ["x", "u", "F_ext", "F_r"]:
        raise ValueError(f"valve_plant_step inputs changed: {design.valve_plant_step.name_in()}")
    def literal(value):          # the program's time and reference are double
        return c_literal(value, "double")

    def real(value):             # values handed to the generated code: casadi_real
        return c_literal(value, precision)

    return Template(TEMPLATE.read_text(encoding="utf-8")).substitute(
        description=(f"experiment 2: x_d = {run.offset!r} + {run.amplitude!r} sin(2 pi "
                     f"{run.frequency!r} t) m, constant load {run.load!r} N, {run.duration!r} s"),
        precision=precision, samples=run.samples(params),
        sample_time=literal(params.sample_time), offset=literal(run.offset),
        amplitude=literal(run.amplitude), omega=literal(run.omega),
        x0=", ".join(real(v) for v in run.initial_plant_state(params)),
        plant_viscous=real(params.friction_viscous), plant_coulomb=real(params.friction_coulomb),
        load=real(run.load), load_compensation=int(run.modes[0]),
        friction_compensation=int(run.modes[1]), velocity_from_filter=int(run.modes[2]),
        columns=",".join(CSV_COLUMNS),
        set_params="\n".join(f"  params.{name} = {real(value)};"
                             for name, value in zip(GAIN_NAMES, run.gains(params), strict=True)))
