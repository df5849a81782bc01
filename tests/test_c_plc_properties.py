"""PLC-style properties of the committed generated C, each a test.

Strict compilation, libm-only undefined symbols, no heap or stdio, stack use
per function, honest single precision; plus the build layer's behaviour
(compiler errors shown, stale code refused).
"""
from __future__ import annotations

import re
import shutil
import subprocess

import casadi as ca
import pytest

from cbuild import binding, compiler
from cbuild.stack import worst_stack
from codegen.emit import emit_sources, generate
from codegen.floatmode import check_single_precision
from codegen.project import FILE_LIST
from support.codegen import PRECISIONS, committed_dir, object_dir

STACK_LIMIT_BYTES = 1024
FORBIDDEN = re.compile(r"\b(malloc|calloc|realloc|free|printf|fprintf|sprintf|puts|stdio\.h)\b")


def _libm_symbols() -> set[str]:
    """Symbols the installed libm defines (dynamic symbol table)."""
    path = subprocess.run([compiler.CC, "-print-file-name=libm.so.6"], capture_output=True,
                          text=True, check=True).stdout.strip()
    listing = subprocess.run(["nm", "-D", "--defined-only", path], capture_output=True,
                             text=True, check=True).stdout
    return {line.split()[-1].split("@")[0] for line in listing.splitlines() if line.strip()}


def _nm(args: list[str]) -> set[str]:
    out = subprocess.run(["nm", *args], capture_output=True, text=True, check=True).stdout
    return {line.split()[-1] for line in out.splitlines()
            if line.strip() and not line.endswith(":")}


@pytest.mark.parametrize("precision", PRECISIONS)
def test_every_unit_compiles_with_the_strict_flags(precision, c_libraries):
    """Each .c compiled alone with the strict flags (warnings are errors) and
    the embedded checks (prototypes, no real equality, no value- or
    sign-changing conversion), no relaxation at all."""
    source_dir = committed_dir(precision)
    for source in sorted(source_dir.glob("*.c")):
        flags = compiler.unit_flags(source, precision)
        assert [f for f in flags if f.startswith("-Wno-")] == []
        for required in ("-std=c99", "-O2", "-Wall", "-Wextra", "-Wpedantic", "-Werror",
                         "-Wshadow", "-Wmissing-prototypes", "-Wfloat-equal", "-Wconversion",
                         "-Wsign-conversion"):
            assert required in flags
    objects = sorted(object_dir(c_libraries[precision]).glob("*.o"))
    assert {o.stem for o in objects} == {s.stem for s in source_dir.glob("*.c")}


@pytest.mark.parametrize("precision", PRECISIONS)
def test_undefined_symbols_are_libm_only(precision, c_libraries):
    """``nm -u`` of every object lists libm symbols only (or, for the wrapper,
    functions defined by the other generated objects)."""
    objects = sorted(object_dir(c_libraries[precision]).glob("*.o"))
    defined = _nm(["--defined-only", "-g", *map(str, objects)])
    libm = _libm_symbols()
    math_calls = set()
    for obj in objects:
        undefined = _nm(["-u", str(obj)])
        foreign = undefined - libm - defined
        assert not foreign, f"{obj.name} needs {sorted(foreign)}"
        math_calls |= undefined & libm
    assert math_calls, "expected some libm calls (sqrt, pow ...)"
    if precision == "float":
        assert all(name.endswith("f") for name in math_calls), sorted(math_calls)


@pytest.mark.parametrize("precision", PRECISIONS)
def test_no_heap_no_stdio_in_generated_files(precision):
    """No malloc/calloc/free/printf/stdio.h anywhere in generated_c/ (comments included)."""
    files = [p for p in committed_dir(precision).iterdir() if p.suffix in (".c", ".h")]
    assert files
    for path in files:
        hits = FORBIDDEN.findall(path.read_text(encoding="utf-8"))
        assert not hits, f"{path.name}: {sorted(set(hits))}"


@pytest.mark.parametrize("precision", PRECISIONS)
def test_stack_use_per_function_at_most_1_KiB(precision, c_libraries):
    """-fstack-usage of every function <= 1 KiB, and only static (bounded) frames."""
    rows = []
    for su in sorted(object_dir(c_libraries[precision]).glob("*.su")):
        for line in su.read_text().splitlines():
            location, size, kind = line.rsplit("\t", 2)
            rows.append((location, int(size), kind))
    assert len(rows) > 20
    assert all(kind == "static" for _, _, kind in rows), [r for r in rows if r[2] != "static"]
    worst = max(rows, key=lambda row: row[1])
    assert worst[1] <= STACK_LIMIT_BYTES, f"{worst[0]} uses {worst[1]} bytes of stack"


