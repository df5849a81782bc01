"""The simulator's truth plant: richer than the design model, the loop's "real" cylinder.

* :mod:`sim.plant.parameters` -- ``truth_plant.toml`` (what the design model
  leaves out, mismatch factors) validated into :class:`TruthParams`;
* :mod:`sim.plant.equations` -- the symbolic right-hand side, friction, flows
  and sensors;
* :mod:`sim.plant.stiffness` -- the stiffest mode of the equations, which
  bounds the integration step;
* :mod:`sim.plant.model` -- the named casadi.Functions (one sample of RK4
  substeps, sensors; the step with the actuator's faults as inputs, the
  load-holding shut-off valve's ramp) and the CVODES reference.
"""
from .equations import (
    N_TRUTH,
    SENSED_STATES,
    TRUTH_STATE_DOCS,
    TRUTH_STATE_NAMES,
    truth_friction_force,
)
from .model import (
    ShutoffValve,
    TruthPlant,
    build_actuated_step,
    build_truth_plant,
    cvodes_step_function,
    equilibrium_state,
)
from .parameters import DEFAULT_TRUTH_FILE, TruthParams, load_truth_params

__all__ = ["DEFAULT_TRUTH_FILE", "N_TRUTH", "SENSED_STATES", "TRUTH_STATE_DOCS",
           "TRUTH_STATE_NAMES", "ShutoffValve", "TruthParams", "TruthPlant",
           "build_actuated_step", "build_truth_plant", "cvodes_step_function",
           "equilibrium_state", "load_truth_params", "truth_friction_force"]
