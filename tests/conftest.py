"""Shared fixtures: the paper's parameter set, the design derived from it, the built C.

Both are session-scoped: loading and building are deterministic and the
objects are frozen, so every test may share one instance. Tests that need a
variant build it with ``dataclasses.replace(params, ...)`` and their own
``build_design`` call instead of mutating these.
"""
from __future__ import annotations

import numpy as np
import pytest

from cbuild.binding import GeneratedLibrary, load_library
from design import Design, Params, build_design, load_params
from sim.plant import TruthParams, load_truth_params
from support.codegen import PRECISIONS


@pytest.fixture(scope="session")
def params() -> Params:
    """Parameters of ``design/params/paper_bench.toml`` (SI units)."""
    return load_params()


@pytest.fixture(scope="session")
def design(params: Params) -> Design:
    """``build_design(params)`` for the paper's parameters."""
    return build_design(params)


@pytest.fixture(scope="session")
def truth(params: Params) -> TruthParams:
    """The shipped truth file (``sim/plant/truth_plant.toml``) read against ``params``."""
    return load_truth_params(design=params)


#: Largest piston speed of the test envelope [m/s]: beyond the valve's no-load speed.
ENVELOPE_MAX_SPEED = 1.0


def sample_envelope(params: Params, n: int, seed: int) -> np.ndarray:
    """(4, n) random states over the design's operating envelope.

    x_p uniform over the stroke, v_p uniform in +-``ENVELOPE_MAX_SPEED``, p_A and
    p_B uniform over the pressure sensors' range (0 .. 100 bar, above supply
    included). Reproducible: ``numpy.random.default_rng(seed)``.
    """
    rng = np.random.default_rng(seed)
    return np.vstack([
        rng.uniform(0.0, params.stroke, n),
        rng.uniform(-ENVELOPE_MAX_SPEED, ENVELOPE_MAX_SPEED, n),
        rng.uniform(0.0, params.pressure_sensor_max, (2, n)),
    ])


@pytest.fixture(scope="session")
def envelope_states(params: Params):
    """Factory ``envelope_states(n, seed) -> (4, n)`` array, see :func:`sample_envelope`."""
    return lambda n, seed: sample_envelope(params, n, seed)


@pytest.fixture(scope="session")
def c_libraries(tmp_path_factory) -> dict[str, GeneratedLibrary]:
    """Both committed builds, compiled with the strict flags, keyed by precision.

    Built once per session into pytest's temporary folder, with
    ``-fstack-usage`` and ``-fcallgraph-info`` so the stack and call-graph
    tests read the same objects.
    """
    root = tmp_path_factory.getbasetemp() / "clib"
    return {p: load_library(p, build_dir=root / p,
                            extra_flags=("-fstack-usage", "-fcallgraph-info=su"))
            for p in PRECISIONS}


@pytest.fixture(scope="session")
def symbolic_setup():
    """``sim.experiments.make_setup("symbolic")``: the paper's design and truth plant,
    controller evaluated by CasADi (no C build)."""
    from sim.experiments import make_setup
    return make_setup("symbolic")
