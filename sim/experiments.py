"""The experiments on the truth plant: friction identification (Figs. 3-4) and load
experiments, each load experiment in the paper's three controller variants, with
the default law and with the paper's law and gains.

The experiments are data (:mod:`sim.experiment_file`): the paper's three are
:data:`sim.experiment_file.PAPER_EXPERIMENTS` (:func:`experiment_spec`,
:func:`paper_experiments`), a machine folder has its own ``experiments.toml``.
Every plant and controller number comes from the parameter files; a run's
JSON also says which files and which C it used (:func:`run_context`).
"""
from __future__ import annotations

import functools
import logging
from dataclasses import dataclass, field

import numpy as np

from design.controller import (
    DEFAULT_LAW,
    PAPER_COMPARISONS,
    SUPER_TWISTING_VARIANTS,
    VARIANT_MODES,
    initial_state,
    law_gains,
    variant_law,
)
from design.derived import no_load_speed
from design.differentiator import levant_gains
from design.friction_id import IDENTIFICATION_VELOCITY_NOISE
from design.hosm_observer import OBSERVER_ORDER
from sim.plant import equilibrium_state

from .closed_loop import LoopInputs, LoopLog, sample_times
from .experiment_file import (
    PAPER_EXPERIMENTS,
    ExperimentSpec,
    check_fits,
    load_experiments,
)
from .friction_id import (
    FrictionIdentifier,
    identification_observer_gains,
    identifier_gains,
    offline_friction,
)
from .metrics import all_finite, run_metrics
from .setup import Setup, make_controller, make_setup

__all__ = ["EXPERIMENTS", "LOAD_EXPERIMENTS", "VARIANTS", "ExperimentSpec", "FrictionIdResult",
           "LoadExperimentResult", "Setup", "experiment_spec", "loop_inputs", "make_controller",
           "make_setup", "paper_experiments", "run_context", "run_friction_id",
           "run_load_experiment"]

LOG = logging.getLogger(__name__)

LOAD_EXPERIMENTS = ("sine-squared", "sinusoidal")
EXPERIMENTS = ("friction-id", *LOAD_EXPERIMENTS)
VARIANTS = PAPER_COMPARISONS
#: Levant's coefficient of mu_3 (mu_3 = c_3 L): recovers a run's L from its gains.
MU3_COEFFICIENT = float(levant_gains(OBSERVER_ORDER, 1.0)[3])


def experiment_spec(name: str, stroke: float | None = None) -> ExperimentSpec:
    """The paper's experiment ``name`` (:data:`sim.experiment_file.PAPER_EXPERIMENTS`).

    ``stroke`` [m], if given, must hold the experiment (``check_fits``).
    """
    specs = paper_experiments()
    if name not in specs:
        raise KeyError(f"unknown experiment {name!r}; choose one of {', '.join(specs)}")
    spec = specs[name]
    if stroke is not None:
        check_fits(spec, stroke)
    return spec


@functools.lru_cache(maxsize=1)
def _paper_specs() -> tuple:
    return tuple(load_experiments(PAPER_EXPERIMENTS).items())


def paper_experiments() -> dict[str, ExperimentSpec]:
    """The paper's three experiments, read once from the package's file."""
    return dict(_paper_specs())


def loop_inputs(setup: Setup, spec: ExperimentSpec, gains, modes, **options) -> LoopInputs:
    """Sampled references, load and initial states of ``spec`` for one run."""
    time = sample_times(spec.duration, setup.truth.sample_time)
    reference = np.column_stack(spec.reference(time))
    return LoopInputs(
        time=time, reference=reference, load_reference=spec.load(time),
        gains=np.asarray(gains, dtype=float), modes=np.asarray(modes, dtype=float),
        x0=np.asarray(equilibrium_state(setup.truth, spec.start_position)),
        controller_state0=np.asarray(initial_state(setup.params, spec.start_position)),
        **options)


