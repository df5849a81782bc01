"""How the paper's experiments scale to another machine: the one definition of the rules.

The paper's experiments are in metres and newtons of its 0.47 m, 1.2 kN
bench; on another machine they are meaningless. The scaled ones
keep their shape and set their size from the machine (SI):

* the sine-squared move covers :data:`MOVE_FRACTION` of the stroke about
  mid-stroke, extending, with its peak speed ``pi span / (2 T)`` equal to
  :data:`SPEED_FRACTION` of the valve-limited no-load speed that way;
* the sine has the amplitude :data:`SINE_FRACTION` of the stroke about
  mid-stroke and its peak speed ``2 pi f a`` is :data:`SPEED_FRACTION` of the
  slower no-load speed;
* the loads peak at :data:`LOAD_FRACTION` of the machine's largest load;
* the friction identification uses the paper's sines
  (``design.friction_id.IDENTIFICATION_SINES``) scaled to at most
  :data:`IDENTIFICATION_STROKE_FRACTION` of the stroke and a peak speed of at
  most :data:`IDENTIFICATION_SPEED_FRACTION` of the slower no-load speed.

``sim.machine`` writes a machine's experiments file with these rules, and the
design studies (``design.analysis.observer_study``) run a machine with them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .derived import machine_numbers
from .friction_id import IDENTIFICATION_SINES
from .parameters import Params

MOVE_FRACTION = 0.20            #: sine-squared move: share of the stroke
SPEED_FRACTION = 0.30           #: peak reference speed over the valve-limited no-load speed
SINE_FRACTION = 0.04            #: sine amplitude: share of the stroke
LOAD_FRACTION = 0.50            #: load peak over the machine's largest load
IDENTIFICATION_STROKE_FRACTION = 0.17   #: the paper's sines add up to 0.08 m, 17 % of 0.47 m
IDENTIFICATION_SPEED_FRACTION = 0.5     #: of the slower no-load speed


@dataclass(frozen=True)
class ScaledMotions:
    """The scaled references of one machine (SI).

    Attributes
    ----------
    move_from, move_to, move_time : float
        Sine-squared move [m, m, s].
    sine_offset, sine_amplitude, sine_frequency_hz : float
        Sine [m, m, Hz].
    identification_scale : float
        Factor on the paper's identification sines [-].
    """

    move_from: float
    move_to: float
    move_time: float
    sine_offset: float
    sine_amplitude: float
    sine_frequency_hz: float
    identification_scale: float


def scaled_motions(params: Params) -> ScaledMotions:
    """The references of the module docstring for ``params``."""
    numbers = machine_numbers(params)
    stroke, middle = params.stroke, 0.5 * params.stroke
    slow = min(numbers.extend_speed, numbers.retract_speed)
    span = MOVE_FRACTION * stroke
    amplitude = SINE_FRACTION * stroke
    amplitudes, frequencies = zip(*IDENTIFICATION_SINES, strict=True)
    sine_speed = sum(2 * math.pi * a * f for a, f in zip(amplitudes, frequencies, strict=True))
    return ScaledMotions(
        move_from=middle - span / 2, move_to=middle + span / 2,
        move_time=math.pi * span / (2.0 * SPEED_FRACTION * numbers.extend_speed),
        sine_offset=middle, sine_amplitude=amplitude,
        sine_frequency_hz=SPEED_FRACTION * slow / (2 * math.pi * amplitude),
        identification_scale=min(IDENTIFICATION_STROKE_FRACTION * stroke / sum(amplitudes),
                                 IDENTIFICATION_SPEED_FRACTION * slow / sine_speed))
