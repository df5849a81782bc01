"""Parameters of the simulator's truth plant: extras and mismatch factors.

``sim/plant/truth_plant.toml`` holds only what the design does not know
(spool travel limit, flow smoothing, cavitation, relief, end stops, Stribeck
friction, the load cylinder's lag, the shut-off valve's switching time, the
noise seed, the integration floor) and mismatch factors. Every Table 1, bench,
valve and sensor number comes from the design's parameter file through
:func:`design.load_params`; the validation reuses the
design's checks, so a wrong key fails with the same kind of
:class:`design.parameters.ParameterError` naming the file and the key.
"""
from __future__ import annotations

from dataclasses import dataclass, fields, replace
from pathlib import Path

from design import numeric_range
from design.numeric_range import representable_range
from design.parameters import (
    BAR,
    ParameterError,
    Params,
    check_value,
    load_params,
    read_toml,
    shown_value,
    validate_tables,
)
from design.parameters import schema_keys as design_schema_keys

DEFAULT_TRUTH_FILE = Path(__file__).with_name("truth_plant.toml")
#: Largest count accepted (2^53: every integer up to it is exact as a double,
#: and ``tau / substeps`` is computed in double). The plant's stiffness sets
#: the real bounds of the substeps (:func:`sim.plant.stiffness.check_substeps`).
MAX_COUNT = 2 ** 53
#: How the step integrates a sample (sim/plant/integration.py): classic RK4; a
#: 6th-order method outside the friction's stick band with RK4 inside it; or that
#: with fewer RK4 steps while the piston sticks (the stick mode's stability limit).
INTEGRATION_SCHEMES = ("rk4", "two-regime", "stick-slide")
#: The scheme every plant uses unless told otherwise (``with_overrides(scheme=...)``).
DEFAULT_SCHEME = "rk4"


@dataclass(frozen=True)
class TruthParams:
    """Truth-plant extras in SI units, plus the design parameters they extend.

    ``design`` is the design's :class:`Params`; :attr:`plant` is the same with
    the mismatch factors applied (the values the truth plant really has).
    """

    design: Params
    spool_travel_limit: float        #: largest normalized opening [-]
    flow_smoothing_pressure: float   #: dp_s of the signed root [Pa]
    air_release_pressure: float      #: p_r, free air below it [Pa]
    min_bulk_modulus_fraction: float  #: e_min [-]
    relief_cracking_offset: float    #: above truth supply [Pa]
    relief_flow_gain: float          #: [m^3/(s Pa)]
    stop_stiffness: float            #: [N/m]
    stop_damping: float              #: Hunt-Crossley [N s/m^2]
    static_to_coulomb_ratio: float   #: F_s / F_c0 [-]
    stribeck_velocity: float         #: [m/s]
    smoothing_velocity: float        #: v_eps, stick slope 1/v_eps [m/s]
    load_time_constant: float        #: T_L [s], 0 = ideal force source
    shutoff_switching_time: float    #: the shut-off valve's full stroke, open <-> closed [s]
    noise_seed: int                  #: numpy default_rng seed
    min_substeps: int                #: RK4 steps per sample at least: the accuracy floor
    computation_delay: bool          #: u applied one sample late
    bulk_modulus_factor: float       #: truth / design [-]
    moving_mass_factor: float        #: truth / design [-]
    friction_factor: float           #: truth / design [-]
    supply_pressure_factor: float    #: truth / design [-]
    valve_frequency_factor: float    #: truth / design spool natural frequency [-]
    valve_damping_factor: float      #: truth / design spool damping ratio [-]
    sensor_noise_factor: float       #: truth / design transducer noise [-]
    source: str = "<memory>"
    #: RK4 steps per sample. None (what the file gives) until the plant is built:
    #: :func:`sim.plant.stiffness.resolve_substeps` picks max(min_substeps, what the
    #: stiffest mode needs). A number set by :meth:`with_overrides` is used as it is
    #: (and refused by the plant builder if the stiffest mode needs more).
    substeps: int | None = None
    #: Integration scheme, one of :data:`INTEGRATION_SCHEMES` (sim/plant/integration.py).
    scheme: str = DEFAULT_SCHEME

    @property
    def plant(self) -> Params:
        """The design parameters with the truth's mismatch applied."""
        d = self.design
        return replace(
            d,
            bulk_modulus=d.bulk_modulus * self.bulk_modulus_factor,
            moving_mass=d.moving_mass * self.moving_mass_factor,
            friction_viscous=d.friction_viscous * self.friction_factor,
            friction_coulomb=d.friction_coulomb * self.friction_factor,
            supply_pressure=d.supply_pressure * self.supply_pressure_factor,
            valve_natural_frequency=d.valve_natural_frequency * self.valve_frequency_factor,
            valve_damping_ratio=d.valve_damping_ratio * self.valve_damping_factor,
            position_noise_volt=d.position_noise_volt * self.sensor_noise_factor,
            pressure_noise_volt=d.pressure_noise_volt * self.sensor_noise_factor,
            source=f"{d.source} (truth mismatch from {self.source})",
        )

    @property
    def valve_natural_frequency(self) -> float:
        """omega_n of the truth's spool [rad/s]: the design's data sheet times the factor."""
        return self.plant.valve_natural_frequency

    @property
    def valve_damping_ratio(self) -> float:
        """zeta of the truth's spool [-]: the design's value times the factor."""
        return self.plant.valve_damping_ratio

    @property
    def adc_bits(self) -> int:
        """Resolution of the analog inputs [bit] (the design's)."""
        return self.design.adc_bits

    @property
    def position_noise_volt(self) -> float:
        """RMS noise at the position transducer's output [V] (design x factor)."""
        return self.plant.position_noise_volt

    @property
    def pressure_noise_volt(self) -> float:
        """RMS noise at each pressure transducer's output [V] (design x factor)."""
        return self.plant.pressure_noise_volt

    @property
    def relief_cracking_pressure(self) -> float:
        """Pressure at which the port relief valves open [Pa]."""
        return self.plant.supply_pressure + self.relief_cracking_offset

    @property
    def sample_time(self) -> float:
        """Control period tau [s] (from the design file)."""
        return self.design.sample_time

    @property
    def substep(self) -> float:
        """Integration step h = tau / substeps [s] (of a plant's resolved ``truth``)."""
        if self.substeps is None:
            raise ValueError("substeps are chosen when the plant is built: use the "
                             "TruthPlant's truth (sim.plant.build_truth_plant)")
        return self.design.sample_time / self.substeps

    def with_overrides(self, **changes) -> "TruthParams":
        """A copy with attributes replaced (e.g. ``friction_factor=2``), validated again.

        A changed plant gets its substeps chosen again when it is built, unless
        ``substeps`` is among the changes.
        """
        if "substeps" not in changes:
            changes["substeps"] = None
        candidate = replace(self, **changes)
        _validate_consistency(candidate)
        return candidate


