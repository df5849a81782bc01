"""Plausibility of a datasheet: every derived number against physics and typical ranges.

:func:`check_datasheet` returns one :class:`design.datasheet.Finding` per
problem, naming the datasheet key to look at; errors refuse the datasheet
(:func:`require_plausible`), warnings are printed and the machine is built.
Nothing is capped or corrected silently. The rules and their reasons
(docs/your-machine.md, "Plausibility"):

errors
  * ``rod >= bore``; ``tank >= supply``; a pressure range below the supply;
  * a dead volume below 1e-3 of the swept volume ``A_k stroke`` (litres in an
    ml key give 1e-3 of the real value) or larger than it (mm^3 in an ml key,
    or hoses that hold more oil than the cylinder displaces: the oil column
    is then the hoses', not the cylinder's);
  * a valve-limited no-load speed above 5 m/s (no hydraulic cylinder drive
    does that; a flow or bore unit slip does) or below 1 mm/s;
  * the oil column's natural frequency (highest over the stroke) above the
    Nyquist frequency ``1 / (2 tau)``: the sampled controller cannot act on it;
  * the load's bandwidth at or above the Nyquist frequency (its L of (37)
    could not be observed);
  * a load the cylinder cannot hold in either direction (max_force above
    push and pull), or below 1e-3 of the push force (kN in an N key);
  * Coulomb friction that the cylinder cannot overcome (at or above the
    smaller of push and pull); viscous friction that eats the push force
    before the valve-limited speed; leakage at supply pressure above the
    valve's nominal flow;

warnings
  * a dead volume below 1 % of the swept volume;
  * a load above the smaller of push and pull (held in one direction only)
    or below 2 % of the push force;
  * the load's bandwidth above half the valve's; friction above 20 % of the
    push force; leakage above 10 % of the nominal flow;
  * a bulk modulus below 3000 bar (much entrained air, or MPa for bar) or
    above 20000 bar (stiffer than mineral oil); a pressure range above 10
    times the supply (the ADC resolution of the pressures is wasted);
    transducer noise above 1 % of full scale.
"""
from __future__ import annotations

import math

from .datasheet import Datasheet, DatasheetError, Finding
from .derived import MachineNumbers, machine_numbers
from .machine_params import params_from_datasheet, piston_area
from .parameters import ParameterError

MAX_SPEED = 5.0           #: [m/s] a valve-limited speed above it is an error
MIN_SPEED = 1e-3          #: [m/s] below it likewise
DEAD_VOLUME_MIN = 1e-3    #: error below this fraction of A_k stroke
DEAD_VOLUME_LOW = 1e-2    #: warning below
DEAD_VOLUME_MAX = 1.0     #: error above: a dead volume larger than the swept volume


def _relations(ds: Datasheet) -> list[Finding]:
    """Checks between keys that the conversion needs to hold."""
    found = []
    if ds["cylinder.rod_mm"] >= ds["cylinder.bore_mm"]:
        found.append(Finding("error", "cylinder.rod_mm",
                             f"rod {ds['cylinder.rod_mm']:g} mm is not smaller than the bore "
                             f"{ds['cylinder.bore_mm']:g} mm (no annulus for chamber B)"))
    supply, tank = ds["hydraulics.supply_pressure_bar"], ds["hydraulics.tank_pressure_bar"]
    if tank >= supply:
        found.append(Finding("error", "hydraulics.tank_pressure_bar",
                             f"tank {tank:g} bar is not below the supply {supply:g} bar"))
    if ds["sensors.pressure_range_bar"] < supply:
        found.append(Finding("error", "sensors.pressure_range_bar",
                             f"range {ds['sensors.pressure_range_bar']:g} bar is below the "
                             f"supply {supply:g} bar: the transducers would saturate"))
    return found


