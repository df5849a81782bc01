"""One run of a campaign: its parameters from its seed, one closed loop in the generated C.

Run ``r`` of a campaign is sample ``s``, grid point ``g`` and variant ``v``
(``r = (s * grid points + g) * variants + v``). Sample ``s`` draws from its
own ``numpy.random.SeedSequence(seed, spawn_key=(s,))`` (what
``SeedSequence(seed).spawn`` gives as its child ``s``): first the [vary]
parameters in file order, then the sensor noise (N, 3), then the sample-time
jitter (N,). So a run's numbers depend on the file and on ``r`` only, not on
which process, machine or backend ran it, nor on the runs before it.

Each process keeps one :class:`Context` (the setup, the experiment, a
:class:`sim.c_loop.CLoop` per law, loaded once): the truth plant's values
are run-time inputs of the loop's C (:mod:`sim.plant.runtime`), so a run
with a new mass, friction or valve costs one loop call, not a build.
"""
from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from cbuild.binding import StaleCodeError
from design.controller import VARIANT_MODES, law_gains, variant_law
from design.hosm_observer import OBSERVER_ORDER

from ..c_loop import CLoop
from ..experiment_file import ExperimentSpec, load_experiments
from ..experiments import loop_inputs, resolve_spec
from ..metrics import all_finite, run_metrics
from ..plant import TruthParams, build_truth_plant
from ..setup import Setup, make_setup
from .sample_time import controller_for, setup_for_sample_time
from .spec import BOUNDED_METRICS, PARAMETERS, CampaignError, CampaignSpec, split_variant

LOG = logging.getLogger(__name__)

#: Metrics of a run kept in the results (sim.metrics.run_metrics), plus "finite".
METRIC_COLUMNS = (*BOUNDED_METRICS, "end_stop_contact", "finite")
BAR = 1e5

_CONTEXTS: dict = {}


@dataclass(frozen=True)
class Job:
    """What a worker needs to run any run of a campaign (picklable)."""

    spec: CampaignSpec
    machine: str | None = None       #: machine folder, None: the paper's bench


@dataclass
class Context:
    """A process's setup of a campaign: built once, then one loop call per run."""

    setup: Setup
    experiment: ExperimentSpec
    loops: dict = field(default_factory=dict)
    #: tau [s] -> the setup at that sample time (sim.campaign.sample_time), built once
    setups: dict = field(default_factory=dict)

    def setup_for(self, values: dict) -> Setup:
        """The setup of a run: the campaign's, or its copy at the run's ``sample_time_s``."""
        tau = values.get("sample_time_s")
        if tau is None or tau == self.setup.params.sample_time:
            return self.setup
        if tau not in self.setups:
            self.setups[tau] = setup_for_sample_time(self.setup, tau)
        return self.setups[tau]

    def loop(self, law: str, truth: TruthParams | None = None,
             precision: str = "double", setup: Setup | None = None) -> CLoop:
        """The C loop of ``law`` in ``precision`` for ``truth``'s structure (default the setup's).

        A load cylinder of another time constant is another structure, and the
        float build of the controller another library: each is built once per
        process (sim.c_loop.CLoop.check_structure). So is another sample time
        (``setup``, from :meth:`setup_for`; its float C is generated on first use).
        """
        setup = self.setup if setup is None else setup
        lag = setup.truth.load_time_constant if truth is None else truth.load_time_constant
        key = (law, lag, precision, setup.params.sample_time)
        if key not in self.loops:
            if lag == setup.truth.load_time_constant and precision == "double":
                self.loops[key] = setup._loop(law)
            else:
                plant = build_truth_plant(setup.truth.with_overrides(load_time_constant=lag))
                if setup is self.setup:
                    source = self.c_source(precision)
                elif precision == "double":
                    source = setup.c_source
                else:                       # the tau's parameter file, generated in float
                    if setup.params_path is None:
                        raise ValueError("a sample-time setup has a parameter file")
                    source = controller_for(setup.params_path, precision=precision)
                self.loops[key] = CLoop.build(plant, source, function=law)
        return self.loops[key]

    def c_source(self, precision: str):
        """The generated C of ``precision``: the setup's, or its float twin."""
        if precision == "double":
            return self.setup.c_source
        folder = self.setup.machine_folder
        return folder.generated_c(precision) if folder is not None else precision


