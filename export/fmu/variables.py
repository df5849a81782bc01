"""The variables of an FMU, derived from the wrapper's layouts and the plant's names.

One list per FMU renders everything else: ``modelDescription.xml``
(:mod:`export.fmu.model_description`) and the C variable table and hooks
(:mod:`export.fmu.csource`). Nothing is typed here that exists elsewhere:

* controller: the fields of ``hydrosmc_input`` / ``hydrosmc_params`` /
  ``hydrosmc_output`` / ``hydrosmc_state`` (``codegen.wrapper.struct_layouts``
  of the generated folder's own manifest) with their descriptions and units
  (``codegen.wrapper.FIELD_DOCS``, the unit in the trailing brackets); start
  values from the design (``default_gains``, the proposed variant's modes,
  a piston at rest mid-stroke: ``sim.plant.equilibrium_state``). A field the
  wrapper gains (a cycle counter, an ``enable`` output) appears without an
  edit here; an unsigned input is the wrapper's cycle counter
  (:data:`CYCLE_COUNTER_KIND`), which the FMU advances by one per sample
  when it sub-steps.
* controller, friction identification (when the machine's experiments have
  a friction-id run): the Moreno-Guzman estimator ``friction_id_step`` of the
  same generated folder, switched on by the input ``identify_friction``; its
  gains (``design.friction_id.GAIN_NAMES``, prefixed ``id_``) are tunable
  parameters whose start values are designed for that run
  (``sim.friction_id.identifier_gains``), its estimates are outputs.
* plant: ``sim.plant.TRUTH_STATE_NAMES`` / ``TRUTH_STATE_DOCS`` and the
  inputs of ``truth_plant_step`` / ``truth_sensors``.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field, replace

from codegen.wrapper import FIELD_DOCS, INIT_DOCS, STEP_INPUTS, StructLayouts
from design import Params
from design.controller import VARIANT_MODES, default_gains
from design.friction_id import GAIN_NAMES as IDENTIFIER_GAIN_NAMES
from design.friction_id import IDENTIFIER_STATE_NAMES
from sim.plant import (
    SENSED_STATES,
    TRUTH_STATE_DOCS,
    TRUTH_STATE_NAMES,
    TruthParams,
    equilibrium_state,
)

#: Layout kind -> FMI 3 type (FMI 2 maps UInt32 and Int32 to Integer).
FMI_TYPES = {"real": "Float64", "int": "Int32", "uint32": "UInt32"}
#: Layout kind of the wrapper's cycle counter input: the only
#: unsigned input. Sub-stepping passes counter + k to the k-th sample.
CYCLE_COUNTER_KIND = "uint32"
#: Unit in FIELD_DOCS' brackets -> (FMI unit name, SI base-unit exponents).
UNITS = {
    "s": ("s", {"s": 1}), "m": ("m", {"m": 1}), "m/s": ("m/s", {"m": 1, "s": -1}),
    "m/s^2": ("m/s2", {"m": 1, "s": -2}), "m/s^3": ("m/s3", {"m": 1, "s": -3}),
    "Pa": ("Pa", {"kg": 1, "m": -1, "s": -2}), "N": ("N", {"kg": 1, "m": 1, "s": -2}),
    "1/s": ("1/s", {"s": -1}), "N/m": ("N/m", {"kg": 1, "s": -2}),
    "N s/m": ("N.s/m", {"kg": 1, "s": -1}), "V": ("V", {"kg": 1, "m": 2, "s": -3, "A": -1}),
}
_BRACKET = re.compile(r"^(.*?)\s*\[([^\]]+)\](.*)$")
RETURN_CODE = "return_code"
#: Boolean input that runs the friction identification (Sect. 3.2) while true.
IDENTIFY_INPUT = "identify_friction"
#: Prefix of the estimator's gain parameters (``id_k1``, ``id_mu1``, ...).
IDENTIFIER_PREFIX = "id_"
#: Description of each estimator state; the unit in brackets.
IDENTIFIER_STATE_DOCS = {
    "x2_hat": "velocity estimate of the friction estimator [m/s]",
    "nu_hat": "identified viscous friction coefficient nu, Eq. (21) [N s/m]",
    "F_c0_hat": "identified Coulomb friction F_c0, Eq. (21) [N]",
}
NOISE_PREFIX = "noise_"
#: The plant's drive-enable input: the controller's ``enable`` output (the
#: wrapper's ``hydrosmc_output.enable``) drives the load-holding shut-off valve.
ENABLE_INPUT = "enable"


@dataclass(frozen=True)
class Var:
    """One FMI variable.

    ``kind`` is Float64, Int32, UInt32 or Boolean; ``causality`` parameter,
    input, output, local or independent; ``variability`` fixed, tunable,
    discrete or continuous. ``depends_on`` names the inputs an output
    depends on at the same instant (direct feedthrough). ``vr`` and
    ``index`` (into the C array of its kind) are assigned by :func:`numbered`.
    """

    name: str
    kind: str
    causality: str
    variability: str
    start: float | int | bool | None = None
    unit: str | None = None
    description: str = ""
    initial: str | None = None
    depends_on: tuple[str, ...] = ()
    counter: bool = False
    vr: int = -1
    index: int = -1


@dataclass(frozen=True)
class ModelVariables:
    """Every variable of one FMU, numbered, plus what the C hooks need to know."""

    variables: tuple[Var, ...]
    groups: dict[str, tuple[str, ...]] = field(default_factory=dict)

    def by_name(self) -> dict[str, Var]:
        return {v.name: v for v in self.variables}


def split_unit(text: str) -> tuple[str, str | None]:
    """(description without the unit bracket, FMI unit name or None).

    ``"position reference [m]"`` -> ``("position reference", "m")``; a bracket
    that is no unit (``"saturated to [-1, 1]"``) stays in the text.
    """
    match = _BRACKET.match(text)
    if match is None or match.group(2) not in UNITS:
        return text, None
    return (match.group(1) + match.group(3)).strip(), UNITS[match.group(2)][0]


def numbered(variables) -> tuple[Var, ...]:
    """Value references 0.. in order (0 is time), and the index within each kind."""
    counts: dict[str, int] = {}
    out = []
    for vr, var in enumerate(variables):
        out.append(replace(var, vr=vr, index=counts.get(var.kind, 0)))
        counts[var.kind] = counts.get(var.kind, 0) + 1
    return tuple(out)


def _field(name: str, kind: str, causality: str, variability: str, start, **extra) -> Var:
    description, unit = split_unit(FIELD_DOCS[name])
    if kind == "Boolean":               # an int32_t flag in C, a Boolean here
        description = description.replace("nonzero:", "true:", 1)
    return Var(name, kind, causality, variability, start, unit if kind == "Float64" else None,
               description, **extra)


def identification_variables(estimator_gains) -> list[Var]:
    """The friction identification's input, gain parameters, outputs and state.

    ``estimator_gains`` (7,) are the start values of the gains, in the order
    of ``design.friction_id.GAIN_NAMES``.
    """
    gains = dict(zip(IDENTIFIER_GAIN_NAMES, map(float, estimator_gains), strict=True))
    variables = [Var(IDENTIFY_INPUT, "Boolean", "input", "discrete", False, None,
                     "true: identify nu and F_c0 on-line (unloaded piston, identification "
                     "motion) and compensate friction with the running estimates; false: "
                     "hold the estimates, compensate with the parameters nu and F_c0")]
    for name in IDENTIFIER_GAIN_NAMES:
        variables.append(Var(IDENTIFIER_PREFIX + name, "Float64", "parameter", "tunable",
                             gains[name], None,
                             f"friction estimator gain {name} (design.friction_id; start: "
                             "designed for the machine's friction-id experiment)",
                             initial="exact"))
    for name in IDENTIFIER_STATE_NAMES[1:]:
        description, unit = split_unit(IDENTIFIER_STATE_DOCS[name])
        variables.append(Var(name, "Float64", "output", "discrete", 0.0, unit, description,
                             initial="exact"))
    description, unit = split_unit(IDENTIFIER_STATE_DOCS[IDENTIFIER_STATE_NAMES[0]])
    variables.append(Var(IDENTIFIER_STATE_NAMES[0], "Float64", "local", "discrete", 0.0, unit,
                         description, initial="exact"))
    return variables


def controller_variables(layouts: StructLayouts, params: Params, truth: TruthParams,
                         estimator_gains=None) -> ModelVariables:
    """The controller FMU's variables (see the module docstring).

    ``estimator_gains`` (7,) adds the friction identification
    (:func:`identification_variables`); None leaves it out.
    """
    flags = [n for _, (source, names) in STEP_INPUTS.items() if source == "flags" for n in names]
    modes = dict(zip(flags, VARIANT_MODES["proposed"], strict=True))
    rest = equilibrium_state(truth, params.stroke / 2)
    start = {**dict(zip(TRUTH_STATE_NAMES, rest, strict=True)), "x_d": params.stroke / 2,
             "dx_d": 0.0, "ddx_d": 0.0}
    variables = [Var("time", "Float64", "independent", "continuous", unit="s",
                     description="simulation time")]
    for name, kind in layouts.input:
        if name in flags:
            variables.append(_field(name, "Boolean", "input", "discrete", bool(modes[name])))
        elif kind == CYCLE_COUNTER_KIND:
            variables.append(_field(name, FMI_TYPES[kind], "input", "discrete", 0, counter=True))
        elif kind == "real":
            variables.append(_field(name, "Float64", "input", "continuous", float(start[name])))
        else:
            variables.append(_field(name, FMI_TYPES[kind], "input", "discrete", 0))
    description, unit = split_unit(INIT_DOCS["x_p0"])
    variables.append(Var("x_p0", "Float64", "parameter", "fixed", params.stroke / 2, unit,
                         description + " (hydrosmc_init at the end of initialization)",
                         initial="exact"))
    gains = dict(zip((n for n, _ in layouts.params), default_gains(params), strict=True))
    for name, _ in layouts.params:
        variables.append(_field(name, "Float64", "parameter", "tunable", float(gains[name]),
                                initial="exact"))
    for name, kind in layouts.output:
        variables.append(_field(name, FMI_TYPES[kind], "output", "discrete",
                                0.0 if kind == "real" else 0, initial="exact"))
    variables.append(Var(RETURN_CODE, "Int32", "output", "discrete", 0, None,
                         "return value of the last hydrosmc_step (HYDROSMC_OK = 0, errors < 0)",
                         initial="exact"))
    for name, _ in layouts.state:
        variables.append(_field(name, "Float64", "local", "discrete", 0.0, initial="exact"))
    groups = {section: tuple(n for n, _ in getattr(layouts, section))
              for section in ("input", "params", "output", "state")}
    if estimator_gains is not None:
        variables += identification_variables(estimator_gains)
        groups["identifier_gains"] = tuple(IDENTIFIER_PREFIX + n for n in IDENTIFIER_GAIN_NAMES)
        groups["identifier_state"] = IDENTIFIER_STATE_NAMES
    return ModelVariables(numbered(variables), groups)


def plant_variables(params: Params, truth: TruthParams, step_inputs, sensor_noise: str
                    ) -> ModelVariables:
    """The truth plant FMU's variables.

    ``step_inputs`` are the inputs of ``truth_plant_step`` after the state
    (``u``, ``F_load_ref``); ``sensor_noise`` names the noise input of
    ``truth_sensors`` (one noise voltage per sensed state).
    """
    docs = {"u": "valve command, normalized (the valve amplifier clips it to [-1, 1])",
            "F_load_ref": "force reference of the load cylinder [N]"}
    variables = [Var("time", "Float64", "independent", "continuous", unit="s",
                     description="simulation time")]
    for name in step_inputs:
        description, unit = split_unit(docs[name])
        variables.append(Var(name, "Float64", "input", "continuous", 0.0, unit, description))
    description, _ = split_unit(FIELD_DOCS[ENABLE_INPUT])
    variables.append(Var(ENABLE_INPUT, "Int32", "input", "discrete", 1, None,
                         description + "; held over the sample, the seat valve ramps over "
                         f"its switching time ({truth.shutoff_switching_time!r} s)"))
    noise = tuple(f"{NOISE_PREFIX}{name}" for name in SENSED_STATES)
    for name, sensed in zip(noise, SENSED_STATES, strict=True):
        variables.append(Var(name, "Float64", "input", "continuous", 0.0, "V",
                             f"noise added to the {sensed} transducer's voltage ({sensor_noise})"))
    description, unit = split_unit(INIT_DOCS["x_p0"])
    variables += [
        Var("x_p0", "Float64", "parameter", "fixed", params.stroke / 2, unit, description,
            initial="exact"),
        Var("F_load0", "Float64", "parameter", "fixed", 0.0, "N",
            "load force held at the start (the chambers balance it)", initial="exact")]
    for name in SENSED_STATES:
        description, unit = split_unit(TRUTH_STATE_DOCS[name])
        variables.append(Var(f"{name}_meas", "Float64", "output", "continuous", None, unit,
                             f"sensor reading of the {description.removeprefix('true ')} "
                             f"(transducer, noise, {truth.adc_bits}-bit ADC)",
                             initial="calculated", depends_on=noise))
    for name in TRUTH_STATE_NAMES:
        description, unit = split_unit(TRUTH_STATE_DOCS[name])
        variables.append(Var(f"{name}_true", "Float64", "output", "continuous", None, unit,
                             description, initial="calculated"))
    return ModelVariables(numbered(variables), {"inputs": tuple(step_inputs), "noise": noise})
