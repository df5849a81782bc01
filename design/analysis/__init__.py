"""Analyses of the design on its own model (no generated C, no truth plant).

* :mod:`design.analysis.cascade_report` -- poles and damping of the cascade
  (``python -m design.analysis.cascade_report``);
* :mod:`design.analysis.sampled_loop` -- the sampled loop with the valve, the
  hold, the observer, the sensor noise and friction, linearized: modes,
  damping, margins, predicted noise;
* :mod:`design.analysis.loop_report` -- the default gains and that loop's
  modes for a parameter file (``python -m design.analysis.loop_report``);
* :mod:`design.analysis.observer_study` -- observer gains, accuracy, noise and
  the friction identification (``python -m design.analysis.observer_study``);
* :mod:`design.analysis.design_loop` -- the sampled loop on the design model;
* :mod:`design.analysis.symbolic_latex` -- design functions as LaTeX (notebooks).
"""
