# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 6 · The generated C code
#
# `make codegen` turns every `casadi.Function` of the design into a plain C99
# file pair in `generated_c/<precision>/` (no heap, no stdio, only libm;
# intermediate values in a caller-provided work array), plus the PLC-facing
# wrapper `hydrosmc.c` and a manifest with the hashes of the parameters and
# sources. This notebook reviews what is committed there:
#
# * that it is exactly what the current design generates;
# * which functions are emitted, their sizes, operation counts
#   (`Function.n_instructions`, `Function.n_nodes`) and stack use (gcc
#   `-fstack-usage`);
# * that a small generated function, *read back from its C text*, is the same
#   expression as the design's;
# * the generated C (double and single precision) against the symbolic
#   reference along a closed-loop run.
#
# This notebook is the one place that looks at `codegen/` and `cbuild/binding.py`
# (which builds the C with gcc and loads it with ctypes); notebooks 1–5 use
# `design/` only.

# %%
import collections
import re
import subprocess
import tempfile
from pathlib import Path

import casadi as ca
import matplotlib.pyplot as plt
import numpy as np
import sympy as sp
from IPython.display import Markdown, display

from cbuild.binding import load_library, stack_usage
from cbuild.stack import worst_stack
from codegen.manifest import read_manifest
from codegen.project import (
    PREFIX,
    check_project,
    default_out_dir,
    project_functions,
    render_project,
)
from design import build_design, load_params
from design.analysis.symbolic_latex import display_math, function_to_sympy
from design.baseline import discrete_filter_coefficients
from design.controller import (
    CONTROLLER_STATE_NAMES,
    GAIN_NAMES,
    VARIANT_MODES,
    default_gains,
    initial_state,
)
from design.machine import notebook_machine, notebook_params_file
from design.scaling import scaled_motions

params = load_params(notebook_params_file())  # the machine's with HYDROSMC_MACHINE
design = build_design(params)
MACHINE = notebook_machine()      # None: the paper's bench and the committed generated_c/


def generated_folder(precision: str) -> Path:
    """generated_c/<precision>, or the machine's DIR/generated_c/<precision>."""
    return default_out_dir(precision) if MACHINE is None else MACHINE.generated_c(precision)


source_dir = generated_folder("double")
manifest = read_manifest(source_dir)

# %% [markdown]
# ## The committed C is what the design generates now
#
# The folder must match its manifest, and rendering the project in memory
# must reproduce every committed file byte for byte (that is the whole
# staleness check, `codegen.project.check_project`).

# %%
assert check_project(source_dir) == [], check_project(source_dir)
rendered = render_project("double", None if MACHINE is None else MACHINE.params)
committed = {p.name: p.read_bytes() for p in source_dir.iterdir() if p.is_file()}
assert set(rendered) == set(committed), set(rendered) ^ set(committed)
different = [name for name in rendered if rendered[name] != committed[name]]
assert not different, f"regenerate with `make codegen`: {different}"
display(Markdown(f"{len(committed)} files in `{source_dir}`, "
                 f"CasADi {manifest['casadi_version']}, precision {manifest['precision']}; "
                 "all reproduced byte for byte."))

# %% [markdown]
# ## Functions emitted, sizes, operation counts and stack use
#
# * *instructions*: length of the algorithm CasADi generates code from
#   (`n_instructions`, one C statement each, inputs/outputs included);
# * *nodes*: distinct nodes of the expression graph (`n_nodes`);
# * *work*: `sz_w`, the reals of CasADi's own work vector; the C keeps
#   these intermediates in local variables instead (`a00`, `a01`, ...,
#   registers or the function's frame), so it needs no work array;
# * *stack*: bytes of the function's own frame from `gcc -O2 -fstack-usage`
#   (the generated entry point and the helpers it inlines);
# * *text*: machine-code bytes of the object file (`size`, x86-64, for
#   comparison between functions only — a PLC compiler differs).

# %%
functions = {f.name(): f for f in project_functions(design)}
assert set(functions) == set(manifest["functions"])

