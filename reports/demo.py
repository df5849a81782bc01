"""``hydrosmc demo`` (``make demo``): codegen, build, every experiment, out/report.md.

Steps, each logged as ``[k/n]``:

1. code generation into ``generated_c/double`` (codegen.project.generate_project,
   what ``make codegen`` runs);
2. build: the generated controller library and the C closed loop;
3. friction identification (phase 1);
4. sine-squared move under a sinusoidal load, the paper's three variants
   with the default law and with the paper's law and gains (the reference),
   with the identified friction (phase 2);
5. sinusoidal reference under an almost constant load, likewise;
6. ``out/report.md`` with the figures and one comparison table per experiment.

With a machine folder (``hydrosmc demo --machine DIR``) the same steps run on
the machine: its ``params.toml`` generated into ``DIR/generated_c/double``,
its truth plant, every experiment of its ``experiments.toml`` (the friction
identification first if the file has one), the report in ``DIR/out/report.md``.

Everything is written into a staging folder first and moved into ``out/``
only when every step succeeded: a failed step stops the run with a clear
message and leaves the previous report (if any) untouched, never a
half-written one.

The move replaces ``out/<experiment>/`` and ``out/report.md``, so before
anything runs :func:`check_replaceable` makes sure they are the demo's own
(folders holding only ``metrics.json`` and ``*.png`` files, a report that
starts with the demo's title): a user's folder or file of the same name is
refused, never deleted.
"""
from __future__ import annotations

import logging
import math
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

from codegen.manifest import CASADI_VERSION
from design.controller import PAPER_LAW, variant_law
from design.machine import MachineFolder
from sim.experiment_file import PAPER_EXPERIMENTS, identification_of, load_experiments
from sim.experiments import (
    VARIANTS,
    gains_record,
    make_setup,
    run_friction_id,
    run_load_experiment,
)

from .experiment_report import comparison_table, friction_table, save_experiment

LOG = logging.getLogger(__name__)
DEFAULT_OUT = Path("out")
REPORT_NAME = "report.md"


class DemoError(RuntimeError):
    """A demo step failed; the message names the step."""


@dataclass
class DemoResult:
    """What a demo run produced."""

    report: Path                 #: out/report.md
    setup: object                #: sim.experiments.Setup (C controller)
    identification: object       #: FrictionIdResult of phase 1
    results: dict                #: experiment name -> LoadExperimentResult


def _codegen(c_dir: Path | None, params_path: Path | None = None) -> Path:
    from codegen.project import generate_project
    return generate_project("double", c_dir, params_path)


def _experiment_section(result, folder_name: str) -> list[str]:
    spec = result.spec
    origin = {"identified": "identified in phase 1", "nominal": "the parameter file's",
              "none": "none"}.get(spec.friction, spec.friction)
    lines = [f"## {spec.title}", ""]
    lines.append(f"Load peak {result.load_peak:.0f} N; friction compensation "
                 f"nu = {result.friction[0]:.2f} N s/m, F_c0 = {result.friction[1]:.2f} N "
                 f"({origin}). Metrics from t = {spec.evaluation_start:g} s.")
    lines += ["", f"![{spec.name}]({folder_name}/{spec.name}.png)", ""]
    if any(variant_law(v) == PAPER_LAW for v in result.logs):
        lines += [f"![{spec.name}, paper's law]({folder_name}/{spec.name}_paper.png)", ""]
    lines += [comparison_table(result), ""]
    return lines


#: Every report the demo writes starts with this (the paper's bench, or a machine).
REPORT_TITLE_PREFIX = "# hydrosmc: "
REPORT_TITLE = REPORT_TITLE_PREFIX + "the paper's experiments on the truth plant"


