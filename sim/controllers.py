"""The controller backends of the closed loop: one sample of the controller, three ways.

Each is a :class:`sim.closed_loop.ControllerBackend`: called with
``(meas, ref, state, gains, modes)``, it returns
``(u, state_next (6,), v_hat, F_ext_hat, F_r_hat, u_unsat)``.

* :class:`SymbolicController` -- ``controller_step`` evaluated by CasADi (the
  reference implementation);
* :class:`CController` -- the generated ``controller_step`` C function through
  ctypes;
* :class:`WrapperController` -- the generated PLC wrapper ``hydrosmc_step``
  (guards, status word, recovery), which keeps its own memory and gains.
"""
from __future__ import annotations

import numpy as np

from cbuild.binding import load_library


class SymbolicController:
    """``controller_step`` evaluated by CasADi (the reference implementation)."""

    name = "symbolic"

    def __init__(self, controller_step):
        self._function = controller_step

    def __call__(self, meas, ref, state, gains, modes):
        out = self._function(meas, ref, state, gains, modes)
        return (float(out[0]), np.asarray(out[1]).ravel(), float(out[2]),
                float(out[3]), float(out[4]), float(out[5]))


class CController:
    """``controller_step`` of ``generated_c/<precision>``, called through ctypes.

    Same signature and outputs as :class:`SymbolicController`.
    """

    name = "c"

    def __init__(self, function, library=None):
        self._function = function
        self.library = library

    @classmethod
    def load(cls, source="double", function: str = "controller_step") -> "CController":
        """Check the manifest, build the library once and wrap its controller step
        ``function`` (``controller_step_paper``: the paper's law, same signature).

        Raises ``cbuild.binding.StaleCodeError`` (run ``make codegen``) or
        ``cbuild.compiler.CompileError`` with the compiler's message.
        """
        library = load_library(source)
        return cls(library.function(function), library)

    def with_function(self, function: str) -> "CController":
        """The same library's controller step ``function``."""
        return CController(self.generated(function), self.library)

    def generated(self, name: str):
        """Another generated function of the same library (e.g. ``friction_id_step``)."""
        if self.library is None:
            raise RuntimeError("this controller was not loaded from a generated library")
        return self.library.function(name)

    def __call__(self, meas, ref, state, gains, modes):
        u, state_next, v_hat, f_ext_hat, f_r_hat, u_unsat = self._function(
            meas, ref, state, gains, modes)
        return (float(u[0]), np.asarray(state_next).ravel(), float(v_hat[0]),
                float(f_ext_hat[0]), float(f_r_hat[0]), float(u_unsat[0]))


class WrapperController:
    """``hydrosmc_step`` of a generated library as a closed-loop backend.

    The wrapper keeps its own memory and parameters (given at construction),
    so the loop's ``state`` and ``gains`` arguments are ignored; the returned
    state is the wrapper's. Every return code, status word and drive enable
    is recorded. Called as a :class:`sim.closed_loop.ControllerBackend` the
    cycle counter advances by one per call; :meth:`step` (the fault
    campaign's loop, :mod:`sim.fault_loop`) is given it.
    """

    name = "c-wrapper"

    def __init__(self, library, gains, x_p0: float):
        self.controller = library.controller(gains, x_p0)
        self.codes: list[int] = []
        self.status: list[int] = []
        self.enable: list[int] = []

    @property
    def state(self) -> np.ndarray:
        """The wrapper's controller memory (6,)."""
        return self.controller.state

    def step(self, meas, ref, modes, cycle: int | None = None) -> tuple[int, dict]:
        """One ``hydrosmc_step`` (recorded); returns (code, outputs)."""
        code, out = self.controller.step(meas, ref, modes, cycle)
        self.codes.append(int(code))
        self.status.append(int(out["status"]))
        self.enable.append(int(out["enable"]))
        return code, out

    def __call__(self, meas, ref, state, gains, modes):
        _, out = self.step(meas, ref, modes)
        return (float(out["u"]), self.controller.state, float(out["v_hat"]),
                float(out["F_ext_hat"]), float(out["F_r_hat"]), float(out["u_unsat"]))
