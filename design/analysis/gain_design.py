"""A machine's gains, designed from its parameter file and checked on its sampled loop.

``hydrosmc design DIR`` (also run by ``hydrosmc machine new``) calls
:func:`design_gains`: the gains are those of the default law's rules
(design/gain_rules.py, (R1)-(R6): the valve's lag, the oil column, the sample
time, the load and the sensor noise), and this module analyses the loop they
give with design.analysis.sampled_loop (python-control for the margins): the
sampled-data loop with the hold, the valve's second-order lag, the HOSM
observer linearized with its describing functions and the sensor noise, at
:data:`STROKE_FRACTIONS` of the stroke, both flow directions, and a
frictionless and the file's sliding seal (:data:`FRICTION_SLOPES`).

The verdict (:func:`weak_gain_problems`), which ``hydrosmc codegen`` refuses
without ``--allow-weak-gains``:

* a mode unstable anywhere;
* the *dominant* damping below :data:`MIN_DAMPING`. Dominant are the modes
  of the tracking loop: natural frequency at most :data:`DOMINANT_BAND`
  times k_0 (the force loop and, with (R2), the position loop both sit at
  k_0). The faster ones (the valve, the observer, the oil column) are
  reported, and must be stable, but are not held to 0.5: the oil column of
  a cylinder without friction has zeta ~0.01 under any law (docs/cascade.md);
* k_0 above 1/(2T), T the valve-plus-hold lag (V1): the force loop faster
  than the valve it commands (rule (R1)'s bound).

The analysis is the loop as the PLC runs it (the output applied in the
sample it is computed in, as the truth plant's ``computation_delay =
false``); :func:`design_gains` also reports the least damping with one
sample of computation delay, for a PLC that applies u a cycle late.
"""
from __future__ import annotations

import dataclasses
import functools
import hashlib
import math
from dataclasses import dataclass

from design.analysis.sampled_loop import Hooks, LinearController, OperatingPoint, analyse
from design.controller import DEFAULT_LAW, law_gains
from design.gain_rules import valve_aware_design
from design.parameters import Params

#: Stroke points of the analysis, as fractions of the stroke.
STROKE_FRACTIONS = (0.01, 0.5, 0.99)
#: Flow directions: extending, retracting.
DIRECTIONS = (1, -1)
#: Friction slopes as multiples of the file's nu: no friction, the sliding seal.
FRICTION_SLOPES = {"none": 0.0, "sliding": 1.0}
#: Load held at the operating points [N] (as design.analysis.loop_report).
LOAD = 200.0
#: Least dominant damping accepted (a well-damped cascade, docs/gain-design.md).
MIN_DAMPING = 0.5
#: Dominant modes: natural frequency <= DOMINANT_BAND k_0 [rad/s].
DOMINANT_BAND = 2.0
#: Below this least damping (of any mode) the report notes a barely damped oil column.
THIN_DAMPING = 0.05


@dataclass(frozen=True)
class PointResult:
    """The analysed loop at one operating point."""

    position: float            #: x_p [m]
    direction: int             #: +1 extending, -1 retracting
    friction: str              #: key of FRICTION_SLOPES
    stable: bool
    dominant_damping: float    #: least damping of the dominant modes [-]
    dominant_frequency_hz: float
    least_damping: float       #: least damping of all modes [-]
    least_frequency_hz: float
    gain_margin: float         #: [-] (loop broken at the valve command)
    phase_margin_deg: float
    modulus_margin: float      #: min |1 + L|
    u_rms: float               #: predicted noise on u [-]
    velocity_error_rms: float  #: predicted noise on v_hat - v [m/s]
    modes: tuple = ()          #: (frequency [Hz], damping [-]) of every mode above 1 Hz

    @property
    def label(self) -> str:
        way = "extending" if self.direction > 0 else "retracting"
        return f"x_p = {self.position:.4g} m, {way}, friction {self.friction}"


