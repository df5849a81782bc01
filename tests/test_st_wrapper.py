"""The Structured Text port of the PLC wrapper against ``hydrosmc_step``, on a fault sequence.

``FB_Hydrosmc`` as ``hydrosmc export st`` writes it (``codegen.st.wrapper``)
runs in blark's parse tree (``support.st_oracle``) sample by sample next to the C wrapper through
ctypes, on experiment 1's recorded readings (from 0.9 s: at rest, then the
first motion) with faults injected: the cycle counter wrapping at 2^32, a
repeated cycle, a bridged missed cycle and a second one too soon, a NaN
reading, a pressure out of band, a refused reference jump, a reference
beyond the soft limit (the readings moved near the stroke end), a pressure
offset (chamber A's mass balance, latched), a position jump (latched),
readings that stand still while the valve is commanded (a valve that does
not follow: the mass balances, enable dropped), a refused and an accepted
parameter set, and re-inits that clear the latches. Outputs (``enable``
included), status word and return code must agree bit for bit in double
and float; a change of either wrapper that the other does not follow fails
here. (Slow: the oracle runs about 80 samples a second.)
"""
from __future__ import annotations

import numpy as np
import pytest

from codegen.safety import RETURN_CODES, STATUS_BITS
from codegen.st.project import render_st
from codegen.st.wrapper import WRAPPER_BLOCK, declarations
from codegen.wrapper import CONTROLLER_FIELDS, struct_layouts
from design.controller import GAIN_NAMES, MEAS_NAMES, MODE_NAMES, REF_NAMES, VARIANT_MODES
from sim.experiments import experiment_spec, loop_inputs
from sim.setup import make_setup

pytest.importorskip("blark", reason="needs blark: pip install -e '.[test]'")
from support.st_oracle import Program  # noqa: E402

#: The window of experiment 1 replayed: at rest until 1.5 s, then the sine-squared motion.
START, SAMPLES = 900, 1350
REAL_OUTPUTS = ("u", "v_hat", "F_ext_hat", "F_r_hat", "u_unsat")
#: Samples with an init request (hydrosmc_init at the reading): the start, and
#: after each latched fault and around the segment near the stroke end.
INITS = (0, 300, 400, 450, 560)


@pytest.fixture(scope="module")
def recorded():
    """(gains, modes, readings, references) of experiment 1 in the replayed window."""
    setup = make_setup("c")
    spec = experiment_spec("sine-squared", setup.params.stroke)
    gains = np.array(setup.gains)
    gains[3], gains[4] = setup.params.friction_viscous, setup.params.friction_coulomb
    inputs = loop_inputs(setup, spec, gains, VARIANT_MODES["proposed"])
    log = setup.run(inputs)
    window = slice(START, START + SAMPLES)
    return gains, inputs.modes, log.meas[window].copy(), log.reference[window].copy()


def _with_faults(meas, ref):
    """The recorded sequence with the faults of the module docstring, and the cycle counter."""
    meas, ref = meas.copy(), ref.copy()
    cycles = np.arange(SAMPLES, dtype=np.int64) + (1 << 32) - 50   # wraps at sample 50
    cycles[30:] -= 1                        # TIMING: cycle 30 repeats cycle 29
    cycles[80:] += 1                        # CYCLE_BRIDGED: one missed cycle
    cycles[85:] += 1                        # TIMING: another one sooner than BRIDGE_SPACING
    meas[120, 0] = np.nan                   # SENSOR_NOT_FINITE, POSITION_RANGE
    meas[160, 1] = 9e6                      # PRESSURE_A_RANGE
    ref[200:210, 0] = 0.2                   # REFERENCE: a jump
    meas[250:300, 1] += 2e6                 # MASS_BALANCE_A (latched): p_A 20 bar off
    meas[350:400, 0] += 0.005               # POSITION_JUMP (latched): the reading jumps 5 mm
    meas[450:560, 0] += 0.46 - meas[450, 0]     # near the stroke end, inside the soft limit
    ref[450:560, 0], ref[450:560, 1:] = meas[450:560, 0], 0.0
    ref[500:505, 0] = 0.461                 # REFERENCE: beyond the soft limit (not a jump)
    meas[1300:] = meas[1300]                # the valve does not follow: nothing moves
    return meas, ref, cycles % (1 << 32)


@pytest.mark.slow
@pytest.mark.parametrize("precision", ["double", "float"])
def test_st_wrapper_equals_the_c_wrapper_on_a_fault_sequence(recorded, c_libraries, precision):
    gains, modes, meas, ref = recorded
    meas, ref, cycles = _with_faults(meas, ref)
    files = render_st(precision)          # the exported files, FB_Hydrosmc.st included
    program = Program(*(files[n].decode() for n in files if n.endswith(".st")))
    fb = program.instance(WRAPPER_BLOCK)
    refused_gains = gains.copy()
    refused_gains[0] = -1.0                 # k0 <= 0: hydrosmc_set_params refuses it
    kind = np.float32 if precision == "float" else np.float64
    seen, disabled = set(), 0
    for k in range(SAMPLES):
        x_p0 = float(meas[k, 0])
        if k in INITS:                      # a fresh hydrosmc_init on the C side
            ctl = c_libraries[precision].controller(gains, x_p0=x_p0)
        request = {"init": k in INITS, "set_params": k in (1100, 1200)}
        chosen = refused_gains if k == 1100 else gains
        if k == 1100:
            with pytest.raises(RuntimeError):
                ctl.set_params(refused_gains)
        elif k == 1200:
            ctl.set_params(gains)
        code, out = ctl.step(meas[k], ref[k], modes, cycle=int(cycles[k]))
        fb(x_p0=x_p0, cycle=int(cycles[k]), **request,
           **dict(zip(GAIN_NAMES, chosen, strict=True)),
           **dict(zip(MEAS_NAMES, meas[k], strict=True)),
           **dict(zip(REF_NAMES, ref[k], strict=True)),
           **{n: bool(m) for n, m in zip(MODE_NAMES, modes, strict=True)})
        for name in REAL_OUTPUTS:
            c_value, st_value = kind(out[name]), kind(fb[name][0])
            assert c_value.tobytes() == st_value.tobytes(), (k, name, c_value, st_value)
        assert int(fb["status"][0]) == out["status"], (k, out["status"], int(fb["status"][0]))
        assert int(fb["enable"][0]) == out["enable"], k
        assert int(fb["code"][0]) == code, k
        seen.add(out["status"])
        disabled += out["enable"] == 0
    bits = {name for name, (bit, _, _) in STATUS_BITS.items()
            if any(status >> bit & 1 for status in seen)}
    # the sequence reached every guard it was built for, and the shut-off
    assert {"SENSOR_NOT_FINITE", "POSITION_RANGE", "PRESSURE_A_RANGE", "REFERENCE", "TIMING",
            "CYCLE_BRIDGED", "POSITION_JUMP", "MASS_BALANCE_A", "MASS_BALANCE_B", "RECOVERING",
            "PARAMS_REJECTED"} <= bits
    assert disabled > 0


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