# (section, key) -> (attribute, scale to SI or None = no scaling, rule). Rules
# "positive" and "nonnegative" are the design's; "count" is an integer >= 1, "flag" a bool,
# "fraction" a number in (0, 1].
_SCHEMA = {
    ("valve", "spool_travel_limit"): ("spool_travel_limit", None, "positive"),
    ("valve", "flow_smoothing_pressure_bar"): ("flow_smoothing_pressure", BAR, "positive"),
    ("chambers", "air_release_pressure_bar"): ("air_release_pressure", BAR, "positive"),
    ("chambers", "min_bulk_modulus_fraction"): ("min_bulk_modulus_fraction", None, "fraction"),
    ("chambers", "relief_cracking_offset_bar"): ("relief_cracking_offset", BAR, "nonnegative"),
    ("chambers", "relief_flow_gain"): ("relief_flow_gain", None, "positive"),
    ("end_stops", "stiffness"): ("stop_stiffness", None, "positive"),
    ("end_stops", "damping"): ("stop_damping", None, "nonnegative"),
    ("friction", "static_to_coulomb_ratio"): ("static_to_coulomb_ratio", None, "nonnegative"),
    ("friction", "stribeck_velocity"): ("stribeck_velocity", None, "positive"),
    ("friction", "smoothing_velocity"): ("smoothing_velocity", None, "positive"),
    ("load", "force_loop_time_constant"): ("load_time_constant", None, "nonnegative"),
    ("shutoff", "switching_time"): ("shutoff_switching_time", None, "positive"),
    ("sensors", "noise_seed"): ("noise_seed", None, "seed"),
    ("integration", "min_substeps"): ("min_substeps", None, "count"),
    ("integration", "scheme"): ("scheme", None, "scheme"),
    ("loop", "computation_delay"): ("computation_delay", None, "flag"),
    ("mismatch", "bulk_modulus_factor"): ("bulk_modulus_factor", None, "positive"),
    ("mismatch", "moving_mass_factor"): ("moving_mass_factor", None, "positive"),
    ("mismatch", "friction_factor"): ("friction_factor", None, "nonnegative"),
    ("mismatch", "supply_pressure_factor"): ("supply_pressure_factor", None, "positive"),
    ("mismatch", "valve_frequency_factor"): ("valve_frequency_factor", None, "positive"),
    ("mismatch", "valve_damping_factor"): ("valve_damping_factor", None, "positive"),
    ("mismatch", "sensor_noise_factor"): ("sensor_noise_factor", None, "nonnegative"),
}


