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

from cbuild.compiler import STRICT_FLAGS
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
from sim.closed_loop import sample_times
from sim.experiments import experiment_spec, loop_inputs, run_friction_id
from sim.friction_id import identification_observer_gains, identifier_gains
from sim.metrics import run_metrics
from sim.setup import make_setup

fmpy = pytest.importorskip("fmpy", reason="needs FMPy: pip install -e '.[test]'")
from fmpy.validation import validate_fmu  # noqa: E402

REAL_OUTPUTS = ("u", "v_hat", "F_ext_hat", "F_r_hat", "u_unsat")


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
                                                     "ddx_d"))])
    signals["time"] = inputs.time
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
    if precision == "double":           # the wrapper adds nothing to a healthy run
        assert np.array_equal(_bits(expected["u"]), _bits(log.u))


@pytest.mark.parametrize("fmi", [3, 2])
@pytest.mark.parametrize("ordering", ["gauss-seidel", "jacobi"])
def test_two_fmus_in_fmpy_reproduce_experiment_1(fmus, experiment_1, fmi, ordering):
    """Gauss-Seidel (controller first) is the design's loop; Jacobi is the loop
    with a one-sample computation delay. Each equals the C loop bit for bit."""
    setup, spec, inputs, log = experiment_1
    if ordering == "jacobi":
        inputs = loop_inputs(setup, spec, inputs.gains, inputs.modes, computation_delay=True)
        log = setup.run(inputs)
    run = closed_loop(fmus["controller", fmi, "double"], fmus["plant", fmi, "double"], inputs,
                      sensor_noise(setup.plant, len(inputs.time)), setup.truth.sample_time,
                      ordering)
    assert np.array_equal(_bits(run.log.x_truth), _bits(log.x_truth))
    assert np.array_equal(_bits(run.log.u_applied), _bits(log.u_applied))
    ours = run_metrics(run.log, spec.evaluation_start, setup.params.stroke)
    theirs = run_metrics(log, spec.evaluation_start, setup.params.stroke)
    assert ours == theirs
    if ordering == "gauss-seidel":      # README's experiment 1 with the file's friction
        assert ours["rms_error_m"] < 2.5e-3 and not run.status.any()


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
                                                      "ddx_d")), (IDENTIFY_INPUT, bool)])
    signals["time"] = inputs.time
    for i, name in enumerate(("x_p", "p_A", "p_B")):
        signals[name] = log.meas[:, i]
    for i, name in enumerate(("x_d", "dx_d", "ddx_d")):
        signals[name] = log.reference[:, i]
    signals[IDENTIFY_INPUT] = identify
    return signals


@pytest.mark.parametrize("fmi", [3, 2])
def test_the_controller_fmu_identifies_friction_as_the_simulator_does(
        fmus, identification_run, fmi):
    """On the recorded readings of the identification run, the FMU's estimator
    (the generated friction_id_step behind the same wrapper) gives the run's
    (nu_hat, F_c0_hat) and valve command bit for bit; with identify_friction
    false from 3 s on the estimates hold."""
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
    for column, name in enumerate(("nu_hat", "F_c0_hat")):
        assert np.array_equal(_bits(run[name][1:stop_at + 1]),
                              _bits(result.history[:stop_at, column])), name
        held = np.asarray(run[name][stop_at + 1:])
        assert np.all(held == run[name][stop_at]), name
    assert np.array_equal(_bits(run["u"][1:stop_at + 1]), _bits(log.u[:stop_at]))
    assert result.history[stop_at - 1, 0] > 0 and result.history[stop_at - 1, 1] > 0
    assert not np.any(np.asarray(run["status"]) & 0x00FF0000)   # no parameter refused