def run_context(setup: Setup, spec: ExperimentSpec) -> dict:
    """What a run's JSON says about its machine, files and reference (SI).

    ``move_m`` is the reference's max minus min, ``reference_peak_speed_m_s``
    its largest |dx_d|, ``valve_limited_speed_m_s`` the no-load speed
    (:func:`design.derived.no_load_speed`) in the direction of that peak;
    ``c_sha256`` is the sha256 of the C folder's manifest (null for the
    symbolic controller).
    """
    time = sample_times(spec.duration, setup.truth.sample_time)
    x_d, dx_d, _ = (np.asarray(v, dtype=float) for v in spec.reference(time))
    peak = int(np.argmax(np.abs(dx_d)))
    direction = 1 if dx_d[peak] >= 0 else -1
    return {"machine": setup.machine, "params_sha256": setup.params_sha256,
            "c_sha256": setup.c_sha256, "move_m": float(np.max(x_d) - np.min(x_d)),
            "reference_peak_speed_m_s": float(abs(dx_d[peak])),
            "valve_limited_speed_m_s": no_load_speed(setup.params, direction)}


def gains_record(gains) -> dict:
    """``{"k0", "kp", "kv", "L"}`` of a gain vector (L from mu_3 of Levant's sequence)."""
    gains = np.asarray(gains, dtype=float)
    return {"k0": float(gains[0]), "kp": float(gains[1]), "kv": float(gains[2]),
            "L": float(gains[8]) / MU3_COEFFICIENT}


def resolve_spec(setup: Setup, experiment: str | ExperimentSpec, kind: str) -> ExperimentSpec:
    """``experiment`` as a spec (a name: the paper's), checked to be of ``kind`` and to fit."""
    spec = experiment_spec(experiment) if isinstance(experiment, str) else experiment
    if spec.kind != kind:
        raise KeyError(f"{spec.name!r} is a {spec.kind} experiment, not a {kind} experiment")
    check_fits(spec, setup.params.stroke, setup.truth.sample_time)
    return spec


@dataclass
class LoadExperimentResult:
    """Logs and metrics of one load experiment, per variant."""

    spec: ExperimentSpec
    friction: tuple            #: (nu [N s/m], F_c0 [N]) the controller compensated with
    logs: dict = field(default_factory=dict)      #: variant -> LoopLog
    metrics: dict = field(default_factory=dict)   #: variant -> dict
    context: dict = field(default_factory=dict)   #: :func:`run_context`

    @property
    def load_peak(self) -> float:
        return self.spec.load.peak

    def to_json(self) -> dict:
        """The object printed by ``hydrosmc sim NAME --json``."""
        return {"experiment": self.spec.name, "load_peak_N": self.load_peak,
                "friction_used": {"viscous_Ns_per_m": self.friction[0],
                                  "coulomb_N": self.friction[1]},
                **self.context, "runs": self.metrics}


def run_load_experiment(setup: Setup, name: str | ExperimentSpec, friction: tuple | None = None,
                        variants=VARIANTS, gains=None, **options) -> LoadExperimentResult:
    """Run load experiment ``name`` in each controller variant.

    Parameters
    ----------
    setup : Setup
    name : str or ExperimentSpec
        A paper experiment's name ("sine-squared", "sinusoidal") or a spec of
        an experiments file (kind "load").
    friction : (nu, F_c0), optional
        Friction compensation [N s/m, N]; default the parameter file's
        identified values (pass the result of :func:`run_friction_id` to do it
        as on the bench).
    variants : iterable of str
        Keys of design.controller.VARIANT_MODES; the ``paper`` ones run the
        paper's law with its gains (design.controller.paper_gains).
    gains : array (9,), optional
        Gains of the default-law variants; default ``setup.gains``. The
        friction entries are replaced by ``friction`` in every variant.
    options
        Passed to :class:`LoopInputs` (sensor_noise, quantize, ...).
    """
    spec = resolve_spec(setup, name, "load")
    if friction is None:
        friction = (setup.params.friction_viscous, setup.params.friction_coulomb)
    result = LoadExperimentResult(spec=spec, friction=(float(friction[0]), float(friction[1])),
                                  context=run_context(setup, spec))
    for variant in variants:
        law = variant_law(variant)
        LOG.info("%s: %s variant (%s, %s controller)", spec.name, variant, law,
                 setup.controller_kind)
        default_vector = law in (DEFAULT_LAW, *SUPER_TWISTING_VARIANTS.values())
        variant_gains = np.array(
            (setup.gains if gains is None else gains) if default_vector
            else law_gains(setup.params, law), dtype=float)
        variant_gains[3], variant_gains[4] = friction
        log = setup.run(loop_inputs(setup, spec, variant_gains, VARIANT_MODES[variant],
                                    **options), law=law)
        result.logs[variant] = log
        metrics = run_metrics(log, spec.evaluation_start, setup.params.stroke)
        metrics["finite"] = all_finite(log)
        metrics["gains"] = gains_record(variant_gains)
        result.metrics[variant] = metrics
    return result


