"""Experiment 2 in closed loop with generated C: standalone program vs Python drivers.

The standalone C program (rendered from tests/support/standalone_main.c.in)
runs hydrosmc_step against the generated design plant (behind its valve lag)
for 2 s and prints CSV.
The same run is driven from Python through ctypes (must be identical), and
from the casadi.Functions (the symbolic reference). The float controller is
run against the double plant to measure the accuracy lost by single precision.
"""
from __future__ import annotations

import subprocess

import numpy as np
import pytest

from cbuild import compiler
from codegen.safety import RECOVERY_SAMPLES, STATUS_BITS
from design.controller import initial_state
from support.codegen import PRECISIONS, object_dir
from support.standalone import (
    CSV_COLUMNS,
    SinusoidRun,
    render_standalone_main,
    sinusoid_signals,
)

RECOVERING = 1 << STATUS_BITS["RECOVERING"][0]
#: The fault bits (info bits such as SATURATED may accompany the start-up hold).
FAULT_MASK = sum(1 << bit for bit, kind, _ in STATUS_BITS.values() if kind == "fault")

RUN = SinusoidRun()   # the design's default gains, as shipped in hydrosmc_default_params
SETTLED = 1.0         # [s] metrics after the start-up transient


def run_standalone(precision: str, library, params, tmp_path) -> dict[str, np.ndarray]:
    """Render, compile (strict flags) and run the standalone program; parse its CSV."""
    source = tmp_path / f"main_{precision}.c"
    source.write_text(render_standalone_main(params, precision, RUN))
    flags = compiler.STRICT_FLAGS + (compiler.FLOAT_FLAGS if precision == "float" else ())
    objects = [str(p) for p in sorted(object_dir(library).glob("*.o"))]
    program = tmp_path / f"main_{precision}"
    compiler.run_compiler([compiler.CC, *flags, "-I", str(library.source_dir), str(source),
                       *objects, "-lm", "-o", str(program)])
    result = subprocess.run([str(program)], capture_output=True, text=True, check=True)
    lines = result.stdout.splitlines()
    assert lines[0] == ",".join(CSV_COLUMNS)
    table = np.array([[float(v) for v in line.split(",")] for line in lines[1:]])
    return {name: table[:, i] for i, name in enumerate(CSV_COLUMNS)}


def run_ctypes(controller_library, plant_library, params, start_shift=0.0,
               position_noise=None) -> dict[str, np.ndarray]:
    """The same loop driven from Python: wrapper of one build, plant of another.

    ``start_shift`` [m] moves the plant's initial position (not the reference);
    ``position_noise`` [m], one value per sample, is added to the position
    reading the controller gets.
    """
    run = RUN
    controller = controller_library.controller(run.gains(params), run.offset)
    plant = plant_library.function("valve_plant_step")
    friction = plant_library.function("friction_model")
    x = np.array(run.initial_plant_state(params), dtype=float) + [start_shift, 0, 0, 0, 0, 0]
    if plant_library.precision == "float":
        x = x.astype(np.float32).astype(float)
    rows = []
    for k in range(run.samples(params)):
        t, x_d, dx_d, ddx_d = sinusoid_signals(run, params.sample_time, k)
        reading = x[0] if position_noise is None else x[0] + position_noise[k]
        code, out = controller.step([reading, x[2], x[3]], [x_d, dx_d, ddx_d], run.modes, k)
        assert code == 0 or (k < RECOVERY_SAMPLES and (out["status"] & FAULT_MASK) == RECOVERING)
        stored_x_d = controller_library.real(x_d).value     # as the C input struct holds it
        rows.append([t, stored_x_d, *x[:4], out["u"], out["v_hat"], out["F_ext_hat"],
                     out["F_r_hat"], out["status"]])
        f_r, = friction(x[1], params.friction_viscous, params.friction_coulomb)
        x, = plant(x, out["u"], run.load, f_r)
    table = np.array(rows)
    return {name: table[:, i] for i, name in enumerate(CSV_COLUMNS)}


