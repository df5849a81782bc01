"""Exports of the controller and the truth plant for tools engineers already use.

* :mod:`export.fmu` -- FMI 3.0 / 2.0 co-simulation FMUs of the generated
  controller and of the truth plant (``hydrosmc export fmu``).

The Structured Text export of the law is code generation's job
(:mod:`codegen.st`); this package sits above ``sim`` because the plant FMU
needs the simulator's truth plant.
"""
