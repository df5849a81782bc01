"""``hydrosmc export st``: the law and the PLC wrapper as Structured Text, parsed by blark.

The emitted function blocks are parsed by blark (the TwinCAT IEC 61131-3
parser, a tool nobody here wrote); the law is executed over blark's parse
tree by the test oracle ``support.st_oracle`` on 10 000 random inputs plus
edge rows and compared bit for bit with the generated C called through
ctypes (the wrapper ``FB_Hydrosmc``: tests/test_st_wrapper.py).
"""
from __future__ import annotations

import os
import struct
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from codegen.project import initial_state_function
from codegen.st.law import function_block, st_literal
from codegen.st.plcopen import NAMESPACE
from codegen.st.pou import Pou, Variable, st_text
from codegen.st.project import (
    INITIAL_STATE_BLOCK,
    LAW_BLOCK,
    NEXT_STATE_NAMES,
    PLCOPEN_FILE,
    WRAPPER_BLOCK,
    render_st,
    write_st,
)
from codegen.wrapper import STEP_INPUTS, struct_layouts
from design.controller import CONTROLLER_STATE_NAMES, MODE_NAMES
from design.instructions import instructions
from support.codegen import Envelope

blark = pytest.importorskip("blark", reason="needs blark: pip install -e '.[test]'")
etree = pytest.importorskip("lxml.etree", reason="needs lxml: pip install -e '.[test]'")
from support.st_oracle import Program  # noqa: E402  (imports blark)

N_RANDOM = 10_000
LAW_OUTPUTS = ("u", *NEXT_STATE_NAMES, "v_hat", "F_ext_hat", "F_r_hat", "u_unsat")
XHTML = "http://www.w3.org/1999/xhtml"


@pytest.fixture(scope="module", params=("double", "float"))
def exported(request) -> tuple[str, dict[str, bytes]]:
    """(precision, files of ``render_st``) for the paper's parameters."""
    return request.param, render_st(request.param)


def _parses(text: str, name: str) -> None:
    result = blark.parse_source_code(text, fn=name)
    assert result.exception is None, f"blark refused {name}: {result.exception}"
    result.transform()          # the tree the oracle executes


def test_blark_parses_every_emitted_file_and_every_body_of_the_xml(exported):
    precision, files = exported
    st_files = sorted(n for n in files if n.endswith(".st"))
    assert st_files == sorted(f"{name}.st" for name in (INITIAL_STATE_BLOCK, LAW_BLOCK,
                                                        WRAPPER_BLOCK))
    for name in st_files:
        _parses(files[name].decode(), name)
    root = etree.fromstring(files[PLCOPEN_FILE])
    pous = root.findall(f".//{{{NAMESPACE}}}pou")
    assert sorted(p.get("name") for p in pous) == sorted(n[:-3] for n in st_files)
    for pou in pous:
        body = pou.find(f"{{{NAMESPACE}}}body/{{{NAMESPACE}}}ST/{{{XHTML}}}p").text
        # the XML's body is exactly the .st file's statement part
        assert body in files[f"{pou.get('name')}.st"].decode()
        _parses(f"FUNCTION_BLOCK Body\n{body}\nEND_FUNCTION_BLOCK\n", pou.get("name"))


def test_the_xml_declares_what_the_st_declares(exported):
    precision, files = exported
    real = "LREAL" if precision == "double" else "REAL"
    root = etree.fromstring(files[PLCOPEN_FILE])
    law = next(p for p in root.iter(f"{{{NAMESPACE}}}pou") if p.get("name") == LAW_BLOCK)
    inputs = law.find(f".//{{{NAMESPACE}}}inputVars")
    declared = {v.get("name"): v.find(f"{{{NAMESPACE}}}type")[0].tag.split("}")[1]
                for v in inputs.iter(f"{{{NAMESPACE}}}variable")}
    expected = {n: "BOOL" if n in MODE_NAMES else real
                for _, (_, names) in STEP_INPUTS.items() for n in names}
    assert declared == expected
    outputs = [v.get("name") for v in law.find(f".//{{{NAMESPACE}}}outputVars")]
    assert outputs == list(LAW_OUTPUTS)


