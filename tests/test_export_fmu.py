"""``hydrosmc export fmu``: FMPy validates the FMUs, runs them, and closes the loop with them.

* both FMUs (controller, truth plant), FMI 3.0 and 2.0, pass
  ``fmpy.validation.validate_fmu``;
* the controller FMU fed experiment 1's recorded readings through
  ``fmpy.simulate_fmu`` gives the outputs of ``hydrosmc_step`` through ctypes,
  bit for bit, in double and in float;
* the two FMUs stepped by FMPy reproduce the project's C loop of experiment 1
  bit for bit (so its metrics), in both stepping orders;
* the controller FMU's friction identification gives the simulator's
  estimates bit for bit on the identification run's recorded readings;
* the step rule (whole samples only), the sub-stepping with a cycle counter,
  and byte-identical re-builds.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from cbuild.binding import load_library
from cbuild.compiler import STRICT_FLAGS
from codegen.safety import RECOVERY_SAMPLES, STATUS_BITS
from codegen.wrapper import FIELD_DOCS, StructLayouts
from design.controller import GAIN_NAMES, MODE_NAMES, VARIANT_MODES
from design.friction_id import GAIN_NAMES as IDENTIFIER_GAIN_NAMES
from design.friction_id import IDENTIFICATION_VELOCITY_NOISE
from export.fmu.cosim import Slave, closed_loop
from export.fmu.csource import controller_hooks
from export.fmu.models import controller_spec, plant_spec
from export.fmu.package import ModelSpec, write_fmu
from export.fmu.variables import (
    IDENTIFIER_PREFIX,
    IDENTIFY_INPUT,
    RETURN_CODE,
    controller_variables,
)
from sim.c_loop import sensor_noise
from sim.closed_loop import run_closed_loop, sample_times
from sim.controllers import WrapperController
from sim.experiments import experiment_spec, loop_inputs, run_friction_id
from sim.friction_id import (
    identification_observer_gains,
    identifier_gains,
    measured_hydraulic_force,
)
from sim.metrics import run_metrics
from sim.plant import (
    TRUTH_STATE_NAMES,
    ShutoffValve,
    build_actuated_step,
    equilibrium_state,
)
from sim.plant.integration import composed_step
from sim.setup import make_setup

fmpy = pytest.importorskip("fmpy", reason="needs FMPy: pip install -e '.[test]'")
from fmpy.validation import validate_fmu  # noqa: E402

REAL_OUTPUTS = ("u", "v_hat", "F_ext_hat", "F_r_hat", "u_unsat")
FAULT_MASK = sum(1 << bit for bit, kind, _ in STATUS_BITS.values() if kind == "fault")


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> dict:
    """(kind, FMI version, precision) -> path of the exported FMU."""
    out = tmp_path_factory.mktemp("fmu")
    paths = {}
    for fmi in (3, 2):
        paths["plant", fmi, "double"] = write_fmu(plant_spec(), fmi, out / f"plant{fmi}.fmu")
        for precision in ("double", "float"):
            paths["controller", fmi, precision] = write_fmu(
                controller_spec(precision), fmi, out / f"controller{fmi}_{precision}.fmu")
    return paths


@pytest.fixture(scope="module")
def experiment_1():
    """(setup, spec, inputs, C-loop log) of experiment 1, proposed variant, the
    parameter file's friction (what ``hydrosmc sim sine-squared`` runs by default)."""
    setup = make_setup("c")
    spec = experiment_spec("sine-squared", setup.params.stroke)
    gains = np.array(setup.gains)
    gains[3], gains[4] = setup.params.friction_viscous, setup.params.friction_coulomb
    inputs = loop_inputs(setup, spec, gains, VARIANT_MODES["proposed"])
    return setup, spec, inputs, setup.run(inputs)


def test_fmpy_finds_no_problem_in_any_fmu(fmus):
    for key, path in fmus.items():
        assert validate_fmu(str(path)) == [], key


def _bits(values):
    return np.asarray(values, dtype=np.float64).view(np.uint64)