def _volumes(ds: Datasheet) -> list[Finding]:
    swept = piston_area(ds) * ds.si("cylinder.stroke_mm")
    found = []
    for chamber in ("a", "b"):
        key = f"cylinder.dead_volume_{chamber}_ml"
        ratio = ds.si(key) / swept
        shown = f"{ds[key]:g} ml is {ratio:.3g} x the swept volume {swept * 1e6:.4g} ml"
        if ratio < DEAD_VOLUME_MIN:
            found.append(Finding("error", key, f"{shown}; a value in litres? "
                                               f"({ds[key]:g} l = {ds[key] * 1e3:g} ml)"))
        elif ratio > DEAD_VOLUME_MAX:
            found.append(Finding("error", key, f"{shown}: larger than the swept volume (a value "
                                               f"in mm^3 or ul? if not, the hoses dominate the "
                                               f"oil column: mount the valve nearer the "
                                               f"cylinder)"))
        elif ratio < DEAD_VOLUME_LOW:
            found.append(Finding("warning", key, f"{shown}: unusually small (valve on the "
                                                 f"cylinder?); check the unit"))
    return found


def _derived(ds: Datasheet, n: MachineNumbers) -> list[Finding]:
    found = []
    fast = max(n.extend_speed, n.retract_speed)
    slow = min(n.extend_speed, n.retract_speed)
    speeds = f"extend {n.extend_speed:.3g} m/s, retract {n.retract_speed:.3g} m/s"
    if fast > MAX_SPEED:
        found.append(Finding("error", "valve.nominal_flow_l_min",
                             f"valve-limited no-load speed {speeds} exceeds {MAX_SPEED:g} m/s: "
                             f"flow too large for the bore (l/s for l/min? bore in cm?)"))
    if slow < MIN_SPEED:
        found.append(Finding("error", "valve.nominal_flow_l_min",
                             f"valve-limited no-load speed {speeds} is below "
                             f"{MIN_SPEED * 1e3:g} mm/s: the valve cannot move this cylinder"))
    nyquist_hz = n.nyquist / (2 * math.pi)
    if n.natural_frequency_max >= n.nyquist:
        found.append(Finding(
            "error", "control.sample_time_ms",
            f"the oil column's natural frequency reaches "
            f"{n.natural_frequency_max / (2 * math.pi):.4g} Hz (lowest "
            f"{n.natural_frequency_min / (2 * math.pi):.4g} Hz), above the Nyquist "
            f"frequency {nyquist_hz:.4g} Hz of the {ds['control.sample_time_ms']:g} ms sample: "
            f"the controller cannot act on it (sample faster; or the dead volumes are too small)"))
    load_hz, valve_hz = ds["load.bandwidth_hz"], ds["valve.bandwidth_hz"]
    if load_hz >= nyquist_hz:
        found.append(Finding("error", "load.bandwidth_hz",
                             f"{load_hz:g} Hz is at or above the Nyquist frequency "
                             f"{nyquist_hz:.4g} Hz"))
    elif load_hz > 0.5 * valve_hz:
        found.append(Finding("warning", "load.bandwidth_hz",
                             f"{load_hz:g} Hz is above half the valve's bandwidth {valve_hz:g} Hz: "
                             f"the valve cannot counter such loads"))
    found += _forces(ds, n, fast)
    return found