@pytest.mark.parametrize("precision", PRECISIONS)
def test_every_symbol_of_every_unit_carries_the_prefix(precision, tmp_path):
    """Built at -O0 (no helper inlined), every symbol an object defines,
    local ones included, starts with hydrosmc_: the units link together and
    their helpers are unique by name (MISRA 5.9)."""
    source_dir = committed_dir(precision)
    units = [compiler.Unit(s, (*compiler.unit_flags(s, precision), "-O0"), (source_dir,))
             for s in sorted(source_dir.glob("*.c"))]
    objects = compiler.compile_units(units, tmp_path, position_independent=False)
    for obj in objects:
        listing = subprocess.run(["nm", "--defined-only", str(obj)], capture_output=True,
                                 text=True, check=True).stdout.split("\n")
        names = [line.split()[-1] for line in listing if line.strip()]
        assert names and all(n.startswith("hydrosmc_") for n in names), (obj.name, names)


@pytest.mark.parametrize("precision", PRECISIONS)
def test_the_listed_files_alone_build_a_controller(precision, tmp_path):
    """The files of FILES, copied alone, compile with the strict flags and
    link with libm into a program that initializes and steps a controller
    through its start-up hold:
    the list is all a PLC project needs."""
    source_dir = committed_dir(precision)
    names = (source_dir / FILE_LIST).read_text().split()
    assert names[:2] == ["hydrosmc.h", "hydrosmc.c"] and len(names) == 6
    for name in names:
        shutil.copy(source_dir / name, tmp_path / name)
    (tmp_path / "main.c").write_text(
        '#include "hydrosmc.h"\nint main(void);\nint main(void) {\n'
        "  hydrosmc_controller ctl;\n  hydrosmc_input in = {0};\n  hydrosmc_output out;\n"
        "  if (hydrosmc_init(&ctl, 0, 0.1f) != HYDROSMC_OK) return 1;\n"
        "  unsigned k;\n  int code = HYDROSMC_OK;\n"
        "  in.x_p = 0.1f; in.p_A = 3.0e6f; in.p_B = 3.0e6f; in.x_d = 0.1f;\n"
        # the start-up hold (RECOVERING for the recovery samples), then control
        "  for (k = 0u; k <= HYDROSMC_RECOVERY_SAMPLES; ++k) {\n"
        "    in.cycle = k;\n    code = hydrosmc_step(&ctl, &in, &out);\n  }\n"
        "  return code == HYDROSMC_OK ? 0 : 2;\n}\n")
    sources = [tmp_path / n for n in names if n.endswith(".c")] + [tmp_path / "main.c"]
    units = [compiler.Unit(s, compiler.unit_flags(s, precision), (tmp_path,)) for s in sources]
    program = compiler.link_executable(compiler.compile_units(units, tmp_path), tmp_path / "main")
    assert subprocess.run([str(program)], check=False).returncode == 0


@pytest.mark.parametrize("precision", PRECISIONS)
def test_worst_case_stack_of_one_step(precision, c_libraries):
    """The deepest chain from hydrosmc_step through gcc's call graph (frames
    summed, libm's excluded) stays within 1 KiB and is at least the chain
    through the controller step; every frame is static."""
    objects = sorted(object_dir(c_libraries[precision]).glob("*.o"))
    worst = worst_stack(objects, "hydrosmc_step")
    step = worst_stack(objects, "hydrosmc_controller_step")
    assert worst["all_static"] and worst["path"][0] == "hydrosmc_step"
    assert worst["bytes"] == sum(worst["frames"].values()) <= STACK_LIMIT_BYTES
    assert worst["bytes"] > step["bytes"] > 0


def test_float_build_has_no_double_arithmetic():
    """Static check of every float file, and proof that the check can fail: the
    double build and CasADi's own float output (typedef only) both trip it."""
    for path in committed_dir("float").iterdir():
        if path.suffix in (".c", ".h"):
            assert check_single_precision(path.read_text(encoding="utf-8")) == [], path.name
    assert check_single_precision((committed_dir("double") / "hydrosmc_controller_step.c")
                                  .read_text(encoding="utf-8"))