@pytest.mark.parametrize("fmi", [3, 2])
@pytest.mark.parametrize("precision", ["double", "float"])
def test_controller_fmu_on_recorded_inputs_is_bit_identical_to_ctypes(
        fmus, experiment_1, c_libraries, fmi, precision):
    setup, spec, inputs, log = experiment_1
    meas, ref, modes = log.meas, log.reference, inputs.modes
    ctl = c_libraries[precision].controller(inputs.gains, x_p0=spec.start_position)
    n = len(meas)
    expected = {name: np.zeros(n) for name in (*REAL_OUTPUTS, "status", RETURN_CODE)}
    for k in range(n):
        code, out = ctl.step(meas[k], ref[k], modes)
        for name in (*REAL_OUTPUTS, "status"):
            expected[name][k] = out[name]
        expected[RETURN_CODE][k] = code
    signals = np.zeros(n, dtype=[("time", float), *((name, float) for name in
                                                    ("x_p", "p_A", "p_B", "x_d", "dx_d",
                                                     "ddx_d")), ("cycle", np.int64)])
    signals["time"] = inputs.time
    signals["cycle"] = np.arange(1, n + 1)      # the cycle counter ctypes' step sends
    for i, name in enumerate(("x_p", "p_A", "p_B")):
        signals[name] = meas[:, i]
    for i, name in enumerate(("x_d", "dx_d", "ddx_d")):
        signals[name] = ref[:, i]
    start = {"x_p0": spec.start_position,
             **dict(zip(GAIN_NAMES, map(float, inputs.gains), strict=True)),
             **{name: bool(m) for name, m in zip(MODE_NAMES, modes, strict=True)}}
    # output_interval = the sample time: without it FMPy doubles the step until the run
    # has at most 1000 points (8 ms here), which the FMU sub-steps: a valid but other run
    result = fmpy.simulate_fmu(
        str(fmus["controller", fmi, precision]), start_time=0.0,
        stop_time=n * setup.params.sample_time, input=signals, start_values=start,
        output=[*REAL_OUTPUTS, "status", RETURN_CODE], output_interval=setup.params.sample_time,
        fmi_type="CoSimulation")
    assert len(result) == n + 1         # row 0 is the start, row k + 1 sample k
    for name in REAL_OUTPUTS:
        assert np.array_equal(_bits(result[name][1:]), _bits(expected[name])), name
    for name in ("status", RETURN_CODE):
        assert np.array_equal(np.asarray(result[name][1:], dtype=np.int64),
                              expected[name].astype(np.int64)), name
    # the wrapper's start-up hold (u = 0 for the recovery samples), then no flag
    # at all on this healthy run
    assert not expected["u"][:RECOVERY_SAMPLES].any() and expected["u"][RECOVERY_SAMPLES:].any()
    assert not (expected["status"][RECOVERY_SAMPLES:].astype(np.int64) & FAULT_MASK).any()


@pytest.mark.parametrize("fmi", [3, 2])
@pytest.mark.parametrize("ordering", ["gauss-seidel", "jacobi"])
def test_two_fmus_in_fmpy_reproduce_experiment_1(fmus, experiment_1, fmi, ordering):
    """Gauss-Seidel (controller first) is the design's loop; Jacobi is the loop
    with a one-sample computation delay. Each equals, bit for bit, the loop of
    the same PLC wrapper (ctypes) and the C loop's own truth plant functions."""
    setup, spec, _, _ = experiment_1
    inputs = loop_inputs(setup, spec, experiment_1[2].gains, experiment_1[2].modes,
                         computation_delay=ordering == "jacobi")
    step, sensors = setup.c_plant_functions()
    wrapper = WrapperController(load_library(setup.c_source), inputs.gains, spec.start_position)
    log = run_closed_loop(setup.plant, wrapper, inputs, plant_step=step, sensors=sensors)
    run = closed_loop(fmus["controller", fmi, "double"], fmus["plant", fmi, "double"], inputs,
                      sensor_noise(setup.plant, len(inputs.time)), setup.truth.sample_time,
                      ordering)
    assert np.array_equal(_bits(run.log.x_truth), _bits(log.x_truth))
    assert np.array_equal(_bits(run.log.u_applied), _bits(log.u_applied))
    ours = run_metrics(run.log, spec.evaluation_start, setup.params.stroke)
    theirs = run_metrics(log, spec.evaluation_start, setup.params.stroke)
    assert ours == theirs
    if ordering == "gauss-seidel":      # README's experiment 1 with the file's friction
        assert ours["rms_error_m"] < 2.5e-3
        assert not (run.status[RECOVERY_SAMPLES:] & FAULT_MASK).any()