def check_replaceable(out: Path, names) -> None:
    """Raise :class:`DemoError` unless everything the demo replaces in ``out`` is its own.

    ``out/<name>/`` for each experiment folder ``names`` may hold only what
    :func:`reports.experiment_report.save_experiment` writes (``metrics.json``,
    ``*.png``); ``out/report.md`` must start with the demo's title line.
    """
    out = Path(out)
    for name in names:
        target = out / name
        if not (target.exists() or target.is_symlink()):
            continue
        if target.is_symlink() or not target.is_dir():
            raise DemoError(f"{target} is not a folder the demo wrote; refusing to replace it")
        foreign = sorted(p.name for p in target.iterdir()
                         if p.is_symlink() or not p.is_file()
                         or not (p.name == "metrics.json" or p.suffix == ".png"))
        if foreign:
            raise DemoError(f"{target} holds {', '.join(foreign[:3])}, which the demo did not "
                            f"write; refusing to replace the folder (move it or choose --out)")
    report = out / REPORT_NAME
    if report.exists() or report.is_symlink():
        try:
            with open(report, encoding="utf-8") as stream:
                first = stream.readline().rstrip("\n")
        except (OSError, UnicodeDecodeError):
            first = None
        if (report.is_symlink() or not report.is_file() or first is None
                or not first.startswith(REPORT_TITLE_PREFIX)):
            raise DemoError(f"{report} is not a report the demo wrote; refusing to replace it")


def _machine_lines(setup) -> list[str]:
    """What the report of a machine says first: which machine, files, C and gains."""
    gains = gains_record(setup.gains)
    return [f"Machine `{setup.machine}` (`{setup.machine_folder.root}`): parameters "
            f"`{setup.params_path}`, C `{setup.c_dir}`. Designed gains (default law, "
            f"`hydrosmc design`, `design.md`): k_0 = {gains['k0']:.4g} 1/s, "
            f"k_p = {gains['kp']:.4g} N/m, k_v = {gains['kv']:.4g} N s/m, "
            f"L = {gains['L']:.4g} m/s^4.", ""]


def render_report(identification, results: dict, setup) -> str:
    """The Markdown text of out/report.md (a machine's: DIR/out/report.md)."""
    truth = setup.truth
    machine = setup.machine_folder is not None
    title = (f"{REPORT_TITLE_PREFIX}machine {setup.machine} on the truth plant" if machine
             else REPORT_TITLE)
    command = (f"`hydrosmc demo --machine {setup.machine_folder.root}`" if machine
               else "`make demo` (`hydrosmc demo`)")
    c_folder = setup.c_dir if machine else "generated_c/double"
    lines = [title, "",
             f"Generated by {command}: generated C controller in the loop "
             f"(`{c_folder}`), casadi {CASADI_VERSION}. Truth plant "
             f"`{Path(truth.source).name}`: spool lag "
             f"{truth.valve_natural_frequency / (2 * math.pi):.0f} Hz / "
             f"zeta {truth.valve_damping_ratio}, Stribeck friction, cavitation and relief, "
             f"end stops, {truth.adc_bits}-bit ADC with noise, "
             f"RK4 at {truth.substep * 1e6:.0f} us.", "",
             "Variants: `proposed`, `no-compensation` and `linear-filter` run the default "
             "controller (the valve-aware law, `design/valve_aware.py`, gains derived by "
             "`design/gain_rules.py`); `paper`, `paper-no-compensation` and "
             "`paper-linear-filter` the paper's law with its printed gains, the reference "
             "that reproduces the paper (docs/cascade.md says why they differ).", ""]
    if machine:
        lines += _machine_lines(setup)
    if identification is not None:
        folder = identification.spec.name
        lines += [f"## {identification.spec.title}" if machine
                  else "## Friction identification (Figs. 3 and 4)", "",
                  friction_table(identification), "",
                  f"![parameter convergence]({folder}/parameter_convergence.png)", "",
                  f"![friction curve]({folder}/friction_curve.png)", ""]
    for name, result in results.items():
        lines += _experiment_section(result, name)
    lines += ["Columns: RMS and max of x_p - x_d; load stiffness = load force over the "
              "position deviation (least-squares fit; positive = the piston yields to the "
              "load, negative = the compensation pushes it slightly against the load, a "
              "magnitude far above k_p = the load barely moves it); velocity and force "
              "estimate errors "
              "against the truth plant; last column: RMS error over the proposed variant's.", ""]
    return "\n".join(lines)


def _publish(staging: Path, out: Path, names: list[str]) -> None:
    """Move the staged folders into ``out``, the report last (os.replace is atomic)."""
    out.mkdir(parents=True, exist_ok=True)
    for name in names:
        target = out / name
        if target.exists():
            shutil.rmtree(target)
        os.replace(staging / name, target)
    os.replace(staging / REPORT_NAME, out / REPORT_NAME)