def run_symbolic(design, params) -> dict[str, np.ndarray]:
    """The same loop with the casadi.Functions (no C), started as the wrapper
    starts: the observer at the first reading holding the measured force
    (z2 = -F_L / m_k), u = 0 for the recovery samples."""
    x = np.array(RUN.initial_plant_state(params))
    state = initial_state(params, x[0])
    state[2] = -(params.piston_area * (x[2] - params.area_ratio * x[3])) / params.moving_mass
    gains, modes = RUN.gains(params), np.array(RUN.modes, dtype=float)
    rows = []
    for k in range(RUN.samples(params)):
        t, x_d, dx_d, ddx_d = sinusoid_signals(RUN, params.sample_time, k)
        outputs = design.controller_step([x[0], x[2], x[3]], [x_d, dx_d, ddx_d], state, gains,
                                         modes)
        u, state, v_hat, f_ext_hat, f_r_hat, _ = (np.array(v).ravel() for v in outputs)
        command = 0.0 if k < RECOVERY_SAMPLES else u[0]
        rows.append([t, x_d, *x[:4], command, v_hat[0], f_ext_hat[0], f_r_hat[0], np.nan])
        f_r = float(design.friction_model(x[1], params.friction_viscous, params.friction_coulomb))
        x = np.array(design.valve_plant_step(x, command, RUN.load, f_r)).ravel()
    table = np.array(rows)
    return {name: table[:, i] for i, name in enumerate(CSV_COLUMNS)}


def tracking_rms(run, params) -> float:
    settled = run["t"] >= SETTLED
    return float(np.sqrt(np.mean((run["x_p"] - run["x_d"])[settled] ** 2)))


@pytest.fixture(scope="module")
def runs(c_libraries, params, design, tmp_path_factory):
    folder = tmp_path_factory.mktemp("standalone")
    result = {f"standalone-{p}": run_standalone(p, c_libraries[p], params, folder)
              for p in PRECISIONS}
    for p in PRECISIONS:
        result[f"ctypes-{p}"] = run_ctypes(c_libraries[p], c_libraries[p], params)
    result["float-controller-double-plant"] = run_ctypes(c_libraries["float"],
                                                         c_libraries["double"], params)
    result["symbolic"] = run_symbolic(design, params)
    return result


@pytest.mark.parametrize("precision", PRECISIONS)
def test_standalone_program_equals_the_python_driven_run(precision, runs, params):
    """Same library code, same operations, same libm (%.17g round-trips a double):
    the standalone C run and the ctypes-driven run are identical, every column."""
    standalone, driven = runs[f"standalone-{precision}"], runs[f"ctypes-{precision}"]
    samples = int(round(RUN.duration / params.sample_time))     # one row per control sample
    assert len(standalone["t"]) == len(driven["t"]) == samples
    for name in CSV_COLUMNS:
        assert np.array_equal(standalone[name], driven[name]), name


def test_closed_loop_tracks_and_estimates_the_load(runs, params):
    """Sanity of the scenario the comparisons run on: the double C loop tracks
    (settled RMS error < 2 mm, 10 % of the 20 mm amplitude), estimates the 300 N
    load within 10 %, keeps |u| <= 1, and is not saturated once settled. (How
    well the design performs is the observer's and simulator's business;
    this only makes sure the comparisons below run on a working loop.)"""
    run = runs["standalone-double"]
    settled = run["t"] >= SETTLED
    assert tracking_rms(run, params) < 2e-3
    assert np.max(np.abs(run["F_ext_hat"][settled] - RUN.load)) < 0.1 * RUN.load
    assert np.all(np.abs(run["u"]) <= 1)
    assert np.all(run["status"][settled] == 0)


def test_c_loop_matches_the_symbolic_loop(runs):
    """C double vs casadi.Functions over 2000 samples of closed loop: the
    per-call results are bit-identical (test_c_crosscheck), so the whole
    trajectory is too; 1e-12 m allows for a 1-ulp libm difference amplified by
    the loop's sign switches over 2 s."""
    assert np.max(np.abs(runs["ctypes-double"]["x_p"] - runs["symbolic"]["x_p"])) <= 1e-12