def _slave(path, gains, x_p0):
    slave = Slave(path, "rules")
    slave.set_real(slave.refs(["x_p0", *GAIN_NAMES]), [x_p0, *gains])
    slave.start()
    return slave


@pytest.mark.parametrize("fmi", [3, 2])
def test_a_step_of_n_samples_is_n_samples_and_any_other_step_is_refused(fmus, experiment_1,
                                                                        fmi):
    setup, spec, inputs, log = experiment_1
    tau = setup.params.sample_time
    path = fmus["controller", fmi, "double"]
    whole, parts = (_slave(path, inputs.gains, spec.start_position) for _ in range(2))
    names = ["x_p", "p_A", "p_B", "x_d", "dx_d", "ddx_d"]
    outputs = [*REAL_OUTPUTS, "z0", "z1", "z2", "z3"]
    for slave in (whole, parts):
        slave.set_real(slave.refs(names), [*log.meas[500], *log.reference[500]])
    whole.step(0.0, 3 * tau)
    for k in range(3):              # inputs held: exactly what sub-stepping does
        parts.set_integer("cycle", k)           # ... with the counter the master advances
        parts.step(k * tau, tau)
    assert _bits(whole.get_real(whole.refs(outputs))).tolist() == \
        _bits(parts.get_real(parts.refs(outputs))).tolist()
    with pytest.raises(fmpy.fmi1.FMICallException):
        whole.step(3 * tau, 1.5 * tau)          # not a whole number of samples
    with pytest.raises(fmpy.fmi1.FMICallException):
        whole.step(7 * tau, tau)                # not this instance's time
    whole.step(3 * tau, tau)                    # a refused step changed nothing
    for slave in (whole, parts):
        slave.close()


def test_the_fmu_is_byte_identical_when_built_again(tmp_path):
    spec = controller_spec("float")
    first = write_fmu(spec, 3, tmp_path / "a.fmu", build_root=tmp_path / "build_a")
    second = write_fmu(spec, 3, tmp_path / "b.fmu", build_root=tmp_path / "build_b")
    assert first.read_bytes() == second.read_bytes()


# ---------------------------------------------------------------- a wrapper with a cycle counter

_STUB_STEP = """
int32_t hydrosmc_step(hydrosmc_controller *ctl, const hydrosmc_input *in, hydrosmc_output *out) {
  /* a missed or repeated cycle is counted, as a fault-detecting wrapper flags it */
  if ((ctl->started != 0u) && (in->cycle != ctl->last_cycle + 1u)) {
    ctl->missed += 1u;
  }
  ctl->started = 1u;
  ctl->last_cycle = in->cycle;
  ctl->state.z0 = in->x_p;
  out->u = 0.0;
  out->missed = ctl->missed;
  out->status = 0u;
  return HYDROSMC_OK;
}
int32_t hydrosmc_init(hydrosmc_controller *ctl, const hydrosmc_params *p, hydrosmc_real x) {
  ctl->started = 0u; ctl->missed = 0u; ctl->last_cycle = 0u; ctl->state.z0 = x; (void) p;
  return HYDROSMC_OK;
}
int32_t hydrosmc_set_params(hydrosmc_controller *ctl, const hydrosmc_params *p) {
  (void) ctl; (void) p;
  return HYDROSMC_OK;
}
"""


