"""Experiments as data: the paper's file reproduces the experiments it replaced, bit for bit,
and a bad experiments file is one line naming the file, the experiment and the key.

``TODAY`` below is the code that defined the paper's experiments before they
became data (sim/experiments.py, experiment_spec), kept here verbatim as the
reference the file is checked against.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from design.friction_id import IDENTIFICATION_SINES
from sim.closed_loop import sample_times
from sim.experiment_file import (
    PAPER_EXPERIMENTS,
    ExperimentFileError,
    check_fits,
    load_experiments,
)
from sim.experiments import experiment_spec, loop_inputs, run_load_experiment
from sim.references import LoadProfile, SampledTrajectory, SineSquared, Steps, SumOfSines

PAPER_TEXT = PAPER_EXPERIMENTS.read_text(encoding="utf-8")


@pytest.fixture(scope="module")
def c_setup():
    """The paper's bench with the committed generated_c/double in the loop."""
    from sim.experiments import make_setup
    return make_setup("c")


def today(name: str, stroke: float):
    """(title, duration, start, reference, load, evaluation_start) as the code defined them."""
    if name == "friction-id":
        middle = stroke / 2
        amplitudes, frequencies_hz = zip(*IDENTIFICATION_SINES, strict=True)
        return ("Friction identification (Figs. 3, 4)", 30.0, middle,
                SumOfSines(middle, amplitudes, frequencies_hz, start_time=0.5, fade=1.0),
                LoadProfile(), 2.0)
    if name == "sine-squared":
        return ("Sine-squared move under a sinusoidal load (Fig. 6)", 6.0, 0.10,
                SineSquared(0.10, 0.18, start_time=1.5, move_duration=2.0),
                LoadProfile(mean=200.0, amplitude=300.0, frequency_hz=0.5, start_time=0.0,
                            fade=1.0), 1.0)
    return ("Sinusoidal reference under an almost constant load (Fig. 7)", 6.0, 0.10,
            SumOfSines(0.10, (0.02,), (1.0,), start_time=1.0, fade=0.5),
            LoadProfile(mean=500.0, amplitude=25.0, frequency_hz=1.0, start_time=0.0, fade=0.8),
            1.0)


@pytest.mark.parametrize("name", ["friction-id", "sine-squared", "sinusoidal"])
def test_paper_file_is_todays_experiments(name, symbolic_setup):
    spec = experiment_spec(name, symbolic_setup.params.stroke)
    title, duration, start, reference, load, evaluation = today(name, symbolic_setup.params.stroke)
    assert (spec.title, spec.duration, spec.start_position, spec.evaluation_start) == (
        title, duration, start, evaluation)
    assert spec.reference == reference and spec.load == load      # same objects, same floats
    assert spec.kind == ("friction-id" if name == "friction-id" else "load")
    assert spec.friction == "identified"
    # the sampled inputs of a run are bit-identical
    old = dataclasses.replace(spec, reference=reference, load=load)
    gains = symbolic_setup.gains
    new_inputs = loop_inputs(symbolic_setup, spec, gains, (1.0, 1.0, 0.0))
    old_inputs = loop_inputs(symbolic_setup, old, gains, (1.0, 1.0, 0.0))
    for field in ("time", "reference", "load_reference", "x0", "controller_state0"):
        assert np.array_equal(getattr(new_inputs, field), getattr(old_inputs, field)), field


@pytest.mark.slow
def test_paper_load_runs_are_bit_identical_to_todays(c_setup):
    """Generated C in the loop: the file's experiment 1 and today's give the same log."""
    spec = experiment_spec("sine-squared")
    title, duration, start, reference, load, evaluation = today("sine-squared", 0.47)
    old = dataclasses.replace(spec, reference=reference, load=load)
    new_result = run_load_experiment(c_setup, spec, friction=(83.3, 20.0))
    old_result = run_load_experiment(c_setup, old, friction=(83.3, 20.0))
    for variant, log in new_result.logs.items():
        for name, value in log.arrays().items():
            assert np.array_equal(value, old_result.logs[variant].arrays()[name]), name
        assert new_result.metrics[variant] == old_result.metrics[variant]


def test_reference_types_have_their_derivatives():
    time = np.linspace(0.0, 4.0, 4001)
    for reference in (Steps(0.1, (1.0, 2.5), (0.2, 0.15), rise_time=0.4),
                      SampledTrajectory((0.0, 1.0, 2.0, 3.0), (0.1, 0.2, 0.2, 0.12))):
        x, dx, ddx = reference(time)
        # central differences of x and dx; 1 ms grid: error O(h^2 x''') well below 1e-3
        np.testing.assert_allclose(np.gradient(x, time)[1:-1], dx[1:-1], atol=2e-3)
    x, dx, ddx = Steps(0.1, (1.0,), (0.3,))(time)           # a pure step
    assert x[time < 1.0].max() == 0.1 and x[time >= 1.0].min() == 0.3 and not dx.any()


def _write(tmp_path, text, name="experiments.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.parametrize("old,new,needle", [
    ('duration = 6.0', 'duration = "6"', "duration must be a finite number"),
    ('type = "sine-squared"', 'type = "ramp"', "type = 'ramp'"),
    ('from = 0.10', 'start = 0.10', "unknown key start"),
    ('kind = "load"', 'kind = "move"', "kind = 'move'"),
    ('evaluation_start = 1.0', 'evaluation_start = 7.0', "not before the end"),
    ('friction = "identified"', 'friction = "guessed"', "friction = 'guessed'"),
])
def test_bad_experiment_file_names_file_experiment_and_key(tmp_path, old, new, needle):
    text = PAPER_TEXT.replace(old, new, 1)
    assert text != PAPER_TEXT
    path = _write(tmp_path, text)
    with pytest.raises(ExperimentFileError) as info:
        load_experiments(path)
    message = str(info.value)
    assert str(path) in message and needle in message and "\n" not in message


def test_identified_friction_needs_an_identification_run(tmp_path):
    text = PAPER_TEXT[PAPER_TEXT.index("[sine-squared]"):]
    with pytest.raises(ExperimentFileError, match="needs a friction-id experiment"):
        load_experiments(_write(tmp_path, text))


def test_csv_reference_is_read_relative_to_the_file(tmp_path):
    (tmp_path / "path.csv").write_text("t,x\n0,0.1\n1,0.2\n2,0.2\n", encoding="utf-8")
    path = _write(tmp_path, """
[trace]
kind = "load"
friction = "nominal"
duration = 3.0
start_position = 0.1
[trace.reference]
type = "csv"
file = "path.csv"
""")
    spec = load_experiments(path)["trace"]
    x, _, _ = spec.reference(np.array([0.0, 1.0, 2.5]))
    np.testing.assert_allclose(x, [0.1, 0.2, 0.2], rtol=0, atol=1e-15)  # knots hit exactly
    (tmp_path / "path.csv").write_text("time,pos\n0,1\n", encoding="utf-8")
    with pytest.raises(ExperimentFileError, match="columns t"):
        load_experiments(path)


def test_an_experiment_that_leaves_the_stroke_is_refused():
    spec = experiment_spec("sine-squared")
    with pytest.raises(ExperimentFileError, match="outside the stroke 0 .. 0.15 m"):
        check_fits(spec, 0.15)
    time = sample_times(spec.duration, 1e-3)
    assert np.max(spec.reference(time)[0]) == pytest.approx(0.18)
