"""The controller project: every design function, the wrapper and the manifest.

``generate_project(precision)`` is what ``make codegen`` runs. It writes
``generated_c/<precision>/`` atomically:

* ``hydrosmc_<name>.c/.h`` for every ``casadi.Function`` of the design
  (controller step, observer, filter, friction model and identification,
  linearizing law, plant right-hand side and RK4 plant step, ...), the
  controller's initial state and the hydraulic force F_L(p_A, p_B);
* ``hydrosmc.h`` / ``hydrosmc.c``, the PLC-facing wrapper;
* ``FILES``, the files a PLC project compiles (the wrapper and the two
  units it calls), one per line;
* ``manifest.json``, with the recipe (precision, parameter file).

:func:`check_project` is the staleness check of such a folder: it renders the
project again in memory from the recorded recipe and compares every file,
manifest included, byte for byte. So the folder is stale exactly when
``make codegen`` would change it; an edit that changes no emitted byte (a
docstring, a comment, a refactoring) needs no codegen.
"""
from __future__ import annotations

import functools
import logging
from pathlib import Path

import casadi as ca

from design import build_design, load_params
from design.build import Design
from design.controller import GAIN_NAMES, default_gains, initial_state
from design.machine import machine_of_generated
from design.model import hydraulic_force
from design.parameters import DEFAULT_PARAMS_FILE, ParameterError, Params

from .emit import PRECISIONS, emit_sources
from .manifest import (
    MANIFEST_NAME,
    REPO_ROOT,
    build_manifest,
    check_manifest,
    function_record,
    read_manifest,
    relative_path,
    resolve_path,
    sha256_file,
)
from .safety import check_codegen_inputs, check_emitted_constants
from .wrapper import render_header, render_source
from .writer import check_output_folder, write_tree_atomically

LOG = logging.getLogger(__name__)

PREFIX = "hydrosmc_"
GENERATED_ROOT = REPO_ROOT / "generated_c"


#: The file in each generated folder that lists what a PLC project compiles.
FILE_LIST = "FILES"


def plc_files(step: ca.Function, initial_state: ca.Function, prefix: str) -> tuple[str, ...]:
    """The files a PLC project copies: the wrapper and the two units it calls.

    Written into ``generated_c/<precision>/FILES`` (:data:`FILE_LIST`), one
    name per line, so a build script can copy exactly these.
    """
    names = ["hydrosmc.h", "hydrosmc.c"]
    for function in (step, initial_state):
        names += [f"{prefix}{function.name()}.h", f"{prefix}{function.name()}.c"]
    return tuple(names)


def render_file_list(step: ca.Function, initial_state: ca.Function, prefix: str) -> str:
    """Text of :data:`FILE_LIST`."""
    return "".join(f"{name}\n" for name in plc_files(step, initial_state, prefix))


def default_out_dir(precision: str) -> Path:
    """``generated_c/double`` or ``generated_c/float`` (both committed)."""
    return GENERATED_ROOT / precision


def initial_state_function(params) -> ca.Function:
    """``controller_initial_state(x_p0) -> state``, traced from ``design.controller.initial_state``.

    Generated rather than typed into the wrapper so that the C start-up
    state cannot drift from the design's.
    """
    x_p0 = ca.SX.sym("x_p0")
    state = ca.vertcat(*[ca.SX(value) for value in initial_state(params, x_p0)])
    return ca.Function("controller_initial_state", [x_p0], [state], ["x_p0"], ["state"])


def hydraulic_force_function(params) -> ca.Function:
    """``hydraulic_force(p_A, p_B) -> F_L``: A_k (p_A - alpha p_B) [N], Eq. (9).

    Traced from ``design.model.hydraulic_force``; the friction identification
    needs F_L from the measured pressures, and a PLC should not retype it.
    """
    p_a, p_b = ca.SX.sym("p_A"), ca.SX.sym("p_B")
    force = hydraulic_force(params, ca.vertcat(0, 0, p_a, p_b))
    return ca.Function("hydraulic_force", [p_a, p_b], [force], ["p_A", "p_B"], ["F_L"])