def test_the_xml_declares_the_wrappers_interface(exported, design):
    precision, files = exported
    root = etree.fromstring(files[PLCOPEN_FILE])
    pou = next(p for p in root.iter(f"{{{NAMESPACE}}}pou") if p.get("name") == WRAPPER_BLOCK)

    def declared(tag):
        return {v.get("name"): v.find(f"{{{NAMESPACE}}}type")[0].tag.split("}")[1]
                for v in pou.find(f".//{{{NAMESPACE}}}{tag}").iter(f"{{{NAMESPACE}}}variable")}

    layouts = struct_layouts(design.controller_step.name_out())
    inputs, outputs = declared("inputVars"), declared("outputVars")
    assert {n for n, _ in layouts.input} <= set(inputs)
    assert inputs["cycle"] == "UDINT"       # wraps modulo 2^32 like the C's uint32_t
    assert [n for n in outputs if n in dict(layouts.output)] == [n for n, _ in layouts.output]
    assert (outputs["enable"], outputs["status"]) == ("BOOL", "DWORD")
    assert outputs["u"] == ("LREAL" if precision == "double" else "REAL")


def test_export_is_byte_identical_on_every_run(tmp_path):
    first, second = write_st(tmp_path / "a", "float"), write_st(tmp_path / "b", "float")
    names = sorted(p.name for p in first.iterdir())
    assert names == sorted(p.name for p in second.iterdir())
    for name in names:
        assert (first / name).read_bytes() == (second / name).read_bytes(), name
    # and the folder is one the exporter owns: writing into it again is accepted
    write_st(first, "float")


def _law_rows(design, seed: int) -> list[np.ndarray]:
    """10 000 random inputs of controller_step and the edge rows the C cross-check uses
    (observer error sigma = 0, chamber pressures at and next to tank and supply)."""
    function = design.controller_step
    env = Envelope(np.random.default_rng(seed))
    meas, ref, state, gains, modes = env.inputs(function, N_RANDOM)
    sigma_zero = state[:500].copy()
    sigma_zero[:, 0] = meas[:500, 0]
    rails = []
    for rail in (design.params.tank_pressure, design.params.supply_pressure):
        rails += [rail, np.nextafter(rail, -np.inf), np.nextafter(rail, np.inf), rail - 1.0]
    pressure = meas[:len(rails) ** 2].copy()
    pressure[:, 1:3] = [(a, b) for a in rails for b in rails]
    k = len(pressure)
    return [np.vstack(parts) for parts in (
        (meas, meas[:500], pressure), (ref, ref[:500], ref[:k]),
        (state, sigma_zero, state[:k]), (gains, gains[:500], gains[:k]),
        (modes, modes[:500], modes[:k]))]


def _bits(values, precision):
    kind = (np.float32, np.uint32) if precision == "float" else (np.float64, np.uint64)
    return np.asarray(values, dtype=np.float64).astype(kind[0]).view(kind[1])


@pytest.fixture(scope="module")
def law_case(exported, design, c_libraries):
    """(precision, parsed law, input rows, the C's outputs on them)."""
    precision, files = exported
    rows = _law_rows(design, seed=16)
    if precision == "float":
        rows = [a.astype(np.float32).astype(np.float64) for a in rows]
    expected = np.column_stack(
        c_libraries[precision].function("controller_step").evaluate_many(*rows))
    return precision, Program(files[f"{LAW_BLOCK}.st"].decode()), rows, expected


@pytest.mark.parametrize("ties", ["first", "second"])
def test_the_st_law_computes_the_c_bits_on_10000_inputs(law_case, ties):
    """Bit-identical, not close: the same IEEE operations in the same order. Both
    tie rules of MIN/MAX (which IEC 61131-3 leaves open) give the C's bits."""
    precision, program, rows, expected = law_case
    assert np.isfinite(expected).all()
    program.ties = ties
    law = program.instance(LAW_BLOCK, rows=len(rows[0]))
    inputs = {}
    for block, (_, (_, names)) in zip(rows, STEP_INPUTS.items(), strict=True):
        for j, name in enumerate(names):
            inputs[name] = block[:, j] != 0 if name in MODE_NAMES else block[:, j]
    law(**inputs)
    computed = np.column_stack([law[name] for name in LAW_OUTPUTS])
    differ = _bits(computed, precision) != _bits(expected, precision)
    assert not differ.any(), (f"{int(differ.any(axis=1).sum())} of {len(computed)} rows differ, "
                              f"outputs {np.array(LAW_OUTPUTS)[differ.any(axis=0)]}")


