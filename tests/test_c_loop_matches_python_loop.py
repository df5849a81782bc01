"""The C closed loop (sim.c_loop) against the Python closed loop (sim.closed_loop).

Both run the same sample sequence with the same functions: the committed
generated controller (or CasADi's evaluation of the same controller_step)
and the truth plant's one-sample step, once evaluated by CasADi's virtual
machine from Python and once as C emitted from the identical instruction
list. Bound: **exact equality**. The C is compiled with -std=c99 -O2 for
x86-64/aarch64 without -ffast-math, so gcc neither reorders nor contracts
(no FMA at -std=c99) and the libm calls are the same; the truth plant's
-fno-math-errno -ffinite-math-only (sim.c_loop.SIMULATION_FLAGS) only inline
sqrt, fmax and fmin, which are exact either way. Any difference would
mean the two loops do not run the same computation. (A tolerance would not
help anyway: one ulp that flips an ADC code grows to a 7 um jump.)
"""
from __future__ import annotations

import dataclasses
import shutil

import numpy as np
import pytest

from cbuild.binding import StaleCodeError
from codegen.project import generate_project
from design.controller import CONTROLLER_STATE_NAMES, GAIN_NAMES, MEAS_NAMES, VARIANT_MODES
from sim.c_loop import (
    OUT_COLUMNS,
    TRUTH_PREFIX,
    CLoop,
    build_c_loop,
    render_controller_call,
    render_loop_header,
    render_loop_source,
    sensor_noise,
)
from sim.closed_loop import run_closed_loop
from sim.controllers import CController, SymbolicController
from sim.experiments import experiment_spec, loop_inputs, make_setup
from sim.plant import N_TRUTH

#: Experiment 1's move starts at 1.5 s and lasts 2 s; 4 s covers the load
#: fade-in, the start of the move and its fastest part.
CROSS_CHECK_SECONDS = 4.0
SHORT_SECONDS = 0.3


@pytest.fixture(scope="module")
def controller_dir(tmp_path_factory):
    """The controller project generated afresh (what ``make codegen`` writes).

    Generated here rather than read from generated_c/ so that these tests are
    about the loop; whether generated_c/ is up to date is codegen's test.
    """
    return generate_project("double", tmp_path_factory.mktemp("generated") / "double")


@pytest.fixture(scope="module")
def setup(controller_dir):
    """Design, truth plant and the generated C controller (ctypes)."""
    return make_setup("c", c_source=controller_dir)


@pytest.fixture(scope="module")
def c_loop(setup, controller_dir, tmp_path_factory):
    """The C loop built once for this module into a temporary folder."""
    return CLoop.build(setup.plant, controller_dir, build_root=tmp_path_factory.mktemp("c_loop"))


def experiment_1(setup, seconds, variant="proposed", **options):
    spec = dataclasses.replace(experiment_spec("sine-squared", setup.params.stroke),
                               duration=seconds)
    return loop_inputs(setup, spec, setup.gains, VARIANT_MODES[variant], **options)


def assert_logs_equal(c_log, python_log):
    c_arrays = c_log.arrays()
    for name, expected in python_log.arrays().items():
        if expected.size == 0:          # auxiliary estimator: none in either loop
            continue
        np.testing.assert_array_equal(c_arrays[name], expected, err_msg=name)


def test_c_loop_equals_python_loop_with_generated_controller(setup, c_loop):
    inputs = experiment_1(setup, CROSS_CHECK_SECONDS)
    c_log = c_loop.run(inputs)
    python_log = run_closed_loop(setup.plant, setup.controller, inputs)
    assert_logs_equal(c_log, python_log)
    # the run really moves: the piston follows the reference by several cm
    assert np.ptp(c_log.position) > 0.04


