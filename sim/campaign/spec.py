"""A campaign file: what varies, which controllers, what counts as success.

The minimal campaign file works as written::

    experiment = "sine-squared"     # an experiment of the machine (or the paper's)
    runs = 40                       # Monte Carlo samples
    seed = 1
    [vary]                          # uniform ranges [low, high]
    mass_factor = [0.8, 1.3]
    friction_factor = [0.5, 2.0]
    [success]                       # upper bounds per run
    rms_error_m = 0.003
    saturation_fraction = 0.10

Extensions (all optional):

* ``variants = ["proposed", "paper", ...]`` (default ``["proposed"]``): every
  sample runs in every variant (paired: the same plant, the same noise).
  ``"proposed@float"`` runs the variant with the float build of the C
  (a single-precision PLC against the double plant); plain names are double.
* ``[grid]``: ``name = [v1, v2, ...]``, every combination crossed with the
  samples (a grid campaign: ``runs = 1`` and a ``[grid]`` only).
* ``[fixed]``: ``name = value`` applied to every run.
* ``batch = 20``: runs per task and per Parquet part (the unit of resuming).
* ``[success]``: ``end_stop_contact = false`` and ``finite = true`` are
  required values; numbers are upper bounds of the metric of that name.

Parameter names are :data:`PARAMETERS`. Every problem is one
:class:`CampaignError` line naming the file and key.
"""
from __future__ import annotations

import hashlib
import itertools
import json
import tomllib
from dataclasses import dataclass
from pathlib import Path

#: name -> (what it changes, unit, help). "truth": a TruthParams field or factor;
#: "design": a field of the truth's plant values; "input": the loop's inputs;
#: "gain": the controller's gain vector; "mode": a mode flag of the controller.
PARAMETERS: dict[str, tuple[str, str, str]] = {
    "mass_factor": ("truth", "-", "moving mass, truth / design"),
    "friction_factor": ("truth", "-", "Coulomb, static and viscous friction, truth / design"),
    "bulk_modulus_factor": ("truth", "-", "oil bulk modulus, truth / design"),
    "supply_pressure_factor": ("truth", "-", "supply pressure, truth / design"),
    "valve_bandwidth_hz": ("truth", "Hz", "spool natural frequency"),
    "valve_frequency_factor": ("truth", "-", "spool natural frequency, truth / data sheet"),
    "valve_damping_factor": ("truth", "-", "spool damping ratio, truth / data sheet"),
    "sensor_noise_factor": ("truth", "-", "transducer noise, truth / design"),
    "static_to_coulomb_ratio": ("truth", "-", "Stribeck: F_s / F_c0"),
    "stribeck_velocity": ("truth", "m/s", "Stribeck velocity v_s"),
    "load_time_constant_s": ("truth", "s", "load cylinder's force-loop time constant T_L "
                             "(0: ideal source); each value builds its own C loop once"),
    "leakage_factor": ("design", "-", "internal leakage, truth / design"),
    "dead_volume_factor": ("design", "-", "both dead volumes, truth / design"),
    "load_amplitude_factor": ("input", "-", "the experiment's load force, scaled"),
    "position_offset_m": ("input", "m", "position transducer offset"),
    "pressure_offset_bar": ("input", "bar", "offset of both pressure transducers"),
    "position_noise_factor": ("input", "-", "position transducer noise only, times the truth's "
                              "(on top of sensor_noise_factor)"),
    "sample_jitter_fraction": ("input", "-", "sample lengths tau (1 + j U(-1, 1))"),
    "k0_factor": ("gain", "-", "force gain k_0, times the design's"),
    "kp_factor": ("gain", "-", "position gain k_p, times the design's"),
    "kv_factor": ("gain", "-", "velocity gain k_v, times the design's"),
    "observer_L_factor": ("gain", "-", "HOSM observer's L, times the design's"),
    "friction_compensation": ("mode", "0/1", "the law compensates friction (1) or not (0)"),
    "sample_time_s": ("structure", "s", "sample time tau of controller and plant: each value "
                      "generates and builds its controller C once ([grid] or [fixed] only)"),
}
#: Parameters that change what is compiled: a list of values, never a [vary] range.
STRUCTURE_PARAMETERS = tuple(n for n, (kind, _, _) in PARAMETERS.items() if kind == "structure")
#: Metrics a [success] bound may name: upper bounds.
BOUNDED_METRICS = ("rms_error_m", "max_error_m", "saturation_fraction", "u_saturated_fraction",
                   "velocity_est_rms_m_s", "force_est_rms_N")