def test_the_st_initial_state_is_the_c_one(exported, c_libraries):
    precision, files = exported
    x_p0 = np.random.default_rng(3).uniform(-0.01, 0.5, 1000)
    if precision == "float":
        x_p0 = x_p0.astype(np.float32).astype(np.float64)
    expected = c_libraries[precision].function("controller_initial_state").evaluate_many(
        x_p0[:, None])[0]
    block = Program(files[f"{INITIAL_STATE_BLOCK}.st"].decode()).instance(
        INITIAL_STATE_BLOCK, rows=len(x_p0))
    block(x_p0=x_p0)
    computed = np.column_stack([block[name] for name in CONTROLLER_STATE_NAMES])
    assert (_bits(computed, precision) == _bits(expected, precision)).all()


def test_literals_read_back_exactly_and_have_digits_on_both_sides():
    rng = np.random.default_rng(5)
    values = np.concatenate([rng.standard_normal(2000) * 10.0 ** rng.integers(-30, 30, 2000),
                             [0.0, 1.0, -1.0, 5e-324, 1e300, 0.1, 3.0]])
    for value in values:
        text = st_literal(float(value), "double")
        assert float(text) == value and "E" not in text.split(".")[0] and "." in text
        mantissa = text.split("E")[0]
        assert mantissa.lstrip("-")[0].isdigit() and mantissa[-1].isdigit(), text
        single = struct.unpack("<f", struct.pack("<f", float(value)))[0] if abs(value) < 3e38 \
            else None
        if single is not None:
            assert np.float32(float(st_literal(float(value), "float"))) == np.float32(single)
    with pytest.raises(ValueError, match="non-finite"):
        st_literal(float("nan"), "double")


def test_operations_outside_the_standard_functions_are_refused_by_name():
    x = ca.SX.sym("x")
    for expression, opcode in ((ca.exp(x), "EXP"), (x ** x, "POW")):
        algorithm = instructions(ca.Function("f", [x], [expression], ["x"], ["y"]))
        with pytest.raises(NotImplementedError, match=f"OP_{opcode}"):
            function_block(algorithm, "FB_F", "double", {}, {}, "test")


def test_names_that_clash_in_structured_text_are_refused():
    with pytest.raises(ValueError, match="ignore case"):
        Pou("FB_X", "x", (("VAR_INPUT", (Variable("p_a", "LREAL"), Variable("P_A", "LREAL"))),),
            ())
    with pytest.raises(ValueError, match="identifier"):
        Pou("FB_X", "x", (("VAR_INPUT", (Variable("MAX", "LREAL"),)),), ())
    assert "(* a * ) b *)" in st_text(Pou("FB_X", "a *) b", (), ()))


def test_every_instruction_is_one_statement(params):
    function = initial_state_function(params)
    pou = function_block(instructions(function), "FB_I", "double",
                         {"state": CONTROLLER_STATE_NAMES}, {}, "test")
    assert len(pou.body) == function.n_instructions()


@pytest.mark.skipif("HYDROSMC_TC6_XSD" not in os.environ,
                    reason="set HYDROSMC_TC6_XSD to the PLCopen TC6 XML v2.01 schema "
                           "(tc6_xml_v201.xsd, from plcopen.org) to validate against it")
def test_the_xml_is_valid_against_the_tc6_schema(exported):
    _, files = exported
    schema = etree.XMLSchema(etree.parse(str(Path(os.environ["HYDROSMC_TC6_XSD"]))))
    document = etree.fromstring(files[PLCOPEN_FILE])
    assert schema.validate(document), schema.error_log
