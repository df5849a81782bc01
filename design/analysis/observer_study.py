"""The numbers behind docs/observer.md: ``python -m design.analysis.observer_study``.

Runs on the design model (design.analysis.design_loop, casadi mapaccum), prints
Markdown tables:

1. the Lipschitz constant L of the load observer against closed-loop tracking,
   load- and velocity-estimate errors, without and with sensor noise;
2. the velocity source of the friction identification (load observer z_1 or
   the model-free position differentiator);
3. the phase lag of the linear filter (41).

``python -m design.analysis.observer_study DIR`` runs the same study on a
machine folder's parameters (``hydrosmc machine new``), with the scenario
scaled to the machine (:func:`machine_scenario`, rules of
:mod:`design.scaling`); without DIR it is the paper's bench and the paper's
scenario (:data:`PAPER_SCENARIO`), the numbers of docs/observer.md.
"""
from __future__ import annotations

import logging
import sys
from dataclasses import dataclass

import numpy as np

from design import build_design, load_params
from design.baseline import phase_lag_deg
from design.controller import VARIANT_MODES, initial_state, paper_gains
from design.differentiator import levant_gains, paper_preset_gains
from design.friction_id import (
    IDENTIFICATION_VELOCITY_NOISE,
    friction_id_gains,
    identification_reference,
)
from design.hosm_observer import load_lipschitz_bound
from design.machine import MachineFolder
from design.parameters import Params
from design.scaling import LOAD_FRACTION, scaled_motions

from .design_loop import simulate_closed_loop, simulate_identification

LOG = logging.getLogger(__name__)

#: Sensor noise of the design studies' noisy runs (this study and
#: tests/test_friction_id.py): white Gaussian, RMS 1e-5 m on x_p and 200 Pa on
#: each pressure [m, Pa, Pa]. The design studies' own round assumption, of the
#: order of the simulator's sensor noise but not read from it (design does not
#: depend on sim): sim/plant/truth_plant.toml has 2e-4 V RMS on every
#: transducer, which is 9.4 um on the position (10 V over the stroke) and
#: 200 Pa on the pressures (10 V over 100 bar).
SENSOR_NOISE_RMS = (1e-5, 200.0, 200.0)
NOISE_SEED = 7
#: Load bandwidths [Hz] of the L sweep besides the parameter file's f_b.
SWEEP_LOAD_BANDWIDTHS_HZ = (3.0, 10.0, 20.0)
#: Load bandwidths [Hz] of the observer during the identification run.
IDENTIFICATION_LOAD_BANDWIDTHS_HZ = (3.0, 4.0)


@dataclass(frozen=True)
class StudyScenario:
    """The study's motion, load and noise (SI).

    Attributes
    ----------
    offset, amplitude, frequency_hz : float
        Reference ``offset + amplitude sin(2 pi f t)`` [m, m, Hz].
    load : float
        Load ramped in over 1 s, plus 10 % at 0.5 Hz [N].
    noise : tuple
        Sensor noise RMS on x_p, p_A, p_B [m, Pa, Pa].
    identification_scale : float
        Factor on the paper's identification sines [-].
    """

    offset: float
    amplitude: float
    frequency_hz: float
    load: float
    noise: tuple
    identification_scale: float = 1.0


#: The paper's bench: experiment-2-like, 300 N (docs/observer.md).
PAPER_SCENARIO = StudyScenario(0.1, 0.02, 1.0, 300.0, SENSOR_NOISE_RMS)


def machine_scenario(params: Params) -> StudyScenario:
    """The study scaled to a machine: the sine of :mod:`design.scaling` about mid-stroke,
    half the observer's load amplitude, noise 2e-5 of each full scale (the paper's
    0.2 mV on 10 V) and the identification sines scaled likewise."""
    motion = scaled_motions(params)
    return StudyScenario(motion.sine_offset, motion.sine_amplitude, motion.sine_frequency_hz,
                         LOAD_FRACTION * params.observer_load_amplitude,
                         (2e-5 * params.stroke, 2e-5 * params.pressure_sensor_max,
                          2e-5 * params.pressure_sensor_max), motion.identification_scale)


def _smoothstep(time, duration):
    s = np.clip(time / duration, 0.0, 1.0)
    return s ** 3 * (10 - 15 * s + 6 * s ** 2)


def _noise(n, seed=NOISE_SEED, rms=SENSOR_NOISE_RMS):
    return np.random.default_rng(seed).standard_normal((n, 3)) * rms


def _at_rest(params, position):
    p_b = 0.5 * params.supply_pressure
    return [position, 0.0, params.area_ratio * p_b, p_b]


def lipschitz_sweep(design, lipschitz_values, duration=6.0, scenario=PAPER_SCENARIO):
    """Rows (label, L, noisy, tracking RMS [m], F error RMS [N], v error RMS [m/s]).

    Experiment-2-like (the paper's scenario): reference 0.1 + 0.02 sin(2 pi t) m,
    load ramped to 300 N in 1 s plus a 10 % sine at 0.5 Hz; errors over t > 2 s.
    """
    p = design.params
    time = np.arange(int(round(duration / p.sample_time))) * p.sample_time
    w = 2 * np.pi * scenario.frequency_hz
    a, x0 = scenario.amplitude, scenario.offset
    reference = np.stack([x0 + a * np.sin(w * time), a * w * np.cos(w * time),
                          -a * w * w * np.sin(w * time)], axis=1)
    load = scenario.load * _smoothstep(time, 1.0) * (1 + 0.1 * np.sin(np.pi * time))
    late = time > 2.0
    rows = []
    for label, lipschitz in lipschitz_values:
        mu = paper_preset_gains(p) if lipschitz is None else levant_gains(3, lipschitz)
        for noisy in (False, True):
            noise = _noise(time.size, rms=scenario.noise) if noisy else None
            with np.errstate(all="ignore"):
                states, log = simulate_closed_loop(
                    design, _at_rest(p, x0), initial_state(p, x0), reference, load,
                    paper_gains(p, mu), VARIANT_MODES["proposed"], noise=noise)
            plant = states[:-1]

            def rms(x):
                return float(np.sqrt(np.mean(x[late] ** 2)))

            rows.append((label, lipschitz, noisy, rms(plant[:, 0] - reference[:, 0]),
                         rms(log[:, 1] - load), rms(log[:, 0] - plant[:, 1])))
    return rows


