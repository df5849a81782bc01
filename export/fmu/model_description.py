"""``modelDescription.xml`` of an FMI 3.0 or FMI 2.0 co-simulation FMU.

Printed from one :class:`export.fmu.variables.ModelVariables`; deterministic
(no generation date, sorted units). What the attributes promise, and why:

* ``canHandleVariableCommunicationStepSize="false"`` and, in FMI 3,
  ``fixedInternalStepSize`` = the sample time: the FMU is a sampled
  controller (plant), one sample per ``FMU_SAMPLE_TIME``; ``doStep`` takes a
  whole number of samples and refuses anything else (``export/templates``).
* every controller output is ``initial="exact"`` with no dependency: its
  value changes in ``doStep`` only (a sample computed from the inputs set
  before it), so there is no algebraic loop with a plant.
* the plant's readings depend on its noise inputs at the same instant
  (``dependencies``), the true states on nothing.
* ``canGetAndSetFMUState`` / ``canSerializeFMUState``: the state is one
  plain struct (no pointers), copied.
"""
from __future__ import annotations

from typing import Iterable
from xml.sax.saxutils import quoteattr

from .variables import UNITS, ModelVariables, Var

GENERATION_TOOL = "hydrosmc export fmu"
_FMI2_TYPES = {"Float64": "Real", "Int32": "Integer", "UInt32": "Integer", "Boolean": "Boolean"}


def _value(var: Var, value) -> str:
    if var.kind == "Boolean":
        return "true" if value else "false"
    if var.kind == "Float64":
        return repr(float(value))
    return str(int(value))


def _units(variables: Iterable[Var]) -> list[str]:
    base = {name: exponents for name, exponents in UNITS.values()}
    lines = ["  <UnitDefinitions>"]
    for name in sorted({v.unit for v in variables if v.unit}):
        exponents = " ".join(f'{k}="{e}"' for k, e in base[name].items())
        lines.append(f'    <Unit name="{name}"><BaseUnit {exponents}/></Unit>')
    return lines + ["  </UnitDefinitions>"]


def _common(var: Var) -> list[str]:
    attributes = [f"name={quoteattr(var.name)}", f'valueReference="{var.vr}"']
    if var.description:
        attributes.append(f"description={quoteattr(var.description)}")
    return attributes


def _has_start(var: Var) -> bool:
    return var.start is not None and var.causality != "independent" and var.initial != "calculated"


def fmi3(model: ModelVariables, identifier: str, name: str, description: str,
         sample_time: float, token: str) -> str:
    """FMI 3.0 model description."""
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<fmiModelDescription fmiVersion="3.0" modelName={quoteattr(name)} '
             f'instantiationToken="{token}" description={quoteattr(description)} '
             f'generationTool="{GENERATION_TOOL}" variableNamingConvention="flat">',
             f'  <CoSimulation modelIdentifier="{identifier}" '
             'canHandleVariableCommunicationStepSize="false" '
             f'fixedInternalStepSize="{sample_time!r}" canGetAndSetFMUState="true" '
             'canSerializeFMUState="true" canBeInstantiatedOnlyOncePerProcess="false" '
             'hasEventMode="false" providesIntermediateUpdate="false"/>',
             *_units(model.variables),
             f'  <DefaultExperiment startTime="0.0" stepSize="{sample_time!r}"/>',
             "  <ModelVariables>"]
    for var in model.variables:
        attributes = _common(var) + [f'causality="{var.causality}"',
                                     f'variability="{var.variability}"']
        if var.initial and var.causality != "input":
            attributes.append(f'initial="{var.initial}"')
        if var.unit and var.kind == "Float64":
            attributes.append(f'unit="{var.unit}"')
        if _has_start(var):
            attributes.append(f'start="{_value(var, var.start)}"')
        lines.append(f"    <{var.kind} {' '.join(attributes)}/>")
    lines += ["  </ModelVariables>", "  <ModelStructure>"]
    by_name = model.by_name()
    for var in model.variables:
        if var.causality == "output":
            dependencies = " ".join(str(by_name[d].vr) for d in var.depends_on)
            lines.append(f'    <Output valueReference="{var.vr}" dependencies="{dependencies}"/>')
    lines += [f'    <InitialUnknown valueReference="{v.vr}"/>' for v in model.variables
              if v.causality == "output" and v.initial == "calculated"]
    return "\n".join(lines + ["  </ModelStructure>", "</fmiModelDescription>", ""])


def fmi2(model: ModelVariables, identifier: str, name: str, description: str,
         sample_time: float, token: str) -> str:
    """FMI 2.0 model description (no ``time`` variable; UInt32 becomes Integer)."""
    variables = [v for v in model.variables if v.causality != "independent"]
    index = {v.name: i + 1 for i, v in enumerate(variables)}
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<fmiModelDescription fmiVersion="2.0" modelName={quoteattr(name)} '
             f'guid="{token}" description={quoteattr(description)} '
             f'generationTool="{GENERATION_TOOL}" variableNamingConvention="flat" '
             'numberOfEventIndicators="0">',
             f'  <CoSimulation modelIdentifier="{identifier}" '
             'canHandleVariableCommunicationStepSize="false" canGetAndSetFMUstate="true" '
             'canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="false" '
             'canBeInstantiatedOnlyOncePerProcess="false"/>',
             *_units(variables),
             f'  <DefaultExperiment startTime="0.0" stepSize="{sample_time!r}"/>',
             "  <ModelVariables>"]
    for var in variables:
        variability = var.variability
        if var.kind != "Float64" and variability == "continuous":
            variability = "discrete"
        attributes = _common(var) + [f'causality="{var.causality}"',
                                     f'variability="{variability}"']
        if var.initial and var.causality != "input":
            attributes.append(f'initial="{var.initial}"')
        inner = []
        if var.unit and var.kind == "Float64":
            inner.append(f'unit="{var.unit}"')
        if _has_start(var):
            inner.append(f'start="{_value(var, var.start)}"')
        lines += [f"    <ScalarVariable {' '.join(attributes)}>",
                  f"      <{_FMI2_TYPES[var.kind]} {' '.join(inner)}/>".replace(" />", "/>"),
                  "    </ScalarVariable>"]
    lines += ["  </ModelVariables>", "  <ModelStructure>", "    <Outputs>"]
    for var in variables:
        if var.causality == "output":
            dependencies = " ".join(str(index[d]) for d in var.depends_on)
            lines.append(f'      <Unknown index="{index[var.name]}" '
                         f'dependencies="{dependencies}"/>')
    lines.append("    </Outputs>")
    calculated = [v for v in variables if v.causality == "output" and v.initial == "calculated"]
    if calculated:
        lines += ["    <InitialUnknowns>",
                  *(f'      <Unknown index="{index[v.name]}"/>' for v in calculated),
                  "    </InitialUnknowns>"]
    return "\n".join(lines + ["  </ModelStructure>", "</fmiModelDescription>", ""])