def test_c_loop_runs_the_float_controller_as_the_python_loop_does(setup, tmp_path_factory):
    """The float build in the C loop (its call compiled in float, the plant in
    double) equals the Python loop driving the same float build through
    ctypes, bit for bit: both round the readings, reference and gains to
    float where the controller takes them and hand its float results back
    exactly. And it is the float build: it differs from the double loop."""
    float_dir = generate_project("float", tmp_path_factory.mktemp("generated") / "float")
    loop = CLoop.build(setup.plant, float_dir, build_root=tmp_path_factory.mktemp("c_loop_f"))
    assert loop.build_info.precision == "float"
    inputs = experiment_1(setup, SHORT_SECONDS * 5)
    c_log = loop.run(inputs)
    assert_logs_equal(c_log, run_closed_loop(setup.plant, CController.load(float_dir), inputs))
    double_log = run_closed_loop(setup.plant, setup.controller, inputs)
    assert not np.array_equal(c_log.arrays()["u"], double_log.arrays()["u"])
    # float memory through the double loop unchanged: every state the controller
    # wrote is a float (row 0 is the caller's initial memory, in double)
    states = c_log.arrays()["controller_state"][1:]
    np.testing.assert_array_equal(states.astype(np.float32).astype(float), states)


@pytest.mark.parametrize("variant", sorted(VARIANT_MODES))
def test_c_loop_equals_python_loop_with_symbolic_controller(setup, c_loop, variant):
    inputs = experiment_1(setup, SHORT_SECONDS * 5, variant)
    symbolic = SymbolicController(setup.design.controller_step)
    assert_logs_equal(c_loop.run(inputs), run_closed_loop(setup.plant, symbolic, inputs))


def test_c_loop_delay_and_raw_measurements(setup, c_loop):
    inputs = experiment_1(setup, SHORT_SECONDS, computation_delay=True, quantize=False,
                          sensor_noise=False)
    c_log = c_loop.run(inputs)
    assert_logs_equal(c_log, run_closed_loop(setup.plant, setup.controller, inputs))
    np.testing.assert_array_equal(c_log.u_applied[1:], c_log.u[:-1])
    assert c_log.u_applied[0] == 0.0
    np.testing.assert_array_equal(c_log.meas, c_log.x_truth[:, [0, 2, 3]])


def test_sensor_noise_is_seeded_and_switchable(setup):
    first, second = sensor_noise(setup.plant, 50), sensor_noise(setup.plant, 50)
    np.testing.assert_array_equal(first, second)
    assert np.all(first.std(axis=0) > 0)
    assert not np.any(sensor_noise(setup.plant, 50, enabled=False))


def test_c_loop_rejects_wrong_shapes(setup, c_loop):
    inputs = experiment_1(setup, SHORT_SECONDS)
    with pytest.raises(ValueError, match="reference"):
        c_loop.run(dataclasses.replace(inputs, reference=inputs.reference[:-1]))
    with pytest.raises(ValueError, match="gains"):
        c_loop.run(dataclasses.replace(inputs, gains=inputs.gains[:-1]))


def test_c_loop_refuses_a_stale_controller(setup, controller_dir, tmp_path):
    controller = tmp_path / "double"
    shutil.copytree(controller_dir, controller)
    step = controller / "hydrosmc_controller_step.c"
    step.write_text(step.read_text() + "\n/* edited by hand */\n")
    with pytest.raises(StaleCodeError):
        build_c_loop(setup.plant, controller, build_root=tmp_path / "build")


def test_simulation_flags_allow_no_reordering():
    """The truth plant's extra flags may inline exact operations, never reorder.

    Exact equality with the Python loop rests on that: anything that allows
    reassociation, contraction or approximate math (or code for another
    CPU, which build/ does not record) is refused here, before a trajectory
    changes. The controller unit gets none of them.
    """
    from sim.c_loop import SIMULATION_FLAGS

    forbidden = ("-ffast-math", "-Ofast", "-funsafe-math", "-fassociative-math",
                 "-freciprocal-math", "-ffp-contract=fast", "-march", "-mtune", "-mfma")
    for flag in SIMULATION_FLAGS:
        assert not flag.startswith(forbidden), flag
    assert "-ffinite-math-only" in SIMULATION_FLAGS      # the documented set