def identification_sources(design, duration=25.0, settled=20.0,
                           velocity_noise=IDENTIFICATION_VELOCITY_NOISE,
                           observer_gains=None, sources=("observer", "differentiator"),
                           scenario=PAPER_SCENARIO):
    """Rows (source, noisy, tracking RMS [m], worst nu error, worst F_c0 error) after ``settled``.

    The paper's identification reference about mid-stroke, unloaded, friction
    learnt from zero (design.analysis.design_loop.simulate_identification).
    """
    p = design.params
    time = np.arange(int(round(duration / p.sample_time))) * p.sample_time
    mid = p.stroke / 2
    x, dx, ddx = identification_reference(time, mid)
    if scenario.identification_scale != 1.0:
        scale = scenario.identification_scale
        x, dx, ddx = mid + scale * (x - mid), scale * dx, scale * ddx
    reference = np.stack([x, dx, ddx], axis=1)
    id_gains = friction_id_gains(p, dx, velocity_noise)
    rows = []
    for source in sources:
        for noisy in (False, True):
            states, log = simulate_identification(
                design, _at_rest(p, mid), reference, paper_gains(p, observer_gains), id_gains,
                noise=_noise(time.size, 2011, scenario.noise) if noisy else None,
                velocity_source=source)
            after = time >= settled
            tracking = float(np.sqrt(np.mean((states[:-1, 0] - x)[time > 1.0] ** 2)))
            rows.append((source, noisy, tracking,
                         float(np.abs(log[after, 2] / p.friction_viscous - 1).max()),
                         float(np.abs(log[after, 3] / p.friction_coulomb - 1).max())))
    return rows


def main(argv=None) -> int:
    """Print the tables of docs/observer.md (``argv``: optionally a machine folder)."""
    logging.basicConfig(level=logging.INFO)
    argv = sys.argv[1:] if argv is None else argv
    if argv:
        machine = MachineFolder.open(argv[0])
        params = load_params(machine.params)
        scenario = machine_scenario(params)
        LOG.info("machine %s (%s): sine %.4g m +- %.4g m at %.3g Hz, load %.4g N",
                 machine.name, machine.params, scenario.offset, scenario.amplitude,
                 scenario.frequency_hz, scenario.load)
    else:
        params, scenario = load_params(), PAPER_SCENARIO
    design = build_design(params)
    default = load_lipschitz_bound(params)
    f_b = params.observer_load_bandwidth / (2 * np.pi)     # [Hz]

    def at_bandwidth(hz) -> float:
        # L = omega_b^2 F_amp / m_k grows with the square of the bandwidth
        return float(default * (hz / f_b) ** 2)

    sweep: list[tuple[str, float | None]] = [("paper preset", None), ("1e4", 1e4), ("1e5", 1e5)]
    designed = [(f"f_b = {hz:g} Hz", at_bandwidth(hz)) for hz in SWEEP_LOAD_BANDWIDTHS_HZ]
    designed.append((f"default (f_b = {f_b:g} Hz)", default))
    designed.sort(key=lambda row: row[1])
    sweep += designed
    out = ["| L [m/s^4] | noise | tracking RMS [mm] | F_ext error RMS [N] | v error RMS [mm/s] |",
           "|---|---|---|---|---|"]
    for label, lipschitz, noisy, track, force, velocity in lipschitz_sweep(
            design, sweep, scenario=scenario):
        value = "preset" if lipschitz is None else f"{lipschitz:.3g}"
        out.append(f"| {label}: {value} | {'yes' if noisy else 'no'} | {track * 1e3:.3g} | "
                   f"{force:.3g} | {velocity * 1e3:.3g} |")
    out += ["", "| velocity source | noise | tracking RMS [mm] | worst nu error "
                "| worst F_c0 error |", "|---|---|---|---|---|"]
    for source, noisy, track, nu, fc in identification_sources(design, scenario=scenario):
        out.append(f"| {source} | {'yes' if noisy else 'no'} | {track * 1e3:.3g} | "
                   f"{nu * 100:.1f} % | {fc * 100:.1f} % |")
    out += ["", "| observer L during identification | noise | tracking RMS [mm] | worst nu error |"
                " worst F_c0 error |", "|---|---|---|---|---|"]
    for hz in IDENTIFICATION_LOAD_BANDWIDTHS_HZ:
        rows = identification_sources(design, observer_gains=levant_gains(3, at_bandwidth(hz)),
                                      sources=("observer",), scenario=scenario)
        for _, noisy, track, nu, fc in rows:
            out.append(f"| f_b = {hz:g} Hz | {'yes' if noisy else 'no'} | {track * 1e3:.3g} | "
                       f"{nu * 100:.1f} % | {fc * 100:.1f} % |")
    out += ["", "| frequency | phase lag of (41) |", "|---|---|"]
    for frequency in (1.0, 5.0):
        out.append(f"| {frequency:g} Hz | {phase_lag_deg(params, frequency):.2f} deg |")
    sys.stdout.write("\n".join(out) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