def schema_keys() -> dict[str, tuple[str, float | None]]:
    """TruthParams attribute -> (``section.key`` of the truth file, its scale to SI or None)."""
    return {attribute: (f"{section}.{key}", scale)
            for (section, key), (attribute, scale, _) in _SCHEMA.items()}


def _check_value(value, rule: str, where: str):
    """Validate one value; the numeric rules are the design's own checks."""
    if rule == "flag":
        if not isinstance(value, bool):
            raise ParameterError(f"{where}: expected true or false, got {shown_value(value)}")
        return value
    if rule == "scheme":
        if value not in INTEGRATION_SCHEMES:
            raise ParameterError(f"{where}: unknown integration scheme {shown_value(value)}; "
                                 f"choose one of {', '.join(INTEGRATION_SCHEMES)}")
        return value
    if rule in ("count", "seed"):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParameterError(f"{where}: expected an integer, got {shown_value(value)}")
        if value < (1 if rule == "count" else 0):
            raise ParameterError(f"{where}: out of range, got {shown_value(value)}")
        if rule == "count" and value > MAX_COUNT:
            raise ParameterError(f"{where}: {shown_value(value)} is beyond 2^53, the largest "
                                 f"count a double holds exactly")
        return value
    if rule == "fraction":
        number = check_value(value, "positive", where)
        if number > 1.0:
            raise ParameterError(f"{where}: must be at most 1, got {number!r}")
        return number
    return check_value(value, rule, where)


def _validate_consistency(truth: TruthParams) -> None:
    """Checks between keys: the travel limit, the load lag is resolvable, ...

    How many substeps the plant's stiffest mode needs depends on the plant's
    equations; :func:`sim.plant.model.build_truth_plant` chooses them
    (:func:`sim.plant.stiffness.resolve_substeps`) before it builds a plant.
    The load lag is checked against the longest step the file allows,
    ``tau / min_substeps`` (or the explicit one).
    """
    where = truth.source
    low, high = representable_range("double")
    for (section, key), (attribute, _, rule) in _SCHEMA.items():
        value = getattr(truth, attribute)
        if rule in ("count", "seed", "flag", "scheme"):
            continue
        if value != 0.0 and not low <= value <= high:
            raise ParameterError(
                f"{where}: {section}.{key} = {value!r} is outside [{low:.2g}, {high:.2g}], where "
                f"the simulation (double) keeps it and its products finite")
    problem = numeric_range.first_problem(
        {f.name: getattr(truth.plant, f.name) for f in fields(Params) if f.name != "source"},
        design_schema_keys(), "double")
    if problem is not None:
        raise ParameterError(f"{where}: with its [mismatch] factors applied, {problem}")
    if truth.scheme not in INTEGRATION_SCHEMES:
        raise ParameterError(f"{where}: unknown integration scheme {truth.scheme!r}; choose "
                             f"one of {', '.join(INTEGRATION_SCHEMES)}")
    if not 0.0 < truth.spool_travel_limit <= 1.5:
        raise ParameterError(f"{where}: valve.spool_travel_limit must be in (0, 1.5]")
    longest_step = truth.sample_time / (truth.min_substeps if truth.substeps is None
                                        else truth.substeps)
    if 0.0 < truth.load_time_constant < longest_step:
        raise ParameterError(
            f"{where}: load.force_loop_time_constant {truth.load_time_constant} s is shorter "
            f"than the integration step {longest_step} s; use 0 for an ideal source")


def truth_params_from_dict(data: dict, design: Params, source: str = "<memory>") -> TruthParams:
    """Validate a parsed truth-plant table and convert it to SI.

    Raises
    ------
    ParameterError
        On a missing, unknown, wrongly typed or out-of-range key.
    """
    values = validate_tables(data, _SCHEMA, source, _check_value)
    truth = TruthParams(design=design, **values, source=source)
    _validate_consistency(truth)
    return truth


def load_truth_params(path: str | Path | None = None,
                      design: Params | None = None) -> TruthParams:
    """Read and validate the truth-plant file.

    Parameters
    ----------
    path : str or Path, optional
        TOML file; default ``sim/plant/truth_plant.toml``.
    design : Params, optional
        Design parameters it extends; default :func:`design.load_params`.
    """
    path = Path(path) if path is not None else DEFAULT_TRUTH_FILE
    design = load_params() if design is None else design
    data = read_toml(path)
    return truth_params_from_dict(data, design, source=str(path))
