"""Datasheet -> the design's parameter file (the schema of design/params/paper_bench.toml).

Every number of the file written here is either a datasheet value in SI, a
formula of them (below), a gain of :func:`design.machine_gains.design_gains`,
or one of the few values the design needs that a datasheet does not give
(:data:`FIXED`, each with its reason). Formulas:

* ``A_k = pi/4 bore^2``, ``alpha = 1 - (rod/bore)^2``;
* valve, ``Q = c_v u sqrt(dp)`` per metering edge (Eqs. (4)-(6)): at full
  opening (u = 1) and the nominal drop the edge passes the nominal flow, so
  ``c_v = Q_N / sqrt(dp_N)`` [m^4/(s sqrt(N))]. The paper's bench: 4.79 l/min
  at 35 bar gives 4.267e-8 (Table 1: 4.27e-8);
* leakage ``K_li`` = ml/(min bar) in SI; E' from bar;
* observer: ``load_bandwidth_hz`` and ``load_force_amplitude`` from
  ``[load] bandwidth_hz, max_force_n`` (the load's bound; no sensor range);
* the sensors' ADC bits and transducer noise [V] from ``[sensors]``, and
  the position noise the observer is designed for: the transducer's noise
  and the ADC's quantization over the stroke,
  ``sigma_x = sqrt((stroke n / U_fs)^2 + (stroke 2^-bits)^2 / 12)``.

The file is written for whatever keys the design's schema has
(:func:`design.parameters.schema_keys`): keys the schema gains later (the
valve's dynamics, the observer's noise) are filled from the datasheet as
soon as they exist, and a schema key this module cannot fill is an error,
not a silent default.
"""
from __future__ import annotations

import math
import tomllib

from .datasheet import Datasheet
from .machine_gains import design_gains
from .parameters import STANDARD_GRAVITY, Params, params_from_dict, schema_keys
from .tomlwrite import Table, render, schema_tables

#: Values of the design file that no datasheet gives: (value, reason).
FIXED = {
    "observer.paper_gains": ([15.0, 85.0, 212.8, 200.0],
                             "mu_0 .. mu_3 printed in the paper (Sect. 4.1): comparison studies "
                             "only, the controller uses Levant's gains for L"),
    "baseline.filter_time_constant": (0.03, "T_f [s] of the comparison filter (40), the paper's"),
    "guards.min_valve_pressure_drop_bar": (0.5, "floor of xi in L_g h_F (keeps (11) finite at "
                                                "the rails), the paper's"),
}


def piston_area(ds: Datasheet) -> float:
    """A_k = pi/4 bore^2 [m^2]."""
    return math.pi / 4.0 * ds.si("cylinder.bore_mm") ** 2


def area_ratio(ds: Datasheet) -> float:
    """alpha = 1 - (rod/bore)^2 [-]."""
    return 1.0 - (ds.si("cylinder.rod_mm") / ds.si("cylinder.bore_mm")) ** 2


def flow_coefficient(ds: Datasheet) -> float:
    """c_v = Q_N / sqrt(dp_N) per metering edge [m^4/(s sqrt(N))]."""
    return ds.si("valve.nominal_flow_l_min") / math.sqrt(ds.si("valve.nominal_pressure_drop_bar"))


def position_noise(ds: Datasheet) -> float:
    """RMS noise of the position reading: transducer noise and ADC quantization [m]."""
    stroke = ds.si("cylinder.stroke_mm")
    noise = stroke * ds.si("sensors.noise_rms_mv") / ds.si("sensors.full_scale_v")
    step = stroke / 2.0 ** ds["sensors.adc_bits"]
    return math.sqrt(noise ** 2 + step ** 2 / 12.0)