def project_functions(design) -> list[ca.Function]:
    """Every function that goes into the controller project, in a fixed order."""
    functions = dict(design.functions())
    for extra in (initial_state_function(design.params), hydraulic_force_function(design.params)):
        if extra.name() in functions:
            raise ValueError(f"the design already has a function {extra.name()}")
        functions[extra.name()] = extra
    return [functions[name] for name in sorted(functions)]


def checked_design(precision: str, params_path: str | Path | None
                   ) -> tuple[Path, Params, Design]:
    """(parameter file, Params, Design) of an export, its inputs checked first.

    Shared by the C project and the Structured Text export: the precision and
    the parameter file are refused before the (seconds long) design build, and
    so before anything is emitted.
    """
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {PRECISIONS}, got {precision!r}")
    path = Path(params_path) if params_path is not None else DEFAULT_PARAMS_FILE
    params = load_params(path)
    check_codegen_inputs(params, GAIN_NAMES, default_gains(params), precision)
    return path, params, build_design(params)


def render_project(precision: str = "double", params_path: str | Path | None = None
                   ) -> dict[str, bytes]:
    """All files of the project in memory, ``{name: bytes}``, manifest included."""
    params_path, params, design = checked_design(precision, params_path)
    functions = project_functions(design)
    check_emitted_constants(functions, precision, params.source)
    by_name = {f.name(): f for f in functions}
    files = emit_sources(functions, precision, PREFIX)
    files["hydrosmc.h"] = render_header(
        design.controller_step, params, precision,
        relative_path(params_path), sha256_file(params_path)).encode("utf-8")
    files["hydrosmc.c"] = render_source(
        design.controller_step, by_name["controller_initial_state"], default_gains(params),
        precision, PREFIX).encode("utf-8")
    files[FILE_LIST] = render_file_list(design.controller_step, by_name["controller_initial_state"],
                                        PREFIX).encode("utf-8")
    records = {name: function_record(f, PREFIX + name) for name, f in by_name.items()}
    recipe = {"precision": precision, "params": relative_path(params_path)}
    files[MANIFEST_NAME] = build_manifest(precision, {"params": [params_path]}, files, records,
                                          project=recipe)
    return files


@functools.lru_cache(maxsize=8)
def _rendered(precision: str, params_path: str, params_sha256: str) -> dict[str, bytes]:
    """:func:`render_project`, once per process for the same inputs (the design's
    code cannot change under a running process; the parameter file's hash is
    part of the key)."""
    return render_project(precision, params_path)


def check_project(folder: str | Path) -> list[str]:
    """Reasons why ``folder`` is not what ``make codegen`` would write now; empty if fresh.

    First the folder against its own manifest
    (:func:`codegen.manifest.check_manifest`); then, for a controller project,
    the project rendered again from the manifest's recipe, compared file by
    file. Other generated folders (:func:`codegen.emit.generate`) have no
    recipe: only their manifest is checked.
    """
    folder = Path(folder)
    problems = check_manifest(folder)
    if problems:
        return problems
    recipe = read_manifest(folder).get("project")
    if recipe is None:
        return []
    if (not isinstance(recipe, dict) or recipe.get("precision") not in PRECISIONS
            or not isinstance(recipe.get("params"), str)):
        return [f"{MANIFEST_NAME}: malformed project recipe {recipe!r:.200}"]
    params_path = resolve_path(recipe["params"])
    try:
        expected = _rendered(recipe["precision"], str(params_path), sha256_file(params_path))
    except ParameterError as exc:       # a file the current loader or codegen refuses
        return [f"the recorded parameter file is refused now: {exc}"]
    present = {p.name for p in folder.iterdir() if p.is_file()}
    for name in sorted(set(expected) | present):
        if name not in present:
            problems.append(f"{name} is missing (the current design emits it)")
        elif name not in expected:
            problems.append(f"{name} is no longer emitted by the current design")
        elif (folder / name).read_bytes() != expected[name]:
            problems.append(f"{name} differs from what the current design and generator emit")
    return problems


