"""A machine's simulator files: its truth plant and its experiments, from the datasheet.

Truth plant (schema of ``sim/plant/truth_plant.toml``): the valve's dynamics
from the datasheet, everything else the paper bench's truth extras with the
bench-sized ones scaled to the machine:

* end stops: stiffness so the full push deflects the stop by 0.1 mm,
  ``k = F_push / 1e-4 m`` (the bench's 1e7 N/m: 0.12 mm), and the damping that
  makes a piston pressed on by the full push critically damped there,
  ``c = 2 sqrt(k m_k) / d`` with ``d = F_push / k`` (the bench's rule);
* port relief valves: twice the valve's largest flow ``c_v sqrt(p_s - p_t)`` at
  10 bar over cracking, ``g = 2 c_v sqrt(p_s - p_t) / 10 bar``;
* transducer noise and ADC from the datasheet's ``[sensors]``;
* RK4 substeps: at least the bench's 12, more if the machine's stiffest mode
  needs them (``sim.plant.stiffness``: ``h |lambda| <= 2``).

Experiments (:func:`experiments_file_text`): the paper's two load experiments
and its friction identification scaled to the machine by the rules of
:mod:`design.scaling` (a sine-squared move over 20 % of the stroke at 30 % of
the valve-limited speed, a sine of 4 % of the stroke, loads peaking at half
the datasheet's max force), with the paper's timing (load faded in over 1 s,
the move from t = 1.5 s, metrics from t = 1 s).
"""
from __future__ import annotations

import math
import tomllib

from design.datasheet import Datasheet
from design.derived import machine_numbers
from design.parameters import BAR, Params
from design.scaling import LOAD_FRACTION, MOVE_FRACTION, SPEED_FRACTION, scaled_motions
from design.tomlwrite import Entry, Table, render, schema_tables
from sim.plant.parameters import schema_keys, truth_params_from_dict
from sim.plant.stiffness import MAX_STEP_EIGENVALUE, stiffest_mode

from .experiment_file import load_experiments

#: RK4 substeps the bench's truth file uses: the accuracy floor (docs/simulator.md).
MIN_SUBSTEPS = 12
STOP_DEFLECTION = 1e-4          #: [m] end-stop deflection under the full push
RELIEF_OVERPRESSURE = 10 * BAR  #: [Pa] over cracking at which the relief passes 2x the valve
#: The paper's bench truth extras that no datasheet changes: value, comment.
BENCH_TRUTH = {
    "valve.spool_travel_limit": (1.0, "mechanical stop of the normalized opening [-]"),
    "valve.flow_smoothing_pressure_bar": (0.2, "dp_s of the signed root [bar]"),
    "chambers.air_release_pressure_bar": (6.0, "p_r [bar]"),
    "chambers.min_bulk_modulus_fraction": (0.01, "e_min [-]"),
    "chambers.relief_cracking_offset_bar": (0.0, "[bar] above the supply"),
    "friction.static_to_coulomb_ratio": (1.25, "F_s / F_c0 [-]"),
    "friction.stribeck_velocity": (0.010, "v_s [m/s]"),
    "friction.smoothing_velocity": (0.004, "v_eps [m/s]"),
    "load.force_loop_time_constant": (0.01, "T_L [s] of the load's force loop"),
    "shutoff.switching_time": (0.01, "[s] load-holding seat valve, open <-> closed"),
    "sensors.noise_seed": (20240917, "numpy default_rng seed of the sensor noise"),
    "loop.computation_delay": (False, "true: u applied one sample late"),
    "mismatch.bulk_modulus_factor": (1.0, "truth / design"),
    "mismatch.moving_mass_factor": (1.0, "truth / design"),
    "mismatch.friction_factor": (1.0, "scales Coulomb, static and viscous friction"),
    "mismatch.supply_pressure_factor": (1.0, "truth / design"),
    "mismatch.valve_frequency_factor": (1.0, "truth / design"),
    "mismatch.valve_damping_factor": (1.0, "truth / design"),
    "mismatch.sensor_noise_factor": (1.0, "truth / design"),
    "integration.min_substeps": (MIN_SUBSTEPS, "RK4 accuracy floor per sample"),
    "integration.scheme": ("rk4", "rk4, two-regime or stick-slide (sim/plant/integration.py)"),
}


def _truth_candidates(ds: Datasheet, params: Params, substeps: int) -> dict:
    push = params.max_piston_force
    stiffness = push / STOP_DEFLECTION
    damping = 2.0 * math.sqrt(stiffness * params.moving_mass) / (push / stiffness)
    full_flow = params.flow_coefficient * math.sqrt(params.supply_pressure - params.tank_pressure)
    volt = ds.si("sensors.noise_rms_mv")
    return {
        **BENCH_TRUTH,
        "valve.natural_frequency_hz": (ds["valve.bandwidth_hz"], "datasheet [Hz]"),
        "valve.damping_ratio": (ds["valve.damping_ratio"], "datasheet [-]"),
        "chambers.relief_flow_gain": (2.0 * full_flow / RELIEF_OVERPRESSURE,
                                      "[m^3/(s Pa)]: 2x the valve's full flow at 10 bar over"),
        "end_stops.stiffness": (stiffness, "k [N/m]: 0.1 mm under the full push"),
        "end_stops.damping": (damping, "c [N s/m^2]: critically damped under the full push"),
        "sensors.adc_bits": (int(ds["sensors.adc_bits"]), "datasheet"),
        "sensors.position_noise_rms_volt": (volt, "datasheet noise_rms_mv [V]"),
        "sensors.pressure_noise_rms_volt": (volt, "datasheet noise_rms_mv [V]"),
        "integration.substeps": (substeps, "RK4 steps per sample (>= 12, h |lambda| <= 2)"),
    }