#: Metrics a [success] entry requires a value of.
FLAG_METRICS = {"end_stop_contact": False, "finite": True}
DEFAULT_BATCH = 20
TOP_KEYS = {"experiment", "runs", "seed", "variants", "batch", "vary", "grid", "fixed",
            "success", "title"}


#: Precisions a variant name may carry after ``@`` (``"proposed@float"``).
PRECISIONS = ("double", "float")


def split_variant(name: str) -> tuple[str, str]:
    """``("proposed", "float")`` of ``"proposed@float"``; a plain name is double."""
    variant, _, precision = name.partition("@")
    return variant, precision or "double"


class CampaignError(ValueError):
    """A campaign file that cannot be run (the message is one line naming file and key)."""


@dataclass(frozen=True)
class CampaignSpec:
    """A parsed campaign file.

    Attributes
    ----------
    experiment : str
    runs : int
        Monte Carlo samples (each crossed with the grid and the variants).
    seed : int
        Root of every run's random numbers (numpy SeedSequence).
    variants : tuple of str
    vary : dict name -> (low, high)
    grid : dict name -> tuple of values
    fixed : dict name -> value
    success : dict name -> bound (float) or required value (bool)
    batch : int
    source : str
    """

    experiment: str
    runs: int
    seed: int
    variants: tuple[str, ...]
    vary: dict
    grid: dict
    fixed: dict
    success: dict
    batch: int = DEFAULT_BATCH
    source: str = "<memory>"
    title: str = ""

    @property
    def grid_points(self) -> list[dict]:
        """Every combination of the grid's values (one empty point without a grid)."""
        names = list(self.grid)
        return [dict(zip(names, values, strict=True))
                for values in itertools.product(*(self.grid[n] for n in names))]

    @property
    def total_runs(self) -> int:
        return self.runs * len(self.grid_points) * len(self.variants)

    @property
    def batches(self) -> int:
        return -(-self.total_runs // self.batch)

    @property
    def parameter_names(self) -> list[str]:
        """Every parameter column of the results, in file order."""
        return [*self.vary, *[n for n in self.grid if n not in self.vary],
                *[n for n in self.fixed if n not in self.vary and n not in self.grid]]

    def canonical(self) -> dict:
        """What defines the results (not the title or the file's path)."""
        return {"experiment": self.experiment, "runs": self.runs, "seed": self.seed,
                "variants": list(self.variants), "batch": self.batch,
                "vary": {k: list(v) for k, v in self.vary.items()},
                "grid": {k: list(v) for k, v in self.grid.items()}, "fixed": dict(self.fixed),
                "success": dict(self.success)}

    def digest(self, machine: str) -> str:
        """sha256 of :meth:`canonical` and the machine: a results folder belongs to one."""
        text = json.dumps({**self.canonical(), "machine": machine}, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()


def _where(source: str, key: str) -> str:
    return f"{source}: {key}"


def _number(source: str, key: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise CampaignError(f"{_where(source, key)}: must be a number, got {value!r}")
    return float(value)


def _check_parameter(source: str, section: str, name: str) -> None:
    if name not in PARAMETERS:
        raise CampaignError(f"{_where(source, f'{section}.{name}')}: unknown parameter; choose "
                            f"one of {', '.join(PARAMETERS)}")


def parse_campaign(data: dict, source: str = "<memory>") -> CampaignSpec:
    """A :class:`CampaignSpec` from the TOML table ``data`` (checked, one-line errors)."""
    from design.controller import VARIANT_MODES

    unknown = sorted(set(data) - TOP_KEYS)
    if unknown:
        raise CampaignError(f"{_where(source, unknown[0])}: unknown key; the file may have "
                            f"{', '.join(sorted(TOP_KEYS))}")
    experiment = data.get("experiment")
    if not isinstance(experiment, str) or not experiment:
        raise CampaignError(f"{_where(source, 'experiment')}: an experiment name is required")
    runs = data.get("runs", 1)
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise CampaignError(f"{_where(source, 'runs')}: must be an integer >= 1, got {runs!r}")
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise CampaignError(f"{_where(source, 'seed')}: must be an integer >= 0, got {seed!r}")
    batch = data.get("batch", DEFAULT_BATCH)
    if isinstance(batch, bool) or not isinstance(batch, int) or batch < 1:
        raise CampaignError(f"{_where(source, 'batch')}: must be an integer >= 1")
    variants = data.get("variants", ["proposed"])
    if (not isinstance(variants, list) or not variants
            or not all(isinstance(v, str) for v in variants)):
        raise CampaignError(f"{_where(source, 'variants')}: must be a list of variant names")
    for name in variants:
        variant, precision = split_variant(name)
        if variant not in VARIANT_MODES:
            raise CampaignError(f"{_where(source, 'variants')}: unknown variant {variant!r}; "
                                f"choose from {', '.join(VARIANT_MODES)}")
        if precision not in PRECISIONS:
            raise CampaignError(f"{_where(source, 'variants')}: unknown precision "
                                f"{precision!r} in {name!r}; choose from {', '.join(PRECISIONS)}")
    if len(set(variants)) != len(variants):
        raise CampaignError(f"{_where(source, 'variants')}: a variant is listed twice")
    tables = {}
    for section in ("vary", "grid", "fixed", "success"):
        table = data.get(section, {})
        if not isinstance(table, dict):
            raise CampaignError(f"{_where(source, section)}: must be a table [{section}]")
        tables[section] = table
    vary = {}
    for name, value in tables["vary"].items():
        _check_parameter(source, "vary", name)
        if name in STRUCTURE_PARAMETERS:
            raise CampaignError(f"{_where(source, f'vary.{name}')}: each value is its own C "
                                f"build; list the values in [grid] instead of a range")
        if not isinstance(value, list) or len(value) != 2:
            raise CampaignError(f"{_where(source, f'vary.{name}')}: must be [low, high]")
        low, high = (_number(source, f"vary.{name}", v) for v in value)
        if not low <= high:
            raise CampaignError(f"{_where(source, f'vary.{name}')}: low {low} above high {high}")
        vary[name] = (low, high)
    grid = {}
    for name, value in tables["grid"].items():
        _check_parameter(source, "grid", name)
        if name in vary:
            raise CampaignError(f"{_where(source, f'grid.{name}')}: also in [vary]")
        if not isinstance(value, list) or not value:
            raise CampaignError(f"{_where(source, f'grid.{name}')}: must be a list of values")
        grid[name] = tuple(_number(source, f"grid.{name}", v) for v in value)
    fixed = {}
    for name, value in tables["fixed"].items():
        _check_parameter(source, "fixed", name)
        if name in vary or name in grid:
            raise CampaignError(f"{_where(source, f'fixed.{name}')}: also varied")
        fixed[name] = _number(source, f"fixed.{name}", value)
    success: dict = {}
    for name, value in tables["success"].items():
        key = f"success.{name}"
        if name in FLAG_METRICS:
            if not isinstance(value, bool):
                raise CampaignError(f"{_where(source, key)}: must be true or false")
            if value != FLAG_METRICS[name]:
                raise CampaignError(f"{_where(source, key)}: a success requires "
                                    f"{str(FLAG_METRICS[name]).lower()}")
            success[name] = value
        elif name in BOUNDED_METRICS:
            success[name] = _number(source, key, value)
        else:
            raise CampaignError(f"{_where(source, key)}: unknown metric; choose one of "
                                f"{', '.join([*BOUNDED_METRICS, *FLAG_METRICS])}")
    title = data.get("title", "")
    if not isinstance(title, str):
        raise CampaignError(f"{_where(source, 'title')}: must be a string")
    return CampaignSpec(experiment=experiment, runs=runs, seed=seed, variants=tuple(variants),
                        vary=vary, grid=grid, fixed=fixed, success=success, batch=batch,
                        source=source, title=title)


def load_campaign(path: str | Path) -> CampaignSpec:
    """Read and check the campaign file at ``path``."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise CampaignError(f"{path}: no such campaign file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise CampaignError(f"{path}: cannot be read ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise CampaignError(f"{path}: not TOML ({exc})") from None
    return parse_campaign(data, str(path))