@dataclass(frozen=True)
class GainDesign:
    """The designed gains of one parameter set and their analysed loop."""

    k0: float                  #: [1/s]
    kp: float                  #: [N/m] at mid-stroke
    kv: float                  #: [N s/m]
    lipschitz: float           #: L [m/s^4]
    lag: float                 #: T [s] (V1)
    oil_column_min_hz: float
    valve_hz: float
    limited_by: str            #: what set k_0
    points: tuple              #: PointResult, one per operating point
    delayed_least_damping: float   #: least damping with one sample of computation delay

    @property
    def gains(self) -> dict[str, float]:
        return {"k0": self.k0, "kp": self.kp, "kv": self.kv, "L": self.lipschitz}

    @property
    def worst(self) -> PointResult:
        """The point of the least dominant damping (an unstable one first)."""
        return min(self.points, key=lambda p: (p.stable, p.dominant_damping))

    @property
    def least(self) -> PointResult:
        """The point of the least damping of any mode."""
        return min(self.points, key=lambda p: (p.stable, p.least_damping))


def limiting_factor(params: Params) -> str:
    """What sets k_0 by (R1): the valve's lag or the oil column."""
    d = valve_aware_design(params)
    by_valve = 1.0 / (2.0 * d.lag)
    if d.force_gain < by_valve:
        return (f"the oil column (k_0 = omega_h,min/4 = {d.force_gain:.4g} 1/s below "
                f"1/(2T) = {by_valve:.4g} 1/s)")
    valve_part = 2.0 * params.valve_damping_ratio / params.valve_natural_frequency
    share = valve_part / d.lag
    return (f"the valve (k_0 = 1/(2T) = {by_valve:.4g} 1/s; T = {d.lag * 1e3:.3g} ms, "
            f"{100 * share:.0f} % spool, {100 * (1 - share):.0f} % sample hold)")


def _point_result(params: Params, r, x_p: float, direction: int, friction: str,
                  k0: float) -> PointResult:
    fast = [m for m in r.modes if m.frequency_hz > 1.0]
    band = [m for m in fast if 2.0 * math.pi * m.frequency_hz <= DOMINANT_BAND * k0] or fast
    dominant = min(band, key=lambda m: m.damping)
    least = min(fast, key=lambda m: m.damping)
    return PointResult(position=x_p, direction=direction, friction=friction, stable=r.stable,
                       dominant_damping=dominant.damping,
                       dominant_frequency_hz=dominant.frequency_hz,
                       least_damping=least.damping, least_frequency_hz=least.frequency_hz,
                       gain_margin=r.gain_margin, phase_margin_deg=r.phase_margin_deg,
                       modulus_margin=r.modulus_margin, u_rms=r.u_rms,
                       velocity_error_rms=r.velocity_error_rms,
                       modes=tuple((m.frequency_hz, m.damping) for m in fast))


def design_gains(params: Params, gains=None) -> GainDesign:
    """Design (default: the rules' gains) and analyse the loop of ``params``.

    ``gains`` (9,), order design.controller.GAIN_NAMES, analyses other gains
    of the default law instead (a study; the rules' are what codegen emits).
    """
    # cached by value: the same parameters from another file are the same design
    return _design(dataclasses.replace(params, source="<design>"),
                   None if gains is None else tuple(float(g) for g in gains))