def test_loop_source_is_plc_style_c(setup):
    source = render_loop_source("sensors", setup.plant)
    call = render_controller_call("ctl", "float")
    # no heap, no system headers (so no stdio), no static state (reentrant)
    for text in (source, call):
        for forbidden in ("malloc(", "calloc(", "free(", "#include <", "printf(", "static "):
            assert forbidden not in text
    assert [line for line in source.splitlines() if line.startswith("#include")] == [
        '#include "hydrosmc_loop.h"', '#include "sensors.h"',
        # every scheme's pieces (the two-regime ones inside #if LOOP_TWO_REGIME)
        *[f'#include "{TRUTH_PREFIX}truth_{name}.h"' for name in (
            "start", "rk4_substep", "region_substep", "coarse_start", "coarse_sample")],
        # stick-slide's stick steps inside #if LOOP_STICK
        f'#include "{TRUTH_PREFIX}truth_stick_substep.h"']
    # the controller is called in one unit of its own, compiled in its precision
    assert "hydrosmc_loop_controller(meas, reference" in source and "ctl(" not in source
    assert [line for line in call.splitlines() if line.startswith("#include")] == [
        '#include "hydrosmc_loop.h"', '#include "ctl.h"']
    assert "ctl(arg, res, iw, w, 0)" in call


def test_loop_header_sizes_come_from_the_python_definitions(setup):
    """hydrosmc_loop.h states every size once, from the Python side, and the
    loop source uses the macros instead of numbers."""
    header = render_loop_header()
    for macro, value in (("LOOP_N_TRUTH", N_TRUTH), ("LOOP_N_MEAS", len(MEAS_NAMES)),
                         ("LOOP_N_STATE", len(CONTROLLER_STATE_NAMES)),
                         ("LOOP_N_GAINS", len(GAIN_NAMES)),
                         ("LOOP_N_OUT", len(OUT_COLUMNS))):
        assert f"#define {macro} {value}" in header
    assert "int hydrosmc_loop_run(" in header
    source = render_loop_source("sensors", setup.plant)
    assert "#define LOOP_N_" not in source and "int hydrosmc_loop_run(long samples" in source


def test_library_exports_the_truth_plant_functions(setup, c_loop):
    step = setup.plant.step
    c_step, _ = c_loop.truth_functions()
    x0 = experiment_1(setup, SHORT_SECONDS).x0
    # the same pieces compiled vs CasADi's VM: identical doubles
    np.testing.assert_array_equal(c_step(x0, 0.3, 150.0),
                                  np.asarray(step(x0, 0.3, 150.0)).ravel())


@pytest.mark.parametrize("scheme", ["two-regime", "stick-slide"])
def test_scheme_c_sample_equals_the_python_step(setup, controller_dir, tmp_path, scheme):
    """hydrosmc_truth_sample's branch choice (coarse / stick / region RK4 / full RK4)
    in C gives the doubles of the composed Python step, on the states of experiment 1
    (standstill and move), and the whole C loop equals the Python loop."""
    from sim.plant import build_truth_plant

    plant = build_truth_plant(setup.truth.with_overrides(scheme=scheme))
    loop = CLoop.build(plant, controller_dir, build_root=tmp_path)
    inputs = dataclasses.replace(experiment_1(setup, CROSS_CHECK_SECONDS), truth=plant.truth)
    arrays = loop.prepare(inputs)
    loop.run_arrays(arrays)
    c_step, _ = loop.truth_functions()
    applied = arrays.log_out[:, OUT_COLUMNS.index("u_applied")]
    coarse = stuck = 0
    pieces, theta = plant.pieces, plant.theta
    for k in range(1000, 3500, 10):          # standstill (stick steps) and the move (coarse)
        x, u, load = arrays.log_x[k], applied[k], arrays.load_reference[k]
        np.testing.assert_array_equal(c_step(x, u, load),
                                      np.asarray(plant.step(x, u, load)).ravel())
        start, u_valve = pieces.start(x, u, load)
        coarse += bool(pieces.coarse_start(start, u_valve, load, theta))
        if pieces.stick_substep is not None:
            stuck += bool(pieces.stick_substep(start, u_valve, load, theta,
                                               plant.truth.sample_time
                                               / pieces.stick_substeps(plant.truth))[1])
    assert coarse > 20                        # the coarse branch was compared
    if scheme == "stick-slide":
        assert stuck > 20                     # ... and the stick steps
        c_log = loop.run(inputs)
        assert_logs_equal(c_log, run_closed_loop(plant, setup.controller, inputs))