def _friction_for(spec, identification, setup) -> tuple:
    if spec.friction == "identified" and identification is not None:
        return identification.identified
    if spec.friction == "none":
        return (0.0, 0.0)
    return (setup.params.friction_viscous, setup.params.friction_coulomb)


def run_demo(out: Path | None = None, skip_codegen: bool = False,
             c_dir: Path | None = None, machine: str | Path | MachineFolder | None = None,
             experiments: str | Path | None = None) -> DemoResult:
    """Run every step. Raises :class:`DemoError` naming the failed step.

    ``c_dir`` is where the C controller is generated and built from
    (default ``generated_c/double``, a machine's ``DIR/generated_c/double``;
    tests use a temporary folder). ``machine``: a machine folder (its
    parameters, truth plant, experiments; the report goes to ``DIR/out``).
    ``experiments``: another experiments file (default the machine's, else
    the paper's).
    """
    folder = MachineFolder.open(machine) if isinstance(machine, (str, Path)) else machine
    if out is None:
        out = folder.out if folder is not None else DEFAULT_OUT
    if c_dir is None and folder is not None:
        c_dir = folder.generated_c("double")
    try:
        specs = load_experiments(experiments if experiments is not None else
                                 folder.experiments if folder is not None else PAPER_EXPERIMENTS)
    except Exception as exc:
        raise DemoError(f"experiments file refused: {exc}") from exc
    phase = identification_of(specs)
    loads = [spec for spec in specs.values() if spec.kind == "load"]
    steps = 3 + (phase is not None) + len(loads)
    out = Path(out)
    published = [*([phase.name] if phase else []), *(spec.name for spec in loads)]
    check_replaceable(out, published)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise DemoError(f"{out}: cannot create the output folder ({exc.strerror})") from exc
    staging = Path(tempfile.mkdtemp(prefix=".demo-", dir=out))
    try:
        if skip_codegen:
            LOG.info("[1/%d] codegen skipped (--skip-codegen)", steps)
        else:
            LOG.info("[1/%d] codegen: %s", steps, c_dir or "generated_c/double")
            try:
                _codegen(c_dir, folder.params if folder is not None else None)
            except Exception as exc:
                raise DemoError(f"step 1 (codegen) failed: {exc}") from exc
        LOG.info("[2/%d] build: generated controller library and C closed loop", steps)
        try:
            setup = make_setup("c", c_source="double" if c_dir is None else c_dir,
                               machine=folder)
            setup.c_plant_functions()          # compiles the C loop once
        except Exception as exc:
            raise DemoError(f"step 2 (build) failed: {exc}") from exc
        identification, first = None, 3
        if phase is not None:
            LOG.info("[3/%d] friction identification (phase 1)", steps)
            try:
                identification = run_friction_id(setup, spec=phase)
                save_experiment(identification, staging / phase.name, setup)
            except Exception as exc:
                raise DemoError(f"step 3 ({phase.name}) failed: {exc}") from exc
            LOG.info("identified nu = %.2f N s/m, F_c0 = %.2f N", *identification.identified)
            first = 4
        results = {}
        for index, spec in enumerate(loads, start=first):
            LOG.info("[%d/%d] %s, %d variants", index, steps, spec.name, len(VARIANTS))
            try:
                results[spec.name] = run_load_experiment(
                    setup, spec, friction=_friction_for(spec, identification, setup))
                save_experiment(results[spec.name], staging / spec.name, setup)
            except Exception as exc:
                raise DemoError(f"step {index} ({spec.name}) failed: {exc}") from exc
        LOG.info("[%d/%d] report", steps, steps)
        try:
            (staging / REPORT_NAME).write_text(render_report(identification, results, setup),
                                               encoding="utf-8")
            check_replaceable(out, published)      # again: the run took minutes
            _publish(staging, out, [*([phase.name] if phase else []), *results])
        except Exception as exc:
            raise DemoError(f"step {steps} (report) failed: {exc}") from exc
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return DemoResult(report=out / REPORT_NAME, setup=setup, identification=identification,
                      results=results)