# a private build with -fstack-usage (removed at the end of the notebook)
build_scratch = tempfile.TemporaryDirectory(prefix="hydrosmc-notebook-")
stack_build = load_library(source_dir, build_dir=Path(build_scratch.name),
                           extra_flags=("-fstack-usage", "-fcallgraph-info=su"))
objects = stack_build.path.parent
frames_by_file = collections.defaultdict(dict)
for location, size, kind in stack_usage(stack_build):       # "file.c:function"
    file_name, c_function = location.rsplit(":", 1)
    frames_by_file[Path(file_name).stem][c_function] = (size, kind)


def stack_bytes(stem):
    """Stack frames [bytes] of every C function in ``stem.c`` (gcc -fstack-usage)."""
    return frames_by_file[stem]


def text_bytes(stem):
    output = subprocess.run(["size", str(objects / f"{stem}.o")], capture_output=True,
                            text=True, check=True).stdout.splitlines()[1]
    return int(output.split()[0])


rows = ["| function | inputs | outputs | instructions | nodes | work [reals] | C lines | "
        "text [bytes] | stack [bytes] |", "|---|---|---|---|---|---|---|---|---|"]
table = {}
for name, function in sorted(functions.items()):
    record = manifest["functions"][name]
    assert record["n_instructions"] == function.n_instructions()   # manifest = design
    assert record["sz_w"] == function.sz_w()
    stem = PREFIX + name
    frames = stack_bytes(stem)
    entry_frame, kind = frames[stem]
    assert kind == "static"                         # no variable-length arrays, no alloca
    c_lines = (source_dir / f"{stem}.c").read_text().count("\n")
    table[name] = dict(instructions=function.n_instructions(), nodes=function.n_nodes(),
                       work=function.sz_w(), lines=c_lines, text=text_bytes(stem),
                       stack=max(size for size, _ in frames.values()))
    ins = ", ".join(f"{function.name_in(i)}[{function.nnz_in(i)}]" for i in range(function.n_in()))
    outs = ", ".join(f"{function.name_out(i)}[{function.nnz_out(i)}]"
                     for i in range(function.n_out()))
    t = table[name]
    rows.append(f"| `{name}` | {ins} | {outs} | {t['instructions']} | {t['nodes']} | "
                f"{t['work']} | {t['lines']} | {t['text']} | {t['stack']} |")
display(Markdown("\n".join(rows)))

# %% [markdown]
# The PLC calls only the wrapper `hydrosmc_step`, which calls
# `hydrosmc_controller_step` (which calls nothing but libm). Its worst-case
# stack is the deepest chain of frames in gcc's call graph
# (`cbuild.stack.worst_stack`). Nothing is static: the wrapper's `.bss` and
# `.data` are empty, all memory is the controller object and the stack.

# %%
deepest = worst_stack(sorted(objects.glob("*.o")), "hydrosmc_step")
worst_stack_bytes = deepest["bytes"]
static_bytes = [int(field) for field in subprocess.run(
    ["size", str(objects / "hydrosmc.o")], capture_output=True, text=True,
    check=True).stdout.splitlines()[1].split()[1:3]]
display(Markdown(f"worst-case stack of one `hydrosmc_step`: {worst_stack_bytes} bytes "
                 f"({' -> '.join(deepest['path'])}); static memory of the wrapper "
                 f"(data + bss): {sum(static_bytes)} bytes"))
assert worst_stack_bytes < 1024      # comfortably inside a PLC task's stack
assert static_bytes == [0, 0]        # re-entrant: no static storage

undefined = set()
for obj in objects.glob("*.o"):
    listing = subprocess.run(["nm", "-u", str(obj)], capture_output=True, text=True, check=True)
    undefined |= {line.split()[-1] for line in listing.stdout.splitlines() if line.strip()}
external = {s for s in undefined if not s.startswith(PREFIX)}
display(Markdown(f"external symbols the objects need: `{sorted(external)}`"))
LIBM = {"sqrt", "pow", "fabs", "fmax", "fmin", "exp", "log", "sin", "cos", "tanh", "floor",
        "ceil", "copysign", "sqrtf", "powf", "fabsf", "fmaxf", "fminf"}
