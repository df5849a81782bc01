"""The default controller's gains and its sampled loop, for a parameter file.

Run ``python -m design.analysis.loop_report [params.toml]``; the text it prints
is the block of ``docs/cascade.md`` section "The sampled loop with the valve"
(a test keeps the two identical). It shows

* the numbers of the gain rules (design/gain_rules.py, (R1)-(R6)) and why the
  paper's cascade of docs/cascade.md's first half is not what the bench
  runs: the oil column's stiffness K_h against the cascade's own gains, and
  the apparent mass ``K_h T / k_0`` the valve lag gives the paper's loop;
* the least-damped mode of both laws (design.analysis.sampled_loop) over the
  stroke, for a frictionless seal, the file's sliding friction and a stuck
  seal, with the predicted noise and the modulus margin.
"""
from __future__ import annotations

import argparse
import math
import sys

from design.analysis.sampled_loop import Hooks, LinearController, OperatingPoint, analyse
from design.controller import DEFAULT_LAW, PAPER_LAW, law_gains
from design.gain_rules import valve_aware_design
from design.parameters import Params, load_params

#: Stroke positions of the report, as fractions of the stroke.
STROKE_FRACTIONS = (0.01, 0.5, 0.99)
#: Load held in the report's operating points [N].
LOAD = 200.0
#: Friction slopes of the report as multiples of the file's nu: a frictionless
#: seal, the sliding one, and a stuck one (100 nu; the truth plant's stick
#: band has F_s / v_eps = 75 nu).
SLOPE_MULTIPLES = {"none": 0.0, "sliding": 1.0, "stuck": 100.0}


def friction_slopes(params: Params) -> dict[str, float]:
    """Friction slopes b [N s/m] of the report (:data:`SLOPE_MULTIPLES` times nu)."""
    return {label: k * params.friction_viscous for label, k in SLOPE_MULTIPLES.items()}


def gain_lines(params: Params) -> list[str]:
    """The rules' numbers and the hidden K_h loop of the paper's law."""
    d = valve_aware_design(params)
    m, tau = params.moving_mass, params.sample_time
    paper_k0, paper_kp, paper_kv = params.force_gain, params.position_gain, params.velocity_gain
    apparent = m + d.stiffness_reference * d.lag / paper_k0
    return [
        f"valve {params.valve_natural_frequency / (2 * math.pi):g} Hz / zeta "
        f"{params.valve_damping_ratio:g}, sample time {tau * 1e3:g} ms: lag T = "
        f"2 zeta_v/omega_v + tau/2 = {d.lag * 1e3:.3f} ms (V1)",
        f"oil column K_h = -dL_f h/dv (V2): {d.stiffness_reference:.4g} N/m at x_ref = "
        f"{d.reference_position:g} m, omega_h = {d.oil_column_reference:.1f} rad/s "
        f"({d.oil_column_reference / (2 * math.pi):.1f} Hz); slowest "
        f"{d.oil_column_min:.1f} rad/s ({d.oil_column_min / (2 * math.pi):.1f} Hz) at "
        f"{d.oil_column_min_position:g} m",
        "",
        "paper's law and printed gains on this valve:",
        f"  K_h / (k0 kv) = {d.stiffness_reference / (paper_k0 * paper_kv):.1f}: the cancelled "
        f"-K_h v dominates the cascade's own velocity gain",
        f"  apparent mass m_k + K_h T / k0 = {apparent:.2f} kg (m_k = {m:g} kg): low mode "
        f"sqrt(kp / that) = {math.sqrt(paper_kp / apparent) / (2 * math.pi):.1f} Hz",
        "",
        "default gains (design/gain_rules.py):",
        f"  (R1) k0 = min(1/(2T), omega_h,min/4) = {d.force_gain:.2f} 1/s",
        f"  (R2) kp = K_h(x_ref) = {d.position_gain:.4g} N/m (scheduled with K_h(x)), "
        f"K_v = {d.position_loop_gain:.2f} 1/s",
        f"  (R3) kv = {'2 m_k k0' if d.velocity_gain > 0 else '0 (phi_h above -120 deg)'} = "
        f"{d.velocity_gain:.2f} N s/m",
        f"  (R4) phi_h = {math.degrees(d.valve_phase_reference):.1f} deg at omega_h(x_ref): "
        f"c_a = 1 - cos phi_h = {d.acceleration_factor:.4f}",
        f"  (R5) L = min({d.load_lipschitz:.4g} load bound, {d.noise_lipschitz:.4g} noise "
        f"bound) = {d.lipschitz:.4g} m/s^4",
        f"  (R6) Coulomb ramp over 2/k0 = {2e3 / d.force_gain:.2f} ms at reversals",
    ]


def mode_lines(params: Params) -> list[str]:
    """Least-damped mode of both laws over stroke and friction (average flow direction)."""
    lines = [f"{'law':<30} {'friction':<9} {'b [N s/m]':>9} {'x_p [m]':>8}  "
             f"{'mode [Hz]':>9} {'zeta':>7}  {'v_hat-v [mm/s]':>14} {'u RMS':>7} {'modulus':>7}"]
    for law in (PAPER_LAW, DEFAULT_LAW):
        controller = LinearController(params, law)
        gains = law_gains(params, law)
        for label, slope in friction_slopes(params).items():
            hooks = [("", Hooks())]
            if law == PAPER_LAW:
                hooks.append((" (large)", Hooks(coulomb="large")))
            for suffix, hook in hooks:
                for fraction in STROKE_FRACTIONS:
                    x_p = fraction * params.stroke
                    r = analyse(params, law, gains, OperatingPoint(x_p, LOAD, 0, slope),
                                hooks=hook, controller=controller)
                    mode = r.least_damped
                    noise = (f"{r.velocity_error_rms * 1e3:>14.2f} {r.u_rms:>7.4f}"
                             if r.stable else f"{'unstable':>14} {'':>7}")
                    lines.append(f"{law + suffix:<30} {label:<9} {slope:>9.1f} {x_p:>8.4f}  "
                                 f"{mode.frequency_hz:>9.1f} {mode.damping:>+7.3f}  {noise} "
                                 f"{r.modulus_margin:>7.3f}")
    return lines


def loop_report(params: Params) -> str:
    """The text of the report (the block in docs/cascade.md)."""
    lines = gain_lines(params)
    lines += ["", f"least-damped mode of the sampled loop at rest under {LOAD:g} N "
              "(design.analysis.sampled_loop; (large): sign(v_hat) at large amplitude):"]
    lines += mode_lines(params)
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Print :func:`loop_report` for a parameter file (default: the paper's)."""
    parser = argparse.ArgumentParser(prog="python -m design.analysis.loop_report",
                                     description="default gains and the sampled loop's modes")
    parser.add_argument("params", nargs="?", default=None, help="parameter TOML file")
    args = parser.parse_args(argv)
    sys.stdout.write(loop_report(load_params(args.params)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
