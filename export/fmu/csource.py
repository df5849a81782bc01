"""The per-FMU C: variable table, start values and the model hooks.

The generic FMI glue (``export/templates/fmu_fmi3.c``, ``fmu_fmi2.c``) is
the same for every FMU; what differs is rendered here from the variable list:

* ``fmu_vars.h``: the token, the sample time, the counts per type, the
  model's private state (``fmu_private``);
* ``fmu_vars.c``: the variable table (kind, causality, variability, index by
  value reference) and the start values;
* ``fmu_model_<name>.c``: the hooks (start, one sample, outputs) around the
  generated C, from ``controller.c.in`` / ``plant.c.in``.
"""
from __future__ import annotations

from pathlib import Path
from string import Template

from codegen.wrapper import c_literal

from .variables import ENABLE_INPUT, IDENTIFY_INPUT, RETURN_CODE, ModelVariables, Var

TEMPLATES = Path(__file__).resolve().parent.parent / "templates"
#: The generic glue and its interface, per FMI version.
GLUE = {3: "fmu_fmi3.c", 2: "fmu_fmi2.c"}
MODEL_HEADER = "fmu_model.h"
_ARRAYS = {"Float64": "r", "Int32": "i", "UInt32": "u", "Boolean": "b"}
_KINDS = {"Float64": "FMU_FLOAT64", "Int32": "FMU_INT32", "UInt32": "FMU_UINT32",
          "Boolean": "FMU_BOOLEAN"}


def slot(var: Var) -> str:
    """The C lvalue of a variable inside the glue's ``fmu_model *m``."""
    return f"m->{_ARRAYS[var.kind]}[{var.index}]"


def _start(var: Var) -> str:
    if var.kind == "Boolean":
        return "1" if var.start else "0"
    if var.kind == "Float64":
        return c_literal(float(var.start or 0.0), "double")
    return f"{int(var.start or 0)}" + ("u" if var.kind == "UInt32" else "")


def render_vars(model: ModelVariables, token: str, sample_time: float, includes,
                private: str) -> tuple[str, str]:
    """(``fmu_vars.h``, ``fmu_vars.c``)."""
    counts = {kind: sum(v.kind == kind for v in model.variables) for kind in _KINDS}
    header = "\n".join([
        "/* fmu_vars.h -- rendered by `hydrosmc export fmu` from the variable list */",
        "#ifndef FMU_VARS_H", "#define FMU_VARS_H", "#include <stdint.h>",
        *(f'#include "{name}"' for name in includes),
        f'#define FMU_INSTANTIATION_TOKEN "{token}"',
        f"#define FMU_SAMPLE_TIME {c_literal(sample_time, 'double')}",
        f"#define FMU_N_VARIABLES {len(model.variables)}",
        *(f"#define FMU_N_{kind.upper()} {count}" for kind, count in counts.items()),
        private, "#endif", ""])
    rows = [f"  {{{_KINDS[v.kind]}, FMU_{v.causality.upper()}, FMU_{v.variability.upper()}, "
            f"{v.index}}},  /* {v.vr}: {v.name} */" for v in model.variables]
    starts = [f"  {slot(v)} = {_start(v)};  /* {v.name} */" for v in model.variables
              if v.start is not None and v.causality != "independent"]
    source = "\n".join([
        "/* fmu_vars.c -- rendered by `hydrosmc export fmu`: variable table and start values */",
        "#include <string.h>", "", f'#include "{MODEL_HEADER}"', "",
        "const fmu_variable fmu_variables[FMU_N_VARIABLES] = {", *rows, "};", "",
        "void fmu_model_defaults(fmu_model *m) {", "  (void) memset(m, 0, sizeof *m);",
        *starts, "}", ""])
    return header, source


#: Generated units the identification calls besides the wrapper's.
IDENTIFIER_UNITS = ("hydrosmc_friction_id_step", "hydrosmc_hydraulic_force")