def _stub_sources(layouts: StructLayouts) -> dict[str, bytes]:
    types = {"real": "hydrosmc_real", "int": "int32_t", "uint32": "uint32_t"}

    def struct(name, fields):
        return ("typedef struct {\n" + "".join(f"  {types[k]} {n};\n" for n, k in fields)
                + f"}} {name};\n")
    header = ("#include <stdint.h>\ntypedef double hydrosmc_real;\n#define HYDROSMC_OK 0\n"
              + struct("hydrosmc_input", layouts.input) + struct("hydrosmc_params", layouts.params)
              + struct("hydrosmc_state", layouts.state) + struct("hydrosmc_output", layouts.output)
              + "typedef struct {\n  hydrosmc_state state;\n  uint32_t started;\n"
                "  uint32_t last_cycle;\n  uint32_t missed;\n} hydrosmc_controller;\n"
              + "int32_t hydrosmc_step(hydrosmc_controller *ctl, const hydrosmc_input *in, "
                "hydrosmc_output *out);\n"
              + "int32_t hydrosmc_init(hydrosmc_controller *ctl, const hydrosmc_params *p, "
                "hydrosmc_real x);\n"
              + "int32_t hydrosmc_set_params(hydrosmc_controller *ctl, "
                "const hydrosmc_params *p);\n")
    return {"hydrosmc.h": header.encode(),
            "hydrosmc.c": ('#include "hydrosmc.h"\n' + _STUB_STEP).encode()}


def test_a_new_wrapper_field_appears_and_the_cycle_counter_follows_sub_steps(
        monkeypatch, tmp_path, params):
    """A wrapper with a cycle-counter input and a new output (the shape a fault-detecting wrapper
    gives it): both appear in the FMU without an edit to export/, and a step of
    n samples hands the counter + 0 .. n-1 to the n samples."""
    monkeypatch.setitem(FIELD_DOCS, "cycle", "PLC cycle counter")
    monkeypatch.setitem(FIELD_DOCS, "missed", "cycles seen out of order")
    layouts = StructLayouts(input=(("x_p", "real"), ("cycle", "uint32")),
                            params=tuple((n, "real") for n in GAIN_NAMES),
                            state=(("z0", "real"),),
                            output=(("u", "real"), ("missed", "uint32"), ("status", "uint32")))
    truth = make_setup("symbolic").truth
    variables = controller_variables(layouts, params, truth)
    by_name = variables.by_name()
    assert by_name["cycle"].kind == "UInt32" and by_name["cycle"].counter
    assert by_name["missed"].causality == "output"
    spec = ModelSpec(identifier="stub_controller", name="stub", description="stub",
                     sample_time=params.sample_time, variables=variables,
                     sources=_stub_sources(layouts), source_flags=STRICT_FLAGS,
                     hooks=controller_hooks(variables),
                     private="typedef struct {\n  hydrosmc_controller ctl;\n} fmu_private;",
                     includes=("hydrosmc.h",))
    path = write_fmu(spec, 3, tmp_path / "stub.fmu", build_root=tmp_path / "build")
    assert validate_fmu(str(path)) == []
    slave = Slave(path, "stub")
    slave.start()
    tau = params.sample_time
    counter = slave.refs(["cycle"])
    slave.fmu.setUInt32(counter, [100])
    slave.step(0.0, 5 * tau)                     # cycles 100 .. 104
    slave.fmu.setUInt32(counter, [105])
    slave.step(5 * tau, 2 * tau)                 # 105, 106: in order
    assert slave.get_integer("missed") == 0
    slave.fmu.setUInt32(counter, [110])          # 107 .. 109 lost
    slave.step(7 * tau, tau)
    assert slave.get_integer("missed") == 1
    slave.close()


def test_only_the_fmi_functions_leave_the_library(fmus, tmp_path):
    """hydrosmc_* stays private (-fvisibility=hidden): the controllers of two machines
    cannot bind each other's symbols when a master loads both into one process."""
    import shutil
    import subprocess
    import zipfile
    if shutil.which("nm") is None:
        pytest.skip("needs nm (binutils)")
    for (kind, fmi, precision), path in fmus.items():
        with zipfile.ZipFile(path) as archive:
            name = next(n for n in archive.namelist() if n.endswith(".so"))
            library = tmp_path / f"{kind}{fmi}{precision}.so"
            library.write_bytes(archive.read(name))
        listed = subprocess.run(["nm", "-D", "--defined-only", str(library)], check=True,
                                capture_output=True, text=True).stdout.split("\n")
        symbols = [line.split()[-1] for line in listed if line.strip()]
        assert symbols and all(s.startswith(f"fmi{fmi}") for s in symbols), symbols