assert external <= LIBM, external - LIBM              # no malloc, no printf: libm only

# %% [markdown]
# ### What the controller step is made of
#
# Opcode histogram of `controller_step`, the function the PLC runs every
# millisecond (read from CasADi's instruction list, the one the C statements
# are printed from).

# %%
op_names = {getattr(ca, n): n[3:].lower() for n in dir(ca) if n.startswith("OP_")}
step = functions["controller_step"]
histogram = collections.Counter(op_names[step.instruction_id(k)]
                                for k in range(step.n_instructions()))
assert sum(histogram.values()) == step.n_instructions()
labels, counts = zip(*histogram.most_common(), strict=True)
fig, ax = plt.subplots(figsize=(8, 3.5))
ax.bar(labels, counts)
ax.set_xlabel("CasADi operation")
ax.set_ylabel("number of instructions [–]")
ax.set_title(f"controller_step: {step.n_instructions()} instructions", fontsize=9)
ax.tick_params(axis="x", rotation=60)
ax.grid(True, axis="y", alpha=0.3)
fig.tight_layout()
plt.show()
# the observer's fractional powers |e0|^(3/4), |e0|^(1/2), |e0|^(1/4) and the
# valve's square roots are the only transcendental operations
assert set(histogram) & {"sin", "cos", "exp", "log", "tan"} == set()

# %% [markdown]
# ## Reading the C back as mathematics
#
# CasADi prints each instruction as one statement on a local variable, e.g.
# `a0=(a0-a1);`. Replaying those statements of a small generated
# function in sympy gives the expression the *C text* computes; it must be
# identical to the design's expression (converted by
# `design.analysis.symbolic_latex.function_to_sympy`, as in notebooks 1–3). Done here
# for the velocity filter (41) and the force reference (16), which use only
# arithmetic.

# %%
def c_body_to_sympy(stem, input_symbols):
    """Replay the assignments of the function ``stem`` in ``stem.c`` with sympy values."""
    text = (source_dir / f"{stem}.c").read_text()
    body = re.search(rf"^int32_t {stem}\(.*?\{{\n(.*?)\n  return 0;\n\}}", text,
                     re.S | re.M).group(1)
    local, result = {}, {}
    for statement in body.splitlines():
        statement = statement.strip()
        if re.fullmatch(r"casadi_real a\d+;|\(void\) \w+;", statement):
            continue                                   # declarations, unused parameters
        read = re.fullmatch(r"a(\d+)=arg\[(\d+)\]\[(\d+)\];", statement)
        write = re.fullmatch(r"res\[(\d+)\]\[(\d+)\]=a(\d+);", statement)
        assign = re.fullmatch(r"a(\d+)=(.*);", statement)
        if read:
            local[int(read[1])] = input_symbols[int(read[2])][int(read[3])]
        elif write:
            result[(int(write[1]), int(write[2]))] = local[int(write[3])]
        elif assign:
            # arithmetic on a<n> and decimal constants only: safe to evaluate
            expression = re.sub(r"a(\d+)", r"local[\1]", assign[2])
            assert re.fullmatch(r"[\slocal\[\]\d.eE+\-*/()]*", expression), statement
            value = eval(expression, {"__builtins__": {}}, {"local": local})
            local[int(assign[1])] = sp.nsimplify(value) if isinstance(value, float) else value
        else:
            raise ValueError(f"{stem}: statement not handled here: {statement}")
    return result


for name in ("velocity_filter", "force_reference"):
    function = functions[name]
    symbols = [[sp.Symbol(function.name_in(i), real=True)] for i in range(function.n_in())]
    from_c = c_body_to_sympy(PREFIX + name, symbols)[(0, 0)]
    from_design = function_to_sympy(function, {function.name_in(i): symbols[i]
                                               for i in range(function.n_in())})
    from_design = from_design[function.name_out(0)][0]
    tex_name = name.replace("_", r"\_")
    display(display_math(from_c, rf"\mathtt{{{tex_name}}}\ \text{{(read from the C)}}"))
    # decimal literals of the C are read back exactly (nsimplify), so compare numerically
    difference = sp.lambdify([s[0] for s in symbols], from_c - from_design)
    rng = np.random.default_rng(6)
    for _ in range(20):
        point = rng.uniform(-1, 1, len(symbols))
        reference = float(function(*point))
        assert abs(difference(*point)) <= 1e-12 * max(1.0, abs(reference))  # printed to 17 digits