def controller_private(identification: bool) -> str:
    """``fmu_private`` of the controller: its object, and the estimator's memory."""
    lines = ["typedef struct {", "  hydrosmc_controller ctl;"]
    if identification:
        lines += ["  hydrosmc_real id_state[3];  /* x2_hat, nu_hat, F_c0_hat */",
                  "  int identified;             /* estimates in use: restore nu, F_c0 after */"]
    return "\n".join([*lines, "} fmu_private;"])


def _identifier_hooks(v: dict, groups: dict) -> dict[str, str]:
    """The three pieces of ``controller.c.in`` that run the friction identification.

    Before the step (while ``identify_friction`` is true): the controller's
    friction gains are the running estimates clipped at zero (certainty
    equivalence, as ``sim.friction_id.FrictionIdentifier.gains``). After it:
    one estimator step from the observer's v_hat and the hydraulic force of
    the measured pressures (``FrictionIdentifier.update``). Each generated
    function is called with work arrays on the stack (re-entrant).
    """
    if "identifier_gains" not in groups:
        return {"identifier_functions": "", "identifier_gains": "", "identifier_update": ""}
    flag = slot(v[IDENTIFY_INPUT])
    gains = groups["identifier_gains"]
    state = groups["identifier_state"]
    call = ("static int call_{name}(const casadi_real **arg, casadi_real **res) {{\n"
            "  casadi_int iw[FMU_WORK({name}_SZ_IW)];\n"
            "  casadi_real w[FMU_WORK({name}_SZ_W)];\n"
            "  return ({name}(arg, res, iw, w, 0) != 0) ? 1 : 0;\n}}\n")
    functions = "\n".join([
        "/* work arrays of at least one element (C99 has no empty arrays) */",
        "#define FMU_WORK(size) (((size) > 0) ? (size) : 1)",
        *(call.format(name=name) for name in IDENTIFIER_UNITS)])
    before = "\n".join([
        f"  if ({flag} != 0) {{",
        "    hydrosmc_params p;",
        "    read_params(m, &p);",
        "    p.nu = (m->priv.id_state[1] > (hydrosmc_real) 0) ? m->priv.id_state[1] : "
        "(hydrosmc_real) 0;",
        "    p.F_c0 = (m->priv.id_state[2] > (hydrosmc_real) 0) ? m->priv.id_state[2] : "
        "(hydrosmc_real) 0;",
        "    (void) hydrosmc_set_params(&m->priv.ctl, &p);",
        "    m->params_changed = 0;     /* p holds every other parameter as set */",
        "    m->priv.identified = 1;",
        "  } else if (m->priv.identified != 0) {",
        "    m->params_changed = 1;     /* back to the parameters nu, F_c0 */",
        "    m->priv.identified = 0;",
        "  }"])
    after = "\n".join([
        f"  if ({flag} != 0) {{",
        "    casadi_real gains[7];",
        "    casadi_real force = (casadi_real) 0;",
        "    casadi_real next[3];",
        "    const casadi_real *arg[4];",
        "    casadi_real *res[1];",
        *(f"    gains[{i}] = (casadi_real) {slot(v[n])};" for i, n in enumerate(gains)),
        "    arg[0] = &in.p_A;",
        "    arg[1] = &in.p_B;",
        "    res[0] = &force;",
        "    if (call_hydrosmc_hydraulic_force(arg, res) != 0) {",
        "      (void) snprintf(msg, size, \"hydrosmc_hydraulic_force failed\");",
        "      return 1;",
        "    }",
        "    arg[0] = m->priv.id_state;",
        "    arg[1] = &out.v_hat;",
        "    arg[2] = &force;",
        "    arg[3] = gains;",
        "    res[0] = next;",
        "    if (call_hydrosmc_friction_id_step(arg, res) != 0) {",
        "      (void) snprintf(msg, size, \"hydrosmc_friction_id_step failed\");",
        "      return 1;",
        "    }",
        "    (void) memcpy(m->priv.id_state, next, sizeof next);",
        "  }",
        *(f"  {slot(v[n])} = (double) m->priv.id_state[{i}];" for i, n in enumerate(state)
          if n in v)])
    return {"identifier_functions": functions, "identifier_gains": before,
            "identifier_update": after}