def test_casadi_float_output_alone_fails_the_float_flags(tmp_path):
    """CasADi's casadi_real=float output (without codegen.floatmode) does not
    compile under -Wdouble-promotion -Wfloat-conversion -Werror; ours does
    (the float build above). So the flags really test single precision."""
    x = ca.SX.sym("x")
    function = ca.Function("root_scale", [x], [0.1 * ca.sqrt(x)], ["x"], ["y"])
    generator = ca.CodeGenerator("raw_float.c", {"casadi_real": "float", "with_header": True})
    generator.add(function)
    generator.generate(str(tmp_path) + "/")
    command = [compiler.CC, *compiler.unit_flags(tmp_path / "raw_float.c", "float"), "-c",
               str(tmp_path / "raw_float.c"), "-o", str(tmp_path / "raw.o")]
    with pytest.raises(compiler.CompileError, match="double"):
        compiler.run_compiler(command)
    ours = emit_sources([function], precision="float")
    (tmp_path / "root_scale.c").write_bytes(ours["root_scale.c"])
    (tmp_path / "root_scale.h").write_bytes(ours["root_scale.h"])
    flags = compiler.unit_flags(tmp_path / "root_scale.c", "float")
    compiler.run_compiler([compiler.CC, *flags, "-c",
                       str(tmp_path / "root_scale.c"), "-o", str(tmp_path / "ours.o")])


def test_compiler_failure_shows_the_compiler_message(tmp_path):
    """A failing gcc raises CompileError with the command, exit status and gcc's message."""
    x = ca.SX.sym("x")
    broken = b"int broken(void) { return undeclared_name; }\n"
    generate([ca.Function("twice", [x], [2 * x])], tmp_path / "gen",
             extra_files={"broken.c": broken})
    with pytest.raises(compiler.CompileError) as failure:
        binding.build_library(tmp_path / "gen", tmp_path / "build")
    message = str(failure.value)
    assert "broken.c" in message and "undeclared_name" in message and "status 1" in message
    assert not list((tmp_path / "build").glob("*/*.so"))     # nothing half-built left


def test_stale_generated_code_is_refused(tmp_path):
    """A changed source or a hand-edited generated file: cbuild refuses to build,
    and the message says to run `make codegen`."""
    spec = tmp_path / "spec.txt"
    spec.write_text("gain = 2\n")
    x = ca.SX.sym("x")
    folder = tmp_path / "gen"
    generate([ca.Function("twice", [x], [2 * x], ["x"], ["y"])], folder, prefix="t_",
             sources={"spec": [spec]})
    library = binding.load_library(folder, build_dir=tmp_path / "build")
    assert library.function("twice")(3.0)[0] == 6.0
    spec.write_text("gain = 3\n")
    with pytest.raises(binding.StaleCodeError, match="make codegen"):
        binding.load_library(folder, build_dir=tmp_path / "build")
    spec.write_text("gain = 2\n")
    source = folder / "t_twice.c"
    source.write_text(source.read_text() + "/* hand edit */\n")
    with pytest.raises(binding.StaleCodeError, match="t_twice.c was modified"):
        binding.build_library(folder, tmp_path / "build")


def test_work_arrays_come_from_the_manifest(c_libraries):
    """cbuild.binding sizes each function's arrays from the manifest (CasADi's
    sz_w etc.); the body keeps its intermediates in locals, so the header's
    SZ_W, what the C really needs, is 0 for the controller step."""
    library = c_libraries["double"]
    header = (committed_dir("double") / "hydrosmc_controller_step.h").read_text()
    record = library.manifest["functions"]["controller_step"]
    macro = int(re.search(r"hydrosmc_controller_step_SZ_W (\d+)", header).group(1))
    function = library.function("controller_step")
    assert len(function._w) == max(record["sz_w"], 1) and macro == 0


@pytest.mark.parametrize("precision", PRECISIONS)
def test_no_recursion_in_the_call_graph(precision, c_libraries):
    """gcc's call graph (-fcallgraph-info) of all objects has no cycle, so the
    stack use is bounded by the sum of the frames along the longest chain."""
    edges: dict[str, set[str]] = {}
    pattern = re.compile(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"')
    files = sorted(object_dir(c_libraries[precision]).glob("*.ci"))
    assert files
    for ci in files:
        for source, target in pattern.findall(ci.read_text()):
            edges.setdefault(source, set()).add(target)
    reached, frontier = set(), ["hydrosmc_step"]
    while frontier:
        node = frontier.pop()
        if node not in reached:
            reached.add(node)
            frontier.extend(edges.get(node, ()))
    assert "hydrosmc_controller_step" in reached      # directly or through a static helper
    visiting, done = set(), set()

    def visit(node, path):
        assert node not in visiting, f"recursion: {' -> '.join(path + [node])}"
        if node in done:
            return
        visiting.add(node)
        for target in edges.get(node, ()):
            visit(target, path + [node])
        visiting.discard(node)
        done.add(node)
    for node in list(edges):
        visit(node, [])