# %% [markdown]
# ## Generated C against the symbolic reference, in closed loop
#
# The design-model loop (the design plant behind its valve lag,
# `design.valve_plant_step`) is closed with the *symbolic* default controller
# (`design.controller_step`, CasADi's virtual machine) tracking the reference
# of experiment 2, $x_{p,d} = 0.1\,\mathrm{m} + 0.02\,\mathrm{m}\,\sin(2\pi t)$,
# with its default gains. At every sample the same inputs (measurement,
# reference, controller memory) are also fed to the generated C, compiled in
# double and in single precision, so the differences are those of one step,
# not of diverging trajectories.
#
# In single precision the observer's injection terms dominate the
# difference: $\lceil e_0\rfloor^{p}$ with $p = (n-i)/(n+1) < 1$ is not Lipschitz
# at $e_0 = 0$, so the float rounding $\delta$ of $e_0 = z_0 - x_p$ (about
# $2\varepsilon_\mathrm{float}|x_p|$, $10^{-8}$ m at 0.1 m) can change row $i$ by up to
# $\tau\mu_i 2^{1-p}\delta^{p}$; for $z_3$ ($p = 0$, a sign) that is $2\tau\mu_3$.
# The asserts check every entry against that bound; how much it matters in
# closed loop is measured by the simulator with the float build.

# %%
double_lib = load_library(generated_folder("double"))
float_lib = load_library(generated_folder("float"))
c_double, c_float = double_lib.function("controller_step"), float_lib.function("controller_step")
gains = default_gains(params)
modes = np.array(VARIANT_MODES["proposed"])
samples, tau = 2000, params.sample_time
time = tau * np.arange(samples)
if MACHINE is None:                   # experiment 2's reference
    amplitude, omega, offset = 0.02, 2 * np.pi, 0.1
else:                                 # the machine's scaled sine (design.scaling)
    motion = scaled_motions(params)
    amplitude, omega, offset = (motion.sine_amplitude, 2 * np.pi * motion.sine_frequency_hz,
                                motion.sine_offset)
reference = np.stack([offset + amplitude * np.sin(omega * time),
                      amplitude * omega * np.cos(omega * time),
                      -amplitude * omega ** 2 * np.sin(omega * time)], axis=1)
p_b0 = params.supply_pressure / (1 + params.area_ratio)
x = np.array([offset, 0.0, params.area_ratio * p_b0, p_b0, 0.0, 0.0])   # spool centred
memory = initial_state(params, offset)
log = collections.defaultdict(list)
for k in range(samples):
    meas = np.array([x[0], x[2], x[3]])
    symbolic_out = [np.asarray(v, dtype=float).ravel()
                    for v in design.controller_step(meas, reference[k], memory, gains, modes)]
    for label, c_function in (("double", c_double), ("float", c_float)):
        c_out = [np.asarray(v, dtype=float).ravel()
                 for v in c_function(meas, reference[k], memory, gains, modes)]
        log[f"du_{label}"].append(c_out[0][0] - symbolic_out[0][0])
        log[f"dstate_{label}"].append(c_out[1] - symbolic_out[1])
    u = symbolic_out[0][0]
    log["u"].append(u)
    log["x_p"].append(x[0])
    friction = float(design.friction_model(x[1], params.friction_viscous, params.friction_coulomb))
    x = np.asarray(design.valve_plant_step(x, u, 0.0, friction)).ravel()
    memory = symbolic_out[1]
    log["state"].append(memory)
log = {key: np.array(value) for key, value in log.items()}
# each memory entry (observer z_0..z_3, filter memory) on the scale it takes in the run
memory_scale = np.abs(log["state"]).max(axis=0)