def _forces(ds: Datasheet, n: MachineNumbers, fast: float) -> list[Finding]:
    found = []
    push, pull = n.push_force, n.pull_force
    forces = f"push {push:.4g} N, pull {pull:.4g} N at supply pressure"
    load = ds["load.max_force_n"]
    if load > max(push, pull):
        found.append(Finding("error", "load.max_force_n",
                             f"{load:g} N exceeds what the cylinder can hold ({forces})"))
    elif load > min(push, pull):
        found.append(Finding("warning", "load.max_force_n",
                             f"{load:g} N is held in one direction only ({forces})"))
    if load < 1e-3 * push:
        found.append(Finding("error", "load.max_force_n",
                             f"{load:g} N is below 0.1 % of the push force {push:.4g} N; a value "
                             f"in kN? ({load:g} kN = {load * 1e3:g} N)"))
    elif load < 0.02 * push:
        found.append(Finding("warning", "load.max_force_n",
                             f"{load:g} N is below 2 % of the push force {push:.4g} N: the "
                             f"cylinder is much larger than its load"))
    coulomb = ds["friction.coulomb_n"]
    if coulomb >= min(push, pull):
        found.append(Finding("error", "friction.coulomb_n",
                             f"{coulomb:g} N is not below what the cylinder can push/pull "
                             f"({forces}): it could not move"))
    elif coulomb > 0.2 * push:
        found.append(Finding("warning", "friction.coulomb_n",
                             f"{coulomb:g} N is above 20 % of the push force {push:.4g} N"))
    viscous_force = ds["friction.viscous_n_s_per_m"] * fast
    if viscous_force >= push:
        found.append(Finding("error", "friction.viscous_n_s_per_m",
                             f"{viscous_force:.4g} N at the valve-limited speed {fast:.3g} m/s "
                             f"exceeds the push force {push:.4g} N (N s/mm for N s/m?)"))
    elif viscous_force > 0.2 * push:
        found.append(Finding("warning", "friction.viscous_n_s_per_m",
                             f"{viscous_force:.4g} N at {fast:.3g} m/s is above 20 % of the "
                             f"push force"))
    leak = ds.si("cylinder.internal_leakage_ml_min_per_bar") * ds.si(
        "hydraulics.supply_pressure_bar")
    nominal = ds.si("valve.nominal_flow_l_min")
    if leak >= nominal:
        found.append(Finding("error", "cylinder.internal_leakage_ml_min_per_bar",
                             f"leakage at supply pressure {leak * 6e4:.4g} l/min is not below "
                             f"the valve's nominal flow {nominal * 6e4:.4g} l/min"))
    elif leak > 0.1 * nominal:
        found.append(Finding("warning", "cylinder.internal_leakage_ml_min_per_bar",
                             f"leakage at supply pressure {leak * 6e4:.4g} l/min is above 10 % "
                             f"of the nominal flow"))
    return found


def _typical(ds: Datasheet) -> list[Finding]:
    found = []
    modulus = ds["hydraulics.bulk_modulus_bar"]
    if modulus < 3000.0:
        found.append(Finding("warning", "hydraulics.bulk_modulus_bar",
                             f"{modulus:g} bar is below 3000 bar: much entrained air, or a value "
                             f"in MPa? ({modulus:g} MPa = {modulus * 10:g} bar)"))
    elif modulus > 20000.0:
        found.append(Finding("warning", "hydraulics.bulk_modulus_bar",
                             f"{modulus:g} bar is stiffer than mineral oil (14000-18000 bar)"))
    if ds["sensors.pressure_range_bar"] > 10.0 * ds["hydraulics.supply_pressure_bar"]:
        found.append(Finding("warning", "sensors.pressure_range_bar",
                             "more than 10 x the supply: most of the ADC range is never used"))
    if ds["sensors.noise_rms_mv"] > 0.01 * ds["sensors.full_scale_v"] * 1e3:
        found.append(Finding("warning", "sensors.noise_rms_mv",
                             "above 1 % of the full-scale voltage"))
    return found


def check_datasheet(ds: Datasheet) -> list[Finding]:
    """Every finding of ``ds`` (the key checks' warnings first); errors and warnings."""
    found = list(ds.findings) + _relations(ds)
    if any(f.level == "error" for f in found):
        return found            # the derived numbers need these relations
    found += _volumes(ds) + _typical(ds)
    try:
        params = params_from_datasheet(ds)
    except ParameterError as exc:       # a rule of the design's own reader
        return found + [Finding("error", "datasheet", str(exc))]
    return found + _derived(ds, machine_numbers(params))


def require_plausible(ds: Datasheet) -> list[Finding]:
    """The warnings of ``ds``; raises :class:`DatasheetError` if any finding is an error."""
    found = check_datasheet(ds)
    if any(f.level == "error" for f in found):
        raise DatasheetError(ds.source, found)
    return found