@functools.lru_cache(maxsize=16)
def _design(params: Params, gains: tuple | None) -> GainDesign:
    d = valve_aware_design(params)
    vector = law_gains(params, DEFAULT_LAW) if gains is None else gains
    controller = LinearController(params, DEFAULT_LAW)
    k0 = float(vector[0])
    points = []
    for fraction in STROKE_FRACTIONS:
        x_p = fraction * params.stroke
        for direction in DIRECTIONS:
            for friction, multiple in FRICTION_SLOPES.items():
                point = OperatingPoint(x_p, LOAD, direction, multiple * params.friction_viscous)
                r = analyse(params, DEFAULT_LAW, vector, point, controller=controller)
                points.append(_point_result(params, r, x_p, direction, friction, k0))
    worst = min(points, key=lambda p: (p.stable, p.least_damping))
    delayed = analyse(params, DEFAULT_LAW, vector,
                      OperatingPoint(worst.position, LOAD, worst.direction,
                                     FRICTION_SLOPES[worst.friction] * params.friction_viscous),
                      hooks=Hooks(computation_delay=True), controller=controller)
    delayed_least = (min(m.damping for m in delayed.modes if m.frequency_hz > 1.0)
                     if delayed.stable else -math.inf)
    return GainDesign(k0=k0, kp=float(vector[1]), kv=float(vector[2]),
                      lipschitz=d.lipschitz if gains is None else math.nan, lag=d.lag,
                      oil_column_min_hz=d.oil_column_min / (2 * math.pi),
                      valve_hz=params.valve_natural_frequency / (2 * math.pi),
                      limited_by=limiting_factor(params), points=tuple(points),
                      delayed_least_damping=delayed_least)


def weak_gain_problems(design: GainDesign) -> list[str]:
    """Why the designed loop is weak (empty: it is not); one line each, naming the worst point."""
    problems = []
    unstable = [p for p in design.points if not p.stable]
    if unstable:
        p = min(unstable, key=lambda q: q.least_damping)
        problems.append(f"the loop is unstable at {p.label} (mode {p.least_frequency_hz:.1f} Hz, "
                        f"zeta {p.least_damping:+.3f})")
    worst = min(design.points, key=lambda q: q.dominant_damping)
    if worst.dominant_damping < MIN_DAMPING:
        problems.append(f"dominant damping {worst.dominant_damping:.3f} < {MIN_DAMPING} at "
                        f"{worst.label} (mode {worst.dominant_frequency_hz:.1f} Hz)")
    if design.k0 > 1.0 / (2.0 * design.lag) * (1 + 1e-9):   # rounding of the rule's own value
        problems.append(f"k0 = {design.k0:.4g} 1/s is too high for the valve: above "
                        f"1/(2T) = {1 / (2 * design.lag):.4g} 1/s (T = {design.lag * 1e3:.3g} ms, "
                        f"valve {design.valve_hz:g} Hz and the sample hold)")
    return problems


