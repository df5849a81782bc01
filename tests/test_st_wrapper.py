"""The Structured Text port of the PLC wrapper against ``hydrosmc_step``, on a fault sequence.

``FB_Hydrosmc`` (``codegen.st.wrapper``, not exported yet: it follows the C
wrapper as it stands) runs in blark's parse tree
(``support.st_oracle``) sample by sample next to the C wrapper through
ctypes, on experiment 1's recorded readings with faults injected: a NaN
reading, a pressure out of band, a bad reference, a position jump, an
infinite pressure, a frozen reading, a refused and an accepted parameter
set. Outputs, status word and return code must agree bit for bit; a change
of either wrapper that the other does not follow fails here. (Slow: the
oracle runs about 80 samples a second.)
"""
from __future__ import annotations

import numpy as np
import pytest

from codegen.safety import RETURN_CODES, STATUS_BITS
from codegen.st.pou import st_text
from codegen.st.project import render_st
from codegen.st.wrapper import WRAPPER_BLOCK, declarations, wrapper_block
from codegen.wrapper import CONTROLLER_FIELDS, struct_layouts
from design.controller import GAIN_NAMES, MEAS_NAMES, MODE_NAMES, REF_NAMES, VARIANT_MODES
from sim.experiments import experiment_spec, loop_inputs
from sim.setup import make_setup

pytest.importorskip("blark", reason="needs blark: pip install -e '.[test]'")
from support.st_oracle import Program  # noqa: E402

SAMPLES = 1600
REAL_OUTPUTS = ("u", "v_hat", "F_ext_hat", "F_r_hat", "u_unsat")


@pytest.fixture(scope="module")
def recorded():
    """(x_p0, gains, modes, readings, references) of experiment 1, first SAMPLES samples."""
    setup = make_setup("c")
    spec = experiment_spec("sine-squared", setup.params.stroke)
    gains = np.array(setup.gains)
    gains[3], gains[4] = setup.params.friction_viscous, setup.params.friction_coulomb
    inputs = loop_inputs(setup, spec, gains, VARIANT_MODES["proposed"])
    log = setup.run(inputs)
    return (spec.start_position, gains, inputs.modes, log.meas[:SAMPLES].copy(),
            log.reference[:SAMPLES].copy())


def _with_faults(meas, ref):
    """The recorded sequence with one fault of each kind the guards detect."""
    meas, ref = meas.copy(), ref.copy()
    meas[200, 0] = np.nan                   # SENSOR_NOT_FINITE
    meas[201, 0] = np.nan
    meas[400, 1] = 9e6                      # PRESSURE_A_RANGE
    ref[600, 0] = 5.0                       # REFERENCE (not latching)
    meas[800:, 0] += 0.005                  # POSITION_JUMP: the reading jumps 5 mm
    meas[1000, 2] = np.inf                  # PRESSURE_B_RANGE and SENSOR_NOT_FINITE
    meas[1300:1600, 0] = meas[1300, 0]      # POSITION_FROZEN: the reading stands still
    ref[1300:1600, 0] += 0.03               # while the controller opens the valve
    return meas, ref


@pytest.mark.slow
@pytest.mark.parametrize("precision", ["double", "float"])
def test_st_wrapper_equals_the_c_wrapper_on_a_fault_sequence(recorded, c_libraries, params,
                                                             design, precision):
    x_p0, gains, modes, meas, ref = recorded
    meas, ref = _with_faults(meas, ref)
    layouts = struct_layouts(design.controller_step.name_out())
    files = render_st(precision)
    wrapper = st_text(wrapper_block(layouts, params, precision, "test"))
    program = Program(*(files[n].decode() for n in files if n.endswith(".st")), wrapper)
    fb = program.instance(WRAPPER_BLOCK)
    ctl = c_libraries[precision].controller(gains, x_p0=x_p0)
    refused_gains = gains.copy()
    refused_gains[0] = -1.0                 # k0 <= 0: hydrosmc_set_params refuses it
    seen = set()
    for k in range(SAMPLES):
        request = {"init": k == 0, "set_params": k in (1100, 1200)}
        chosen = refused_gains if k == 1100 else gains
        if k == 1100:
            with pytest.raises(RuntimeError):
                ctl.set_params(refused_gains)
        elif k == 1200:
            ctl.set_params(gains)
        code, out = ctl.step(meas[k], ref[k], modes)
        fb(x_p0=x_p0, **request, **dict(zip(GAIN_NAMES, chosen, strict=True)),
           **dict(zip(MEAS_NAMES, meas[k], strict=True)),
           **dict(zip(REF_NAMES, ref[k], strict=True)),
           **{n: bool(m) for n, m in zip(MODE_NAMES, modes, strict=True)})
        kind = np.float32 if precision == "float" else np.float64
        for name in REAL_OUTPUTS:
            c_value, st_value = kind(out[name]), kind(fb[name][0])
            assert c_value.tobytes() == st_value.tobytes(), (k, name, c_value, st_value)
        assert int(fb["status"][0]) == out["status"], (k, out["status"], int(fb["status"][0]))
        assert int(fb["code"][0]) == code, k
        seen.add(out["status"])
    bits = {name for name, (bit, _, _) in STATUS_BITS.items()
            if any(status >> bit & 1 for status in seen)}
    # the sequence reached every guard it was built for
    assert {"SENSOR_NOT_FINITE", "PRESSURE_A_RANGE", "PRESSURE_B_RANGE", "REFERENCE",
            "POSITION_JUMP", "POSITION_FROZEN", "RECOVERING", "PARAMS_REJECTED"} <= bits


def test_declarations_follow_the_wrapper_layouts(params, design):
    layouts = struct_layouts(design.controller_step.name_out())
    sections = dict(declarations(layouts, params, "double"))
    inputs = [v.name for v in sections["VAR_INPUT"]]
    assert inputs == ["init", "set_params", "x_p0", *(n for n, _ in layouts.input),
                      *(n for n, _ in layouts.params)]
    outputs = [v.name for v in sections["VAR_OUTPUT"]]
    assert outputs == [*(n for n, _ in layouts.output), "code", "init_code", "set_code"]
    memory = {v.name for v in sections["VAR"]}
    for name, kind, _ in CONTROLLER_FIELDS:
        if kind in ("params", "state"):
            fields = layouts.params if kind == "params" else layouts.state
            assert {("p_" if kind == "params" else "s_") + n for n, _ in fields} <= memory
        elif name != "params_check":
            assert name in memory
    constants = {v.name: v.initial for v in sections["VAR CONSTANT"]}
    assert all(constants[name] == str(value) for name, (value, _) in RETURN_CODES.items())