def test_the_controller_fmu_has_the_cycle_input_and_the_enable_output():
    """The wrapper's cycle counter is a UInt32 input the FMU sub-steps, its drive
    enable an Int32 output (no edit to export/: both come from the layouts)."""
    by_name = controller_spec("double").variables.by_name()
    assert by_name["cycle"].causality == "input" and by_name["cycle"].counter
    assert by_name["enable"].causality == "output" and by_name["enable"].kind == "Int32"


def test_the_plant_fmus_enable_closes_the_load_holding_valve(fmus, experiment_1):
    """The plant FMU's ``enable`` input drives the truth's shut-off valve: with u held
    at 0.5, dropping enable ramps the valve shut over its switching time and the
    piston stops; each sample equals the simulator's step (``composed_step`` while
    the valve is open, ``build_actuated_step`` at the ramp's opening otherwise)."""
    setup = experiment_1[0]
    plant = setup.plant
    step, actuated = composed_step(plant.pieces, plant.truth), build_actuated_step(plant.truth)
    h = plant.truth.sample_time / plant.truth.substeps
    slave = Slave(fmus["plant", 3, "double"], "plant")
    x_p0 = setup.params.stroke / 2
    slave.set_real(slave.refs(["x_p0", "F_load0"]), [x_p0, 0.0])
    inputs = {n for n, v in slave.variables.items() if v.causality == "input"}
    assert {"u", "enable"} <= inputs and slave.variables["enable"].type == "Int32"
    slave.start()
    valve = ShutoffValve(plant.truth)
    x = np.array(equilibrium_state(plant.truth, x_p0, 0.0), dtype=float)
    vr_true = slave.refs([f"{n}_true" for n in TRUTH_STATE_NAMES])
    u, closed_at, speeds = 0.5, 30, []
    for k in range(90):
        enable = int(k < closed_at)
        slave.set_real(slave.refs(["u", "F_load_ref"]), [u, 0.0])
        slave.set_integer("enable", enable)
        slave.step(k * plant.truth.sample_time, plant.truth.sample_time)
        opening = valve(enable)
        x = np.asarray((step(x, u, 0.0, plant.theta, h) if opening == 1.0
                        else actuated(x, u, 0.0, opening, 1.0))).ravel()
        fmu_x = np.array(slave.get_real(vr_true))
        # the same operations in CasADi's evaluator and in the compiled C: rounding only
        np.testing.assert_allclose(fmu_x, x, rtol=1e-9, atol=1e-12, err_msg=f"sample {k}")
        speeds.append(fmu_x[1])
    slave.close()
    moving = speeds[closed_at - 1]
    assert moving > 0.1                              # the open valve drives the piston [m/s]
    assert valve.opening == 0.0
    # the shut valve stops it: what is left after the ramp is the truth's creep,
    # under 0.1 % of the speed it had (0.04 % at the end of this run)
    assert abs(speeds[-1]) < 1e-3 * moving


@pytest.fixture(scope="module")
def identification_run():
    """(setup, inputs, result) of the first 4 s of the friction-id experiment with the
    C controller and estimator (``sim.experiments.run_friction_id``)."""
    setup = make_setup("c")
    spec = replace(experiment_spec("friction-id", setup.params.stroke), duration=4.0)
    time = sample_times(spec.duration, setup.truth.sample_time)
    gains = np.array(setup.gains, dtype=float)
    gains[5:9] = identification_observer_gains(setup.params, np.column_stack(spec.reference(time)))
    result = run_friction_id(setup, gains, spec)
    inputs = loop_inputs(setup, spec, gains, VARIANT_MODES["proposed"])
    return setup, inputs, result


def _identification_signals(inputs, log, identify):
    signals = np.zeros(len(inputs.time), dtype=[
        ("time", float), *((name, float) for name in ("x_p", "p_A", "p_B", "x_d", "dx_d",
                                                      "ddx_d")), (IDENTIFY_INPUT, bool),
        ("cycle", np.int64)])
    signals["time"] = inputs.time
    signals["cycle"] = np.arange(1, len(inputs.time) + 1)   # the PLC's cycle counter
    for i, name in enumerate(("x_p", "p_A", "p_B")):
        signals[name] = log.meas[:, i]
    for i, name in enumerate(("x_d", "dx_d", "ddx_d")):
        signals[name] = log.reference[:, i]
    signals[IDENTIFY_INPUT] = identify
    return signals


