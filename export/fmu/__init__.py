"""FMI co-simulation FMUs: variables, modelDescription, C glue, build and zip.

``write_fmu(controller_spec(), 3, "x.fmu")`` (:mod:`export.fmu.models`,
:mod:`export.fmu.package`); docs/export.md says how to use them.
"""