fig, (ax_u, ax_err) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
ax_u.plot(time, log["u"], label="symbolic (CasADi)")
ax_u.plot(time, log["u"] + log["du_float"], ls=":", label="generated C, float")
ax_u.set_ylabel("valve input $u$ [–]")
ax_u.legend(fontsize=8)
floor = 1e-18          # a bitwise-equal sample shows at the floor of the log axis
ax_err.semilogy(time, np.maximum(np.abs(log["du_double"]), floor),
             label="C double − symbolic (0 is drawn at $10^{-18}$)")
ax_err.semilogy(time, np.maximum(np.abs(log["du_float"]), floor), label="C float − symbolic")
ax_err.set_ylabel("$|u_C - u_\\mathrm{symbolic}|$ [–]")
ax_err.set_xlabel("time $t$ [s]")
ax_err.legend(fontsize=8)
for ax in (ax_u, ax_err):
    ax.grid(True, which="both", alpha=0.3)
fig.tight_layout()
plt.show()

worst_du = {label: np.abs(log[f"du_{label}"]).max() for label in ("double", "float")}
worst_memory = {label: np.abs(log[f"dstate_{label}"]).max(axis=0) for label in ("double", "float")}
UNITS = {"z0": "m", "z1": "m/s", "z2": "m/s²", "z3": "m/s³", "filter_x_prev": "m",
         "filter_v_prev": "m/s"}
rows = ["| | $u$ [–] | " + " | ".join(f"`{n}` [{UNITS[n]}]" for n in CONTROLLER_STATE_NAMES) + " |",
        "|---|---|" + "---|" * len(CONTROLLER_STATE_NAMES),
        f"| largest magnitude in the run | {np.abs(log['u']).max():.3g} | "
        + " | ".join(f"{v:.3g}" for v in memory_scale) + " |"]
rows += [f"| largest one-step difference, C {label} | {worst_du[label]:.2e} | "
         + " | ".join(f"{v:.2e}" for v in worst_memory[label]) + " |"
         for label in ("double", "float")]
display(Markdown("\n".join(rows)))
# double: the C performs CasADi's own instruction sequence with the same libm,
# so only a last-bit difference of a libm call could show (none is seen)
assert worst_du["double"] <= 1e-12
assert np.all(worst_memory["double"] <= 1e-12 * memory_scale)
# float: the law (11) is evaluated from identical inputs, so u differs by
# rounding only (~100 float epsilons allowed for the cancellations in (11))
float_eps = float(np.finfo(np.float32).eps)
assert worst_du["float"] <= 100 * float_eps
# observer rows: [e_0]^p with p = (n-i)/(n+1) (Eq. (28), n = 3) is Hoelder, not
# Lipschitz, at 0: an error delta of e_0 changes row i by up to
# tau mu_i 2^(1-p) delta^p; in float delta is about 2 eps |x_p|
delta = 2 * float_eps * np.abs(log["x_p"]).max()
mu_values = gains[[GAIN_NAMES.index(f"mu{i}") for i in range(4)]]
hoelder = [tau * mu_values[i] * 2 ** (1 - (3 - i) / 4) * delta ** ((3 - i) / 4) for i in range(4)]
# filter (41): b0 x_k + b1 x_(k-1) with b1 = -b0 cancels the position to its
# difference, so its rounding, eps |x_p| on each term, enters v scaled by |b0 / a0|
filter_b, filter_a = discrete_filter_coefficients(params)
filter_rounding = 2 * float_eps * np.abs(log["x_p"]).max() * abs(filter_b[0] / filter_a[0])
bounds = (np.array(hoelder + [0.0, filter_rounding])
          + 16 * float_eps * memory_scale)                        # + plain rounding
display(Markdown("bound per memory entry: " + ", ".join(
    f"`{n}` {b:.2e}" for n, b in zip(CONTROLLER_STATE_NAMES, bounds, strict=True))))
assert np.all(worst_memory["float"] <= bounds)

# %%
build_scratch.cleanup()