def _relative(estimate: float, truth: float) -> float | None:
    return estimate / truth - 1.0 if truth != 0 else None


@dataclass
class FrictionIdResult:
    """Log, parameter history and final estimate of the identification run."""

    spec: ExperimentSpec
    log: LoopLog
    history: np.ndarray        #: (N, 2) identified (nu, F_c0) after each sample
    truth: tuple               #: the truth plant's (nu, F_c0)
    offline: dict              #: velocity and friction from (22b) with the analytic acceleration
    context: dict = field(default_factory=dict)   #: :func:`run_context`
    gains: dict = field(default_factory=dict)     #: :func:`gains_record` of the run

    @property
    def identified(self) -> tuple:
        """(nu [N s/m], F_c0 [N]) at the end of the run."""
        return float(self.history[-1, 0]), float(self.history[-1, 1])

    def to_json(self) -> dict:
        nu, f_c = self.identified
        window = self.log.time >= self.spec.evaluation_start
        return {"experiment": self.spec.name,
                "identified": {"viscous_Ns_per_m": nu, "coulomb_N": f_c},
                "truth": {"viscous_Ns_per_m": self.truth[0], "coulomb_N": self.truth[1]},
                "relative_error": {"viscous": _relative(nu, self.truth[0]),
                                   "coulomb": _relative(f_c, self.truth[1])},
                "tracking_rms_error_m": float(np.sqrt(np.mean(
                    self.log.tracking_error[window] ** 2))),
                "velocity_est_rms_m_s": float(np.sqrt(np.mean(
                    (self.log.v_hat - self.log.velocity)[window] ** 2))),
                "finite": all_finite(self.log) and bool(np.all(np.isfinite(self.history))),
                **self.context, "gains": self.gains}


def run_friction_id(setup: Setup, gains=None, spec: ExperimentSpec | None = None,
                    **options) -> FrictionIdResult:
    """Phase 1 on the unloaded plant: identify (nu, F_c0) on-line, Sect. 3.2.

    The loop runs in the proposed mode with certainty-equivalent friction
    compensation from the running estimates (starting at zero), the
    estimator fed by the observer's z_1; see :mod:`sim.friction_id`.
    Default gains: the controller's, with observer gains designed for the
    unloaded run (:func:`identification_observer_gains`).
    This loop runs in Python (the estimator changes the controller's gains
    every sample); with the C controller both the controller and the
    estimator are the generated C through ctypes. ``spec``: a friction-id
    experiment of an experiments file (default the paper's).
    """
    spec = resolve_spec(setup, "friction-id" if spec is None else spec, "friction-id")
    time = sample_times(spec.duration, setup.truth.sample_time)
    if gains is None:
        gains = np.array(setup.gains, dtype=float)
        gains[5:9] = identification_observer_gains(setup.params,
                                                   np.column_stack(spec.reference(time)))
    inputs = loop_inputs(setup, spec, gains, VARIANT_MODES["proposed"], **options)
    step = (setup.generated("friction_id_step") if setup.controller_kind == "c"
            else setup.design.friction_id_step)
    identifier = FrictionIdentifier(
        setup.params, identifier_gains(setup.params, inputs.reference,
                                       IDENTIFICATION_VELOCITY_NOISE), step)
    LOG.info("%s: %.0f s unloaded run (%s controller)", spec.name, spec.duration,
             setup.controller_kind)
    log = setup.run(inputs, adapter=identifier)
    plant = setup.truth.plant
    return FrictionIdResult(
        spec=spec, log=log, history=log.auxiliary.copy(), truth=(plant.friction_viscous,
                                                                 plant.friction_coulomb),
        offline=offline_friction(setup.params, log, spec.evaluation_start),
        context=run_context(setup, spec), gains=gains_record(gains))