def params_digest(text: str) -> str:
    """sha256 of a parameter file's text (what design.toml is bound to)."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def report_lines(design: GainDesign) -> list[str]:
    """The short report: gains, bandwidth, what limits the loop, damping, margins, noise."""
    worst, least = design.worst, design.least
    stable = all(p.stable for p in design.points)
    margins = min(design.points, key=lambda p: p.modulus_margin)
    noisiest = max(design.points, key=lambda p: (p.u_rms if p.stable else -1.0))
    lines = [
        f"gains: k0 = {design.k0:.4g} 1/s, kp = {design.kp:.4g} N/m (mid-stroke), "
        f"kv = {design.kv:.4g} N s/m, L = {design.lipschitz:.4g} m/s^4",
        f"bandwidth: force and position loop k0 = {design.k0:.4g} rad/s "
        f"({design.k0 / (2 * math.pi):.2f} Hz); valve {design.valve_hz:g} Hz, slowest oil "
        f"column {design.oil_column_min_hz:.1f} Hz",
        f"limited by: {design.limited_by}",
        f"loop ({len(design.points)} points: {len(STROKE_FRACTIONS)} stroke positions x "
        f"{len(DIRECTIONS)} flow directions x friction none/sliding): "
        + ("stable everywhere" if stable else "UNSTABLE somewhere"),
        f"dominant damping (modes <= {DOMINANT_BAND:g} k0): least {worst.dominant_damping:.3f} "
        f"({worst.dominant_frequency_hz:.1f} Hz) at {worst.label}; required >= {MIN_DAMPING}",
        f"least damped mode of all: {least.least_frequency_hz:.1f} Hz, zeta "
        f"{least.least_damping:+.3f} at {least.label}"
        f" (with one sample of computation delay: {design.delayed_least_damping:+.3f})",
        f"margins (loop broken at the valve command): least modulus margin "
        f"{margins.modulus_margin:.3f} at {margins.label} (gain margin "
        f"{margins.gain_margin:.3g}, phase margin {margins.phase_margin_deg:.1f} deg)",
        f"predicted noise: u RMS up to {noisiest.u_rms:.4f}, v_hat - v RMS up to "
        f"{max(p.velocity_error_rms for p in design.points if p.stable) * 1e3:.2f} mm/s"
        if any(p.stable for p in design.points) else "predicted noise: none (unstable)",
    ]
    if least.stable and least.least_damping < THIN_DAMPING:
        lines.append(f"note: the mode at {least.least_frequency_hz:.1f} Hz (the oil column) is "
                     f"barely damped, zeta {least.least_damping:+.3f}: control adds little "
                     "damping there, the seals' friction the rest (docs/cascade.md)")
    problems = weak_gain_problems(design)
    lines.append("verdict: " + ("well damped" if not problems else "WEAK: " + "; ".join(problems)))
    return lines


def point_table(design: GainDesign) -> list[str]:
    """Markdown table of every analysed point."""
    rows = ["| x_p [m] | flow | friction | stable | dominant zeta (Hz) | least zeta (Hz) | "
            "gain margin | phase margin [deg] | modulus margin | u RMS | v_hat-v [mm/s] |",
            "|---:|---|---|---|---|---|---:|---:|---:|---:|---:|"]
    for p in design.points:
        rows.append(
            f"| {p.position:.4g} | {'out' if p.direction > 0 else 'in'} | {p.friction} | "
            f"{'yes' if p.stable else 'NO'} | {p.dominant_damping:+.3f} "
            f"({p.dominant_frequency_hz:.1f}) | {p.least_damping:+.3f} "
            f"({p.least_frequency_hz:.1f}) | {p.gain_margin:.3g} | {p.phase_margin_deg:.1f} | "
            f"{p.modulus_margin:.3f} | {p.u_rms:.4f} | {p.velocity_error_rms * 1e3:.2f} |")
    return rows


def design_toml(design: GainDesign, params_sha256: str) -> str:
    """``DIR/design.toml``: the gains and the verdict, bound to the parameter file's hash."""
    problems = weak_gain_problems(design)
    worst = design.worst

    def text(value: str) -> str:
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'

    lines = [
        "# Gains designed by `hydrosmc design` (design.analysis.gain_design) for params.toml.",
        "# Written, not read back for the gains: codegen emits the rules' gains of",
        "# design/gain_rules.py and reads only the verdict, for this params.toml only.",
        f"params_sha256 = {text(params_sha256)}",
        "",
        "[gains]",
        f"k0 = {design.k0!r}  # [1/s]",
        f"kp = {design.kp!r}  # [N/m] at mid-stroke",
        f"kv = {design.kv!r}  # [N s/m]",
        f"L = {design.lipschitz!r}  # [m/s^4]",
        "",
        "[verdict]",
        f"weak = {'true' if problems else 'false'}",
        f"problems = [{', '.join(text(p) for p in problems)}]",
        f"dominant_damping = {worst.dominant_damping!r}",
        f"worst_point = {text(worst.label)}",
        f"least_damping = {design.least.least_damping!r}",
        f"limited_by = {text(design.limited_by)}",
    ]
    return "\n".join(lines) + "\n"


def design_markdown(design: GainDesign, name: str) -> str:
    """``DIR/design.md``: the report and the table of every analysed point."""
    lines = [f"# Gain design of {name}", "",
             "Written by `hydrosmc design` (design/analysis/gain_design.py; rules: "
             "design/gain_rules.py, docs/gain-design.md).", "", "```text"]
    lines += report_lines(design)
    lines += ["```", "", "Every analysed operating point (at rest under "
              f"{LOAD:g} N; sampled loop with hold, valve lag, observer and sensor noise):", ""]
    lines += point_table(design)
    lines += ["", "![modes of the designed loop](design.png)"]
    return "\n".join(lines) + "\n"