def context(job: Job) -> Context:
    """This process's :class:`Context` of ``job`` (built on first use)."""
    key = (job.machine, job.spec.experiment)
    if key not in _CONTEXTS:
        setup = make_setup(machine=job.machine) if job.machine else make_setup()
        name = job.spec.experiment
        try:
            if setup.machine_folder is not None:
                specs = load_experiments(setup.machine_folder.experiments)
                experiment = resolve_spec(setup, specs[name] if name in specs else name, "load")
            else:
                experiment = resolve_spec(setup, name, "load")
        except KeyError as exc:
            raise CampaignError(f"{job.spec.source}: experiment: {exc.args[0]}") from None
        _CONTEXTS[key] = Context(setup, experiment)
    ctx = _CONTEXTS[key]
    taus = [*job.spec.grid.get("sample_time_s", ()), *(
        [job.spec.fixed["sample_time_s"]] if "sample_time_s" in job.spec.fixed else [])]
    for tau in [None, *taus]:          # every sample time's C before any run (and fork)
        values = {} if tau is None else {"sample_time_s": tau}
        try:
            tau_setup = ctx.setup_for(values)
        except ValueError as exc:      # ParameterError, InconsistentParameters
            raise CampaignError(f"{job.spec.source}: sample_time_s = {tau!r}: "
                                f"{' '.join(str(exc).split())}") from None
        for name in job.spec.variants:
            variant, precision = split_variant(name)
            try:
                ctx.loop(variant_law(variant), precision=precision, setup=tau_setup)
            except (StaleCodeError, ValueError) as exc:
                raise CampaignError(f"{job.spec.source}: variants: {name!r}: "
                                    f"{' '.join(str(exc).split())}") from None
    return ctx


def run_index(spec: CampaignSpec, run: int) -> tuple[int, int, int]:
    """(sample, grid point, variant) of run ``run``."""
    per_sample = len(spec.grid_points) * len(spec.variants)
    sample, rest = divmod(run, per_sample)
    grid, variant = divmod(rest, len(spec.variants))
    return sample, grid, variant


def sample_parameters(spec: CampaignSpec, sample: int, grid: int):
    """(parameters dict, the sample's generator after the draws) of ``sample`` at grid ``grid``."""
    rng = np.random.default_rng(np.random.SeedSequence(spec.seed, spawn_key=(sample,)))
    values = {name: float(rng.uniform(low, high)) for name, (low, high) in spec.vary.items()}
    values.update(spec.grid_points[grid])
    values.update(spec.fixed)
    return values, rng


def _truth(setup: Setup, values: dict):
    """The setup's truth with the run's truth and design parameters applied."""
    truth = setup.truth
    design = truth.design
    changes: dict = {}
    names = {"mass_factor": "moving_mass_factor", "friction_factor": "friction_factor",
             "bulk_modulus_factor": "bulk_modulus_factor",
             "supply_pressure_factor": "supply_pressure_factor",
             "valve_damping_factor": "valve_damping_factor",
             "sensor_noise_factor": "sensor_noise_factor",
             "static_to_coulomb_ratio": "static_to_coulomb_ratio",
             "stribeck_velocity": "stribeck_velocity",
             "load_time_constant_s": "load_time_constant"}
    for name, attribute in names.items():
        if name in values:
            changes[attribute] = values[name]
    frequency = values.get("valve_frequency_factor", truth.valve_frequency_factor)
    if "valve_bandwidth_hz" in values:
        frequency *= 2 * math.pi * values["valve_bandwidth_hz"] / design.valve_natural_frequency
    changes["valve_frequency_factor"] = frequency
    design_changes = {}
    if "leakage_factor" in values:
        design_changes["leakage_coefficient"] = design.leakage_coefficient * values[
            "leakage_factor"]
    if "dead_volume_factor" in values:
        design_changes["dead_volume_a"] = design.dead_volume_a * values["dead_volume_factor"]
        design_changes["dead_volume_b"] = design.dead_volume_b * values["dead_volume_factor"]
    if design_changes:
        changes["design"] = replace(design, **design_changes)
    return truth.with_overrides(**changes)