def regenerate_command(folder: str | Path) -> str:
    """The exact command that rewrites the controller project ``folder``.

    ``generated_c/<precision>``: ``make codegen`` (``PRECISION=float``); a
    machine's ``DIR/generated_c/<precision>``: ``hydrosmc codegen --machine
    DIR`` (``--precision float``); any other project folder: ``hydrosmc codegen
    --params <its recorded parameter file> --out <folder>``. A folder without
    a readable recipe falls back to ``make codegen``.
    """
    folder = Path(folder)
    try:
        recipe = read_manifest(folder).get("project") or {}
    except (OSError, ValueError):
        recipe = {}
    precision = recipe.get("precision", folder.name if folder.name in PRECISIONS else "double")
    machine = machine_of_generated(folder)
    if folder.resolve() == default_out_dir(precision).resolve():
        return "make codegen" + (" PRECISION=float" if precision == "float" else "")
    if machine is not None:
        return (f"hydrosmc codegen --machine {machine.root}"
                + (" --precision float" if precision == "float" else ""))
    if "params" in recipe:
        return (f"hydrosmc codegen --params {recipe['params']} --out {folder}"
                + (" --precision float" if precision == "float" else ""))
    return "make codegen"


def recorded_params(folder: str | Path) -> tuple[str, str] | None:
    """(parameter file, sha256) a controller project was generated from, or None."""
    try:
        manifest = read_manifest(Path(folder))
    except (OSError, ValueError):
        return None
    recorded = manifest.get("sources", {}).get("params", {})
    if not isinstance(recorded, dict) or len(recorded) != 1:
        return None
    (path, digest), = recorded.items()
    return path, digest


def codegen_command_for(params_path: str | Path, precision: str = "double") -> str:
    """What to run so the parameter file ``params_path`` has its controller C.

    The paper's bench: ``make codegen``; a machine folder's ``params.toml``:
    ``hydrosmc codegen --machine DIR``; any other file ``FILE.toml``:
    ``hydrosmc codegen --params FILE.toml --out FILE_c/<precision>``, and the
    simulation then needs ``--c-source FILE_c/<precision>``.
    """
    params_path = Path(params_path)
    is_float = precision == "float"
    if params_path.resolve() == DEFAULT_PARAMS_FILE.resolve():
        return "`make codegen" + (" PRECISION=float`" if is_float else "`")
    option = " --precision float" if is_float else ""
    machine = machine_of_generated(params_path.parent / "generated_c" / precision)
    if machine is not None and params_path.name == machine.params.name:
        return f"`hydrosmc codegen --machine {machine.root}{option}`"
    out = params_path.parent / f"{params_path.stem}_c" / precision
    return (f"`hydrosmc codegen --params {params_path} --out {out}{option}` and pass "
            f"`--c-source {out}`")


def params_mismatch(folder: str | Path, params_path: str | Path) -> str | None:
    """Why the C in ``folder`` was not generated from ``params_path``; None if it was.

    Compares the sha256 the manifest recorded for its parameter file with the
    file simulated, so a copy with the same content is accepted and a file
    changed since generation is not. The message ends with what to run
    (:func:`codegen_command_for`).
    """
    recorded = recorded_params(folder)
    digest = sha256_file(Path(params_path))
    if recorded is not None and recorded[1] == digest:
        return None
    try:
        precision = read_manifest(Path(folder)).get("precision", "double")
    except (OSError, ValueError):
        precision = "double"
    made_from = ("records no parameter file" if recorded is None else
                 f"was generated from {recorded[0]} (sha256 {recorded[1][:12]})")
    return (f"the C in {folder} {made_from}, not from the simulated {params_path} (sha256 "
            f"{digest[:12]}), and C of other parameters is never run: "
            f"{codegen_command_for(params_path, precision)}")


def generate_project(precision: str = "double", out_dir: str | Path | None = None,
                     params_path: str | Path | None = None) -> Path:
    """Generate the controller project into ``out_dir`` (atomically); returns the folder.

    ``out_dir`` must be a folder code generation owns
    (:func:`codegen.writer.check_output_folder`); it is checked before the
    (seconds long) rendering and again when written.
    """
    out_dir = Path(out_dir) if out_dir is not None else default_out_dir(precision)
    check_output_folder(out_dir)
    files = render_project(precision, params_path)
    write_tree_atomically(files, out_dir)
    return out_dir