def _truth_tables(ds: Datasheet, params: Params, substeps: int) -> list[Table]:
    return schema_tables(_truth_candidates(ds, params, substeps),
                         (dotted for dotted, _ in schema_keys().values()),
                         "truth-plant", "extend sim.machine")


def truth_file_text(ds: Datasheet, params: Params, header: str = "") -> str:
    """The machine's truth-plant file, with the substeps its stiffest mode needs."""
    draft = render(_truth_tables(ds, params, MIN_SUBSTEPS))
    truth = truth_params_from_dict(tomllib.loads(draft), params, source=f"{ds.source} (truth)")
    needed = math.ceil(params.sample_time * stiffest_mode(truth).magnitude / MAX_STEP_EIGENVALUE)
    return render(_truth_tables(ds, params, max(MIN_SUBSTEPS, needed)), header=header)


def _mm(value: float) -> str:
    return f"{value * 1e3:.4g} mm"


def experiment_tables(ds: Datasheet, params: Params) -> list[Table]:
    """The machine's three experiments as TOML tables (rules: :mod:`design.scaling`)."""
    motion = scaled_motions(params)
    numbers = machine_numbers(params)
    middle = 0.5 * params.stroke
    slow = min(numbers.extend_speed, numbers.retract_speed)
    peak_load = LOAD_FRACTION * ds["load.max_force_n"]
    load_hz = min(0.5, 0.5 * ds["load.bandwidth_hz"])
    start = 1.5
    move_duration = max(6.0, start + motion.move_time + 2.5)
    sine_hz = motion.sine_frequency_hz
    sine_duration = max(6.0, 1.5 + 3.0 / sine_hz)
    move_speed = SPEED_FRACTION * numbers.extend_speed
    return [
        Table("friction-id", [
            Entry("description", f"Friction identification: the unloaded piston follows the "
                                 f"paper's two sines scaled by {motion.identification_scale:.3g} "
                                 f"about mid-stroke while the estimator identifies viscous and "
                                 f"Coulomb friction; the load experiments compensate with the "
                                 f"result."),
            Entry("title", "Friction identification"), Entry("kind", "friction-id"),
            Entry("duration", 30.0), Entry("start_position", middle, "[m]"),
            Entry("evaluation_start", 2.0)]),
        Table("friction-id.reference", [
            Entry("type", "identification"), Entry("center", middle),
            Entry("amplitude_scale", motion.identification_scale,
                  "of design.friction_id.IDENTIFICATION_SINES"),
            Entry("start_time", 0.5), Entry("fade", 1.0)]),
        Table("sine-squared", [
            Entry("description", f"A sine-squared move over {MOVE_FRACTION:.0%} of the stroke "
                                 f"({_mm(motion.move_from)} -> {_mm(motion.move_to)}) in "
                                 f"{motion.move_time:.3g} s, peak {move_speed:.3g} m/s "
                                 f"({SPEED_FRACTION:.0%} of the valve-limited speed), under a load "
                                 f"of {0.4 * peak_load:.4g} +- {0.6 * peak_load:.4g} N at "
                                 f"{load_hz:g} Hz, in the three controller variants, friction "
                                 f"identified first."),
            Entry("title", "Sine-squared move under a sinusoidal load"), Entry("kind", "load"),
            Entry("friction", "identified"), Entry("duration", move_duration),
            Entry("start_position", motion.move_from), Entry("evaluation_start", 1.0)]),
        Table("sine-squared.reference", [
            Entry("type", "sine-squared"), Entry("from", motion.move_from),
            Entry("to", motion.move_to), Entry("start_time", start),
            Entry("move_duration", motion.move_time)]),
        Table("sine-squared.load", [
            Entry("type", "sine"), Entry("mean", 0.4 * peak_load),
            Entry("amplitude", 0.6 * peak_load),
            Entry("frequency_hz", load_hz), Entry("start_time", 0.0), Entry("fade", 1.0)]),
        Table("sinusoidal", [
            Entry("description", f"The reference {_mm(middle)} + {_mm(motion.sine_amplitude)} "
                                 f"sin(2 pi {sine_hz:.3g} Hz t) (peak {SPEED_FRACTION * slow:.3g} "
                                 f"m/s) under an almost constant load of {peak_load / 1.05:.4g} N "
                                 f"+- 5 %, in the three controller variants, friction identified "
                                 f"first."),
            Entry("title", "Sinusoidal reference under an almost constant load"),
            Entry("kind", "load"), Entry("friction", "identified"),
            Entry("duration", sine_duration), Entry("start_position", middle),
            Entry("evaluation_start", 1.0)]),
        Table("sinusoidal.reference", [
            Entry("type", "sines"), Entry("offset", motion.sine_offset),
            Entry("amplitudes", [motion.sine_amplitude]), Entry("frequencies_hz", [sine_hz]),
            Entry("start_time", 1.0), Entry("fade", 0.5)]),
        Table("sinusoidal.load", [
            Entry("type", "sine"), Entry("mean", peak_load / 1.05),
            Entry("amplitude", 0.05 * peak_load / 1.05), Entry("frequency_hz", sine_hz),
            Entry("start_time", 0.0), Entry("fade", 0.8)]),
    ]


def experiments_file_text(ds: Datasheet, params: Params, header: str = "") -> str:
    """The machine's experiments file (TOML), checked by :mod:`sim.experiment_file`."""
    return render(experiment_tables(ds, params), header=header)


def check_experiments_file(path, params: Params) -> None:
    """Read the experiments file at ``path`` back and check every run fits the stroke."""
    from .experiment_file import check_fits

    for spec in load_experiments(path).values():
        check_fits(spec, params.stroke, params.sample_time)