def _gains_and_modes(setup: Setup, variant: str, values: dict):
    variant = split_variant(variant)[0]
    law = variant_law(variant)
    gains = np.array(law_gains(setup.params, law), dtype=float)
    # friction compensation at the parameter file's identified values, as the bench runs
    gains[3], gains[4] = setup.params.friction_viscous, setup.params.friction_coulomb
    for index, name in enumerate(("k0_factor", "kp_factor", "kv_factor")):
        gains[index] *= values.get(name, 1.0)
    factor = values.get("observer_L_factor", 1.0)
    # Levant's gains are homogeneous: mu_i ~ L^((i+1)/(n+1)) (design.differentiator)
    for i in range(OBSERVER_ORDER + 1):
        gains[5 + i] *= factor ** ((i + 1) / (OBSERVER_ORDER + 1))
    modes = np.array(VARIANT_MODES[variant], dtype=float)
    if "friction_compensation" in values:
        modes[1] = 1.0 if values["friction_compensation"] >= 0.5 else 0.0
    return law, gains, modes


def run_one(job: Job, run: int) -> dict:
    """Run ``run`` of ``job``: a flat row (parameters, metrics, run_id, error, ...)."""
    spec = job.spec
    ctx = context(job)
    experiment = ctx.experiment
    sample, grid, variant_index = run_index(spec, run)
    variant = spec.variants[variant_index]
    values, rng = sample_parameters(spec, sample, grid)
    setup = ctx.setup_for(values)
    row: dict = {"run_id": run, "sample": sample, "grid_point": grid, "variant": variant,
                 **{name: values.get(name, math.nan) for name in spec.parameter_names}}
    started = time.perf_counter()
    error = ""
    metrics: dict = {}
    substeps = 0
    try:
        truth = _truth(setup, values)
        law, gains, modes = _gains_and_modes(setup, variant, values)
        loop = ctx.loop(law, truth, split_variant(variant)[1], setup)
        truth = loop.check_structure(truth)
        substeps = int(truth.substeps or 0)
        inputs = loop_inputs(setup, experiment, gains, modes)
        n = len(inputs.time)
        rms = np.array([truth.position_noise_volt, truth.pressure_noise_volt,
                        truth.pressure_noise_volt])
        rms[0] *= values.get("position_noise_factor", 1.0)
        noise = rng.standard_normal((n, 3)) * rms
        design = truth.design
        noise[:, 0] += values.get("position_offset_m", 0.0) * (
            design.full_scale_voltage / design.stroke)
        noise[:, 1:] += values.get("pressure_offset_bar", 0.0) * BAR * (
            design.full_scale_voltage / design.pressure_sensor_max)
        jitter = values.get("sample_jitter_fraction", 0.0)
        draws = rng.uniform(-1.0, 1.0, n)
        durations = truth.sample_time * (1.0 + jitter * draws) if jitter > 0 else None
        inputs = replace(inputs, truth=truth, noise=noise, durations=durations,
                         load_reference=inputs.load_reference
                         * values.get("load_amplitude_factor", 1.0))
        log = loop.run(inputs)
        metrics = run_metrics(log, experiment.evaluation_start, setup.params.stroke)
        metrics["finite"] = all_finite(log)
    except (ValueError, RuntimeError, ArithmeticError) as exc:
        error = " ".join(f"{type(exc).__name__}: {exc}".split())[:300]
    for name in METRIC_COLUMNS:
        value = metrics.get(name)
        if name in ("end_stop_contact", "finite"):
            row[name] = bool(value) if value is not None else name == "end_stop_contact"
        else:
            row[name] = float(value) if value is not None else math.nan
    row["substeps"] = substeps
    row["error"] = error
    row["run_seconds"] = time.perf_counter() - started
    return row


def run_batch(job: Job, batch: int) -> list[dict]:
    """The rows of batch ``batch`` (runs ``batch * spec.batch`` onwards)."""
    spec = job.spec
    first = batch * spec.batch
    return [run_one(job, run) for run in range(first, min(first + spec.batch, spec.total_runs))]


def warm(job: Job) -> str:
    """Build this process's context (a Dask worker's first task); its machine's name."""
    return context(job).setup.machine


def machine_key(machine: str | Path | None) -> str | None:
    """A machine folder as the absolute path workers open (None: the paper's bench)."""
    return str(Path(machine).resolve()) if machine is not None else None


def parameter_kind(name: str) -> str:
    return PARAMETERS[name][0]