def _candidates(ds: Datasheet, gains: tuple[float, float, float]) -> dict:
    """``section.key`` -> (value in the key's unit, comment) for every key the conversion knows."""
    area, alpha = piston_area(ds), area_ratio(ds)
    bore, rod = ds["cylinder.bore_mm"], ds["cylinder.rod_mm"]
    q_n, dp_n = ds["valve.nominal_flow_l_min"], ds["valve.nominal_pressure_drop_bar"]
    force = ds["load.max_force_n"]
    k0, kp, kv = gains
    return {
        "cylinder.piston_area": (area, f"A_k = pi/4 bore^2, bore {bore:g} mm [m^2]"),
        "cylinder.area_ratio": (alpha, f"alpha = 1 - (rod/bore)^2, rod {rod:g} mm [-]"),
        "cylinder.leakage_coefficient": (ds.si("cylinder.internal_leakage_ml_min_per_bar"),
                                         "K_li [m^3/(s Pa)]"),
        "cylinder.bulk_modulus": (ds.si("hydraulics.bulk_modulus_bar"), "E' [Pa]"),
        "cylinder.moving_mass": (ds.si("cylinder.moving_mass_kg"), "m_k [kg]"),
        "cylinder.dead_volume_a": (ds.si("cylinder.dead_volume_a_ml"), "V_A0 [m^3] at x_p = 0"),
        "cylinder.dead_volume_b": (ds.si("cylinder.dead_volume_b_ml"),
                                   "V_B0 [m^3] at x_p = stroke"),
        "cylinder.stroke": (ds.si("cylinder.stroke_mm"), "[m]"),
        "valve.flow_coefficient": (flow_coefficient(ds), f"c_v = Q_N / sqrt(dp_N): {q_n:g} l/min "
                                                         f"at {dp_n:g} bar per edge"),
        "valve.natural_frequency_hz": (ds["valve.bandwidth_hz"], "spool's -90 deg frequency [Hz]"),
        "valve.damping_ratio": (ds["valve.damping_ratio"], "spool's damping [-]"),
        "supply.supply_pressure_bar": (ds["hydraulics.supply_pressure_bar"], "p_s"),
        "supply.tank_pressure_bar": (ds["hydraulics.tank_pressure_bar"], "p_t, gauge"),
        "sensors.pressure_range_bar": (ds["sensors.pressure_range_bar"], "transducers 0 .. range"),
        "sensors.full_scale_voltage": (ds.si("sensors.full_scale_v"), "[V]"),
        "sensors.adc_bits": (int(ds["sensors.adc_bits"]), "PLC analog input resolution"),
        "sensors.position_noise_rms_volt": (ds.si("sensors.noise_rms_mv"),
                                            "white noise at the transducer output [V]"),
        "sensors.pressure_noise_rms_volt": (ds.si("sensors.noise_rms_mv"), "[V]"),
        "sensors.position_overtravel": (
            ds.si("sensors.position_overtravel_percent") * ds.si("cylinder.stroke_mm"),
            "measuring range beyond each end stop [m]: a reading at a rail is a wire fault"),
        "sensors.load_cell_capacity_kg": (
            force / STANDARD_GRAVITY,
            "no load cell on the machine: the datasheet's [load] max_force_n in kg (not used "
            "by the design)"),
        "sampling.sample_time": (ds.si("control.sample_time_ms"), "tau [s]"),
        "controller.force_gain": (k0, "k_0 [1/s] of the paper's law (reference variant), "
                                      "design.machine_gains"),
        "controller.position_gain": (kp, "k_p [N/m] of the paper's law, design.machine_gains"),
        "controller.velocity_gain": (kv, "k_v [N s/m] of the paper's law, design.machine_gains"),
        "observer.paper_gains": FIXED["observer.paper_gains"],
        "observer.load_bandwidth_hz": (ds["load.bandwidth_hz"], "f_b [Hz], [load] bandwidth_hz"),
        "observer.load_force_amplitude": (float(force), "F_amp [N], [load] max_force_n"),
        "observer.position_noise_rms": (position_noise(ds),
                                        "sigma_x [m]: transducer noise and ADC step"),
        "observer.velocity_noise_budget_mm_s": (ds["control.velocity_noise_budget_mm_s"],
                                                "[mm/s]"),
        "baseline.filter_time_constant": FIXED["baseline.filter_time_constant"],
        "friction.viscous": (ds.si("friction.viscous_n_s_per_m"), "nu [N s/m], first guess"),
        "friction.coulomb": (ds.si("friction.coulomb_n"), "F_c0 [N], first guess"),
        "guards.min_valve_pressure_drop_bar": FIXED["guards.min_valve_pressure_drop_bar"],
        "guards.soft_limit_margin": (
            ds.si("control.soft_limit_margin_percent") * ds.si("cylinder.stroke_mm"),
            "soft limits: the reference stays this far inside each end [m]"),
        "guards.flow_tolerance": (ds.si("hydraulics.flow_tolerance_percent"),
                                  "relative error of c_v the fault monitor allows [-]"),
        "guards.bulk_modulus_tolerance": (ds.si("hydraulics.bulk_modulus_tolerance_percent"),
                                          "relative error of E' the fault monitor allows [-]"),
    }


def _tables(ds: Datasheet, gains: tuple[float, float, float]) -> list[Table]:
    return schema_tables(_candidates(ds, gains),
                         (dotted for dotted, _ in schema_keys().values()),
                         "design", "extend design.machine_params")


def design_file_text(ds: Datasheet, header: str = "") -> str:
    """The design parameter file of the machine (TOML text, validated by the design's reader)."""
    first = _params_of(render(_tables(ds, (1.0, 1.0, 1.0))), ds.source)
    gains = design_gains(first, valve_natural_frequency=ds.si("valve.bandwidth_hz"))
    text = render(_tables(ds, (gains.force_gain, gains.position_gain, gains.velocity_gain)),
                  header=header)
    _params_of(text, ds.source)
    return text


def _params_of(text: str, source: str) -> Params:
    return params_from_dict(tomllib.loads(text), source=f"{source} (converted)")


def params_from_datasheet(ds: Datasheet) -> Params:
    """The machine's design parameters (SI) as :func:`design_file_text` writes them."""
    return _params_of(design_file_text(ds), ds.source)