def _identification_through_the_wrapper(setup, c_library, inputs, log, identify,
                                        estimator) -> dict:
    """The identification composed in Python from the generated C through ctypes:
    ``hydrosmc_step`` (with its start-up hold and guards) and ``friction_id_step``,
    the friction gains set to the running estimates clipped at zero while
    ``identify`` is true and back to ``inputs.gains`` after it."""
    ctl = c_library.controller(inputs.gains, x_p0=float(inputs.x0[0]))
    step = setup.generated("friction_id_step")
    state = np.zeros(3)
    n = len(inputs.time)
    out = {"u": np.zeros(n), "history": np.zeros((n, 2))}
    for k in range(n):
        if identify[k]:
            gains = np.array(inputs.gains)
            gains[3], gains[4] = max(state[1], 0.0), max(state[2], 0.0)
            ctl.set_params(gains)
        elif k > 0 and identify[k - 1]:
            ctl.set_params(inputs.gains)
        _, result = ctl.step(log.meas[k], log.reference[k], inputs.modes, cycle=k + 1)
        out["u"][k] = result["u"]
        if identify[k]:
            force = float(measured_hydraulic_force(setup.params, log.meas[k]))
            state = np.asarray(step(state, result["v_hat"], force, estimator),
                               dtype=float).ravel()
        out["history"][k] = state[1:3]
    return out


@pytest.mark.parametrize("fmi", [3, 2])
def test_the_controller_fmu_identifies_friction_as_the_simulator_does(
        fmus, identification_run, c_libraries, fmi):
    """On the recorded readings of the simulator's identification run, the FMU
    (wrapper and generated friction_id_step behind the FMI glue) gives, bit for
    bit, the same generated functions composed through ctypes; with
    identify_friction false from 3 s on the estimates hold. The simulator's run
    is the raw law without the wrapper's start-up hold; its estimates at 3 s
    agree to 1 %."""
    setup, inputs, result = identification_run
    log = result.log
    n = len(inputs.time)
    estimator = identifier_gains(setup.params, inputs.reference, IDENTIFICATION_VELOCITY_NOISE)
    start = {"x_p0": result.spec.start_position,
             **dict(zip(GAIN_NAMES, map(float, inputs.gains), strict=True)),
             **{IDENTIFIER_PREFIX + name: float(g)
                for name, g in zip(IDENTIFIER_GAIN_NAMES, estimator, strict=True)}}
    stop_at = int(round(3.0 / setup.params.sample_time))
    identify = np.arange(n) < stop_at
    run = fmpy.simulate_fmu(
        str(fmus["controller", fmi, "double"]), start_time=0.0,
        stop_time=n * setup.params.sample_time,
        input=_identification_signals(inputs, log, identify), start_values=start,
        output=["u", "nu_hat", "F_c0_hat", "status"], output_interval=setup.params.sample_time,
        fmi_type="CoSimulation")
    expected = _identification_through_the_wrapper(setup, c_libraries["double"], inputs, log,
                                                   identify, estimator)
    for column, name in enumerate(("nu_hat", "F_c0_hat")):
        assert np.array_equal(_bits(run[name][1:]), _bits(expected["history"][:, column])), name
        held = np.asarray(run[name][stop_at + 1:])
        assert np.all(held == run[name][stop_at]), name
    assert np.array_equal(_bits(run["u"][1:]), _bits(expected["u"]))
    identified = expected["history"][stop_at - 1]
    assert np.all(identified > 0)
    # the wrapper's start-up hold delays the adaptation by its recovery samples
    # only (0.35 % and 0.11 % apart at 3 s): 1 % says "the same identification"
    assert np.allclose(identified, result.history[stop_at - 1], rtol=0.01)
    assert not np.any(np.asarray(run["status"]) & 0x00FF0000)   # no parameter refused