def controller_hooks(model: ModelVariables) -> str:
    """``fmu_model_controller.c``: hydrosmc_init / set_params / step on the value arrays."""
    v = model.by_name()
    groups = model.groups
    reads = []
    for name in groups["input"]:
        var = v[name]
        if var.kind == "Boolean":
            reads.append(f"  in.{name} = ({slot(var)} != 0) ? 1 : 0;")
        elif var.counter:
            reads.append(f"  in.{name} = {slot(var)} + sub_step;   /* cycle counter */")
        elif var.kind == "Float64":
            reads.append(f"  in.{name} = (hydrosmc_real) {slot(var)};")
        else:
            reads.append(f"  in.{name} = {slot(var)};")
    writes = [f"  {slot(v[n])} = " + (f"(double) out.{n};" if v[n].kind == "Float64"
                                       else f"out.{n};") for n in groups["output"]]
    return Template((TEMPLATES / "controller.c.in").read_text(encoding="utf-8")).substitute(
        read_params="\n".join(f"  p->{n} = (hydrosmc_real) {slot(v[n])};"
                              for n in groups["params"]),
        x_p0=slot(v["x_p0"]), return_code=slot(v[RETURN_CODE]),
        read_inputs="\n".join(reads), write_outputs="\n".join(writes),
        write_state="\n".join(f"  {slot(v[n])} = (double) m->priv.ctl.state.{n};"
                              for n in groups["state"]),
        **_identifier_hooks(v, groups))


def plant_hooks(model: ModelVariables, symbols: dict[str, str], n_truth: int,
                truth_names, theta, substeps: int, shutoff_rate: float) -> str:
    """``fmu_model_plant.c``: the truth plant's step, sensors and rest state.

    ``symbols`` maps ``step``/``sensors``/``equilibrium``/``actuated`` to the
    generated C symbols; ``theta`` (the truth's run-time values,
    sim/plant/runtime.py) becomes a read-only table and the step length
    ``tau / substeps`` is computed in C, as the C loop computes it.
    ``shutoff_rate`` [1/sample] is how far the shut-off valve's opening moves
    per sample (:class:`sim.plant.ShutoffValve`).
    """
    v = model.by_name()
    step_inputs, noise = model.groups["inputs"], model.groups["noise"]
    meas = [n for n in (x.name for x in model.variables) if n.endswith("_meas")]
    writes = [f"  {slot(v[n])} = meas[{i}];" for i, n in enumerate(meas)]
    writes += [f"  {slot(v[n + '_true'])} = m->priv.x[{i}];" for i, n in enumerate(truth_names)]
    return Template((TEMPLATES / "plant.c.in").read_text(encoding="utf-8")).substitute(
        **symbols, x_p0=slot(v["x_p0"]), f_load0=slot(v["F_load0"]),
        u=slot(v[step_inputs[0]]), load=slot(v[step_inputs[1]]), n_truth=n_truth,
        enable=slot(v[ENABLE_INPUT]), shutoff_rate=c_literal(shutoff_rate, "double"),
        n_meas=len(noise), n_theta=len(theta), substeps=substeps,
        theta=", ".join(repr(float(t)) for t in theta) or "0.0",
        read_noise="\n".join(f"  noise[{i}] = {slot(v[n])};" for i, n in enumerate(noise)),
        write_outputs="\n".join(writes))


def plant_private(symbols, n_truth: int) -> str:
    """``fmu_private`` of the plant: its state and the generated functions' work memory."""
    def largest(kind: str) -> str:
        expression = "1"
        for symbol in symbols:
            expression = f"FMU_MAX({symbol}_SZ_{kind}, {expression})"
        return expression
    return "\n".join([
        "#define FMU_MAX(a, b) (((a) > (b)) ? (a) : (b))",
        "typedef struct {",
        f"  double x[{n_truth}];            /* truth state */",
        "  double opening;             /* load-holding shut-off valve, 1 = open */",
        f"  const casadi_real *arg[{largest('ARG')}];",
        f"  casadi_real *res[{largest('RES')}];",
        f"  casadi_int iw[{largest('IW')}];",
        f"  casadi_real w[{largest('W')}];  /* work memory per instance: re-entrant */",
        "} fmu_private;"])