def settled_max_error(run) -> float:
    settled = run["t"] >= SETTLED
    return float(np.max(np.abs(run["x_p"] - run["x_d"])[settled]))


def settled_load_error(run) -> float:
    settled = run["t"] >= SETTLED
    return float(np.max(np.abs(run["F_ext_hat"][settled] - RUN.load)))


#: Ensemble size of the float accuracy test (runs per side).
ENSEMBLE = 16


def _ensemble_bound(reference: np.ndarray) -> float:
    """Mean of ``reference`` plus 3 standard errors of a difference of two
    means of ENSEMBLE runs each (both sides' spread taken as the reference's):
    a one-sided 3-sigma test that two ensembles come from one distribution."""
    return float(np.mean(reference) + 3.0 * np.std(reference, ddof=1) * np.sqrt(2.0 / ENSEMBLE))


def test_float_controller_accuracy_loss_on_experiment_2(c_libraries, params):
    """Float controller against the double plant (a PLC with a single-precision
    FPU on the real cylinder), as an ensemble, against the double controller
    on the same ensemble of starts.

    One trajectory says little: the discontinuous observer switches on the
    sign of sigma = z0 - x_p, and the loop follows a different, equally
    plausible trajectory for every nanometre of start position
    (:func:`test_float_moves_the_loop_no_more_than_a_nanometre_does`).
    So both precisions run the same 16 start shifts (-8..8 nm): the double
    ensemble samples the trajectories a start perturbation reaches, the float
    one those its rounding reaches on top. Asserted: the float ensemble's mean
    RMS error, max error and max load-estimate error are each within 3
    standard errors of the double ensemble's mean (:func:`_ensemble_bound`). A
    float build that loses accuracy beyond its rounding (a constant or a
    function in the wrong precision, an ill-conditioned rewrite) moves the
    means outside. (An earlier form modelled float as the double controller
    with +-2 ulp of uniform position noise, 16 noise seeds: perturbed
    differently from the float runs, that ensemble's RMS mean sat 2.4 standard
    errors below the same ensemble at +-1, 3 or 4 ulp, and the comparison
    failed on a draw, not on float.)
    """
    shifts = [k * 1e-9 for k in (*range(-ENSEMBLE // 2, 0), *range(1, ENSEMBLE // 2 + 1))]
    single = [run_ctypes(c_libraries["float"], c_libraries["double"], params, start_shift=shift)
              for shift in shifts]
    double = [run_ctypes(c_libraries["double"], c_libraries["double"], params, start_shift=shift)
              for shift in shifts]
    for metric in (lambda run: tracking_rms(run, params), settled_max_error, settled_load_error):
        float_runs = np.array([metric(run) for run in single])
        double_runs = np.array([metric(run) for run in double])
        assert np.mean(float_runs) <= _ensemble_bound(double_runs), (float_runs, double_runs)


def test_float_moves_the_loop_no_more_than_a_nanometre_does(runs, c_libraries, params):
    """The double loop itself is sensitive: starting the piston 1 nm off moves
    the settled trajectory by micrometres (7.3 um; the discrete observer
    switches differently from then on). The float controller's trajectory
    differs from the double one by no more, so what float changes is which of
    these equally good trajectories the loop follows. Asserted: the
    float/double distance is within 3 times the largest distance caused by a
    +-1 nm start (observed: 0.12 times)."""
    double = runs["ctypes-double"]["x_p"]
    spread = max(np.max(np.abs(run_ctypes(c_libraries["double"], c_libraries["double"], params,
                                          start_shift=shift)["x_p"] - double))
                 for shift in (1e-9, -1e-9))
    assert spread > 0
    float_distance = np.max(np.abs(runs["float-controller-double-plant"]["x_p"] - double))
    assert float_distance <= 3 * spread
