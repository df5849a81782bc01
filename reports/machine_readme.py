"""``DIR/README.md`` of a machine folder: the machine's derived numbers, in a person's units.

Everything shown is computed from the machine's design parameters
(:mod:`design.derived`, :mod:`design.gain_rules`, :mod:`design.machine_gains`) and
its experiments file;
the text only converts units (mm, bar, Hz, kN) for reading.
"""
from __future__ import annotations

import math

from design.analysis.gain_design import limiting_factor
from design.derived import machine_numbers
from design.gain_rules import valve_aware_design
from design.machine_gains import design_gains
from design.parameters import Params

HZ = 1.0 / (2.0 * math.pi)


def loop_limits(params: Params, valve_hz: float) -> list[str]:
    """Sentences on what limits the loop: valve, oil column or sampling."""
    n = machine_numbers(params)
    k0 = valve_aware_design(params).force_gain
    nyquist_hz = n.nyquist * HZ
    oil_low, oil_high = n.natural_frequency_min * HZ, n.natural_frequency_max * HZ
    lines = [f"The force loop's bandwidth k_0 = {k0:.4g} 1/s ({k0 * HZ:.3g} Hz) is set by "
             f"{limiting_factor(params)} (rule (R1) of design/gain_rules.py)."]
    if valve_hz < oil_low:
        lines.append(f"The valve ({valve_hz:g} Hz) is slower than the oil column "
                     f"({oil_low:.4g} .. {oil_high:.4g} Hz): the valve's lag, not the oil's "
                     f"compliance, is what the inner loop has to live with.")
    else:
        lines.append(f"The oil column ({oil_low:.4g} .. {oil_high:.4g} Hz) is slower than the "
                     f"valve ({valve_hz:g} Hz): the oil's compliance limits the inner loop.")
    lines.append(f"Sampling: {params.sample_time * 1e3:g} ms, Nyquist {nyquist_hz:.4g} Hz "
                 f"({nyquist_hz / oil_high:.3g} x the oil column's highest frequency).")
    return lines


def render_machine_readme(name: str, params: Params, valve_hz: float, datasheet: str,
                          experiments: dict, warnings: list[str], folder: str = "DIR") -> str:
    """The README text.

    Parameters
    ----------
    name : str
        The machine's name.
    params : Params
        Its design parameters.
    valve_hz : float
        The valve's bandwidth [Hz] (datasheet).
    datasheet : str
        Where the datasheet came from.
    experiments : dict
        name -> ``sim.experiment_file.ExperimentSpec`` of the machine's experiments file.
    warnings : list of str
        The plausibility warnings, one line each.
    folder : str
        The machine folder as the commands of "Next" name it.
    """
    n = machine_numbers(params)
    gains = design_gains(params, valve_natural_frequency=valve_hz / HZ)
    d = valve_aware_design(params)
    lines = [f"# Machine {name}", "",
             f"Written by `hydrosmc machine new` from `{datasheet}`. The files of this folder "
             "that `machine new` owns (`datasheet.toml`, `params.toml`, `truth_plant.toml`, "
             "`experiments.toml`, this README, `design.toml`, `design.md`, `design.png`) are "
             "rewritten by `machine new --force`; "
             "`generated_c/` and `out/` by the commands below.", "",
             "## Derived numbers", "",
             "| quantity | value |", "|---|---:|",
             f"| push force A_k (p_s - alpha p_t) | {n.push_force / 1e3:.4g} kN |",
             f"| pull force A_k (alpha p_s - p_t) | {n.pull_force / 1e3:.4g} kN |",
             f"| valve-limited no-load speed, extending | {n.extend_speed:.4g} m/s |",
             f"| valve-limited no-load speed, retracting | {n.retract_speed:.4g} m/s |",
             f"| time to cross the stroke at the slower speed | {n.stroke_time:.3g} s |",
             f"| hydraulic natural frequency over the stroke | {n.natural_frequency_min * HZ:.4g}"
             f" .. {n.natural_frequency_max * HZ:.4g} Hz (lowest at x_p = "
             f"{n.natural_frequency_min_position * 1e3:.4g} mm) |",
             f"| valve bandwidth (-90 deg) | {valve_hz:g} Hz |",
             f"| sample time, Nyquist frequency | {params.sample_time * 1e3:g} ms, "
             f"{n.nyquist * HZ:.4g} Hz |",
             f"| swept volume A_k stroke | {n.swept_volume_a * 1e6:.4g} ml |",
             f"| flow coefficient c_v | {params.flow_coefficient:.4g} m^4/(s sqrt(N)) |", "",
             "## What limits the loop", "", *loop_limits(params, valve_hz), "",
             "## Gains (`hydrosmc design`, `design.md`)", "",
             f"Designed (default law, design/gain_rules.py): k_0 = {d.force_gain:.4g} 1/s, "
             f"k_p = {d.position_gain:.4g} N/m at mid-stroke (scheduled with the oil column's "
             f"stiffness), k_v = {d.velocity_gain:.4g} N s/m, observer L = {d.lipschitz:.4g} "
             "m/s^4. `design.md` has the analysis of the sampled loop they give (damping, "
             "margins, noise over the stroke); `hydrosmc codegen` refuses them if it is weak.",
             "",
             "The paper's law (the `paper` variants, the reference) runs the paper's cascade "
             f"rule on this machine (design/machine_gains.py): k_0 = {gains.force_gain:.4g} 1/s, "
             f"k_p = {gains.position_gain:.4g} N/m, k_v = {gains.velocity_gain:.4g} N s/m.", "",
             "## Experiments (`experiments.toml`)", ""]
    for spec in experiments.values():
        lines += [f"* `{spec.name}`: {spec.description}"]
    lines += ["", "## Plausibility", ""]
    lines += [f"* {line}" for line in warnings] if warnings else ["No warnings."]
    lines += ["", "## Next", "",
              f"    hydrosmc codegen --machine {folder}     # {folder}/generated_c/double",
              f"    hydrosmc sim sine-squared --machine {folder} --json",
              f"    hydrosmc demo --machine {folder}        # {folder}/out/report.md", ""]
    return "\n".join(lines)
