"""The PLC wrapper driven through ctypes, its safety properties, and hypothesis strategies.

Shared by the normal suite (``tests/test_safety.py``, a small derandomized
sample) and ``make fuzz`` (``tests/fuzz``: many more examples against a
build with ``-fsanitize=address,undefined``). Everything is checked against
the definitions of ``codegen.safety`` (status bits, bounds), never against
numbers typed here.
"""
from __future__ import annotations

import ctypes
import math

import numpy as np
from hypothesis import strategies as st

from codegen.safety import RETURN_CODES, SHUTOFF_FAULTS, STATUS_BITS, safety_limits, state_bounds
from codegen.wrapper import controller_layout
from design import load_params
from design.controller import GAIN_NAMES, MEAS_NAMES, MODE_NAMES, REF_NAMES, default_gains

CODE = {name: value for name, (value, _) in RETURN_CODES.items()}
BIT = {name: 1 << bit for name, (bit, _, _) in STATUS_BITS.items()}
FAULT_MASK = sum(1 << bit for bit, kind, _ in STATUS_BITS.values() if kind == "fault")
#: Faults that must drop output.enable (the shut-off valve closes).
SHUTOFF_MASK = sum(BIT[name] for name in SHUTOFF_FAULTS)
PARAMS = load_params()
LIMITS = safety_limits(PARAMS)
BOUNDS = state_bounds(LIMITS)
DEFAULT_GAINS = default_gains(PARAMS)


class Wrapper:
    """``hydrosmc_init / set_params / params_problems / step`` of one loaded library.

    Unlike :class:`cbuild.binding.Controller` nothing raises on an error code:
    the codes are what the tests look at, and NULL pointers can be passed.
    """

    def __init__(self, library):
        self.library = library
        self.types = library.wrapper_types
        self.c = library.wrapper          # argtypes/restype of init/set_params/step
        self.c.hydrosmc_params_problems.argtypes = [ctypes.POINTER(self.types["params"])]
        self.c.hydrosmc_params_problems.restype = ctypes.c_uint32
        self.real = library.real
        self.precision = library.precision

    def controller(self):
        """A zero-filled (not initialized) ``hydrosmc_controller``."""
        return self.types["controller"]()

    def params(self, values=None):
        """A ``hydrosmc_params`` with ``values`` (order GAIN_NAMES; default the design's)."""
        values = DEFAULT_GAINS if values is None else values
        struct = self.types["params"]()
        for name, value in zip(GAIN_NAMES, values, strict=True):
            setattr(struct, name, float(value))
        return struct

    def init(self, ctl, params=None, x_p0: float = 0.1) -> int:
        pointer = None if params is None else ctypes.byref(params)
        return self.c.hydrosmc_init(ctypes.byref(ctl), pointer, float(x_p0))

    def set_params(self, ctl, params) -> int:
        return self.c.hydrosmc_set_params(ctypes.byref(ctl), ctypes.byref(params))

    def problems(self, params) -> int:
        return int(self.c.hydrosmc_params_problems(ctypes.byref(params)))

    def step(self, ctl, meas, ref, modes=(1, 1, 0), cycle: int | None = None) -> tuple[int, dict]:
        """One hydrosmc_step; returns (code, outputs as a dict incl. enable and status).

        ``cycle`` is the cycle counter (default: one more than the controller's
        last one, i.e. on time)."""
        inp, out = self.types["input"](), self.types["output"]()
        for name, value in zip((*MEAS_NAMES, *REF_NAMES), (*meas, *ref), strict=True):
            setattr(inp, name, float(value))
        for name, value in zip(MODE_NAMES, modes, strict=True):
            setattr(inp, name, int(value))
        inp.cycle = (ctl.last_cycle + 1 if cycle is None else int(cycle)) % (1 << 32)
        code = self.c.hydrosmc_step(ctypes.byref(ctl), ctypes.byref(inp), ctypes.byref(out))
        return code, {name: getattr(out, name) for name, _ in out._fields_}

    def started(self, x_p0: float = 0.1, params=None):
        """A controller initialized at ``x_p0`` (asserts success)."""
        ctl = self.controller()
        assert self.init(ctl, params, x_p0) == CODE["OK"]
        return ctl


def state_of(ctl) -> np.ndarray:
    """Controller memory in the order of the state names."""
    return np.array([getattr(ctl.state, name) for name in BOUNDS])


def params_of(ctl) -> np.ndarray:
    return np.array([getattr(ctl.params, name) for name in GAIN_NAMES])


def raw_bytes(ctl) -> bytes:
    return ctypes.string_at(ctypes.addressof(ctl), ctypes.sizeof(ctl))


def check_step(code: int, out: dict, ctl, wrapper: Wrapper, params_valid: bool = True) -> None:
    """Every property of one hydrosmc_step on an initialized controller.

    * the code is OK or ERR_FAULT (never an evaluation error or other);
    * every output finite, |u| <= 1;
    * a fault bit <=> code ERR_FAULT, and then u is the safe value 0; enable
      is 0 or 1, and 0 whenever a fault of SHUTOFF_FAULTS is set;
    * the memory is finite and inside its bounds, every real of the
      bookkeeping finite, the command |last_u| <= 1, a held position inside
      the position band;
    * the active parameters pass the wrapper's own check, unless the test
      overwrote them behind the setter's back (``params_valid`` False): then
      PARAMS_INVALID must be set.
    """
    assert code in (CODE["OK"], CODE["ERR_FAULT"]), code
    for name, value in out.items():
        if name != "status":
            assert math.isfinite(value), (name, value)
    assert abs(out["u"]) <= 1.0
    faulted = (out["status"] & FAULT_MASK) != 0
    assert faulted == (code == CODE["ERR_FAULT"]), (code, hex(out["status"]))
    if faulted:
        assert out["u"] == 0.0
    assert out["enable"] in (0, 1)
    if out["status"] & SHUTOFF_MASK:
        assert out["enable"] == 0, hex(out["status"])
    for name, (low, high) in BOUNDS.items():
        value = getattr(ctl.state, name)
        # the bounds are compared in the build's precision (literal rounded once)
        low_r, high_r = wrapper.real(low).value, wrapper.real(high).value
        assert math.isfinite(value) and low_r <= value <= high_r, (name, value)
    if params_valid:
        assert wrapper.problems(ctl.params) == 0
    else:
        assert out["status"] & BIT["PARAMS_INVALID"]
    for name in BOOKKEEPING_REALS:
        assert math.isfinite(getattr(ctl, name)), name
    assert abs(ctl.last_u) <= 1.0
    if ctl.ref_holding:
        low, high = (wrapper.real(LIMITS.position_min).value,
                     wrapper.real(LIMITS.position_max).value)
        assert low <= ctl.ref_hold <= high, ctl.ref_hold


# ------------------------------------------------------------------ strategies
def any_real(width: int = 64):
    """Every float of the build's width: NaN, +-inf, subnormals, huge values."""
    return st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True, width=width)


SPECIAL = (0.0, -0.0, math.nan, math.inf, -math.inf, 5e-324, 2.2250738585072014e-308,
           1e308, -1e308, 1e-300, 3.4028234663852886e38, 1.401298464324817e-45)


def special(width: int = 64):
    values = [v for v in SPECIAL if width == 64 or not math.isfinite(v) or abs(v) < 3.5e38]
    values = [float(np.float32(v)) if width == 32 else v for v in values]
    return st.sampled_from(values)


def _interval(low: float, high: float, width: int) -> tuple[float, float]:
    """[low, high] rounded outwards to floats of ``width`` bits (hypothesis needs exact bounds)."""
    if width == 64:
        return low, high
    lo, hi = np.float32(low), np.float32(high)
    if float(lo) > low:
        lo = np.nextafter(lo, np.float32(-np.inf))
    if float(hi) < high:
        hi = np.nextafter(hi, np.float32(np.inf))
    return float(lo), float(hi)


def near(low: float, high: float, width: int = 64):
    """Values over [low, high] widened by half the span on each side (valid and just not)."""
    span = high - low
    lo, hi = _interval(low - 0.5 * span, high + 0.5 * span, width)
    return st.floats(lo, hi, allow_nan=False, width=width)


def mixed(low: float, high: float, width: int = 64):
    """Mostly plausible values, with the whole float range and special values mixed in."""
    return st.one_of(near(low, high, width), near(low, high, width), any_real(width),
                     special(width))


def measurement(width: int = 64):
    """(x_p, p_A, p_B)."""
    L = LIMITS
    return st.tuples(mixed(L.position_min, L.position_max, width),
                     mixed(L.pressure_min, L.pressure_max, width),
                     mixed(L.pressure_min, L.pressure_max, width))


def reference(width: int = 64):
    """(x_d, dx_d, ddx_d)."""
    L = LIMITS
    return st.tuples(mixed(L.position_min, L.position_max, width),
                     mixed(-L.reference_speed, L.reference_speed, width),
                     mixed(-L.acceleration_bound, L.acceleration_bound, width))


def modes():
    flag = st.one_of(st.sampled_from([0, 1]), st.integers(-2 ** 31, 2 ** 31 - 1))
    return st.tuples(flag, flag, flag)


def parameter_set(width: int = 64):
    """Nine run-time parameters: around the defaults, or anything."""
    def one(default):
        lo, hi = _interval(0.1 * default, 10 * default, width) if default > 0 else (0.0, 100.0)
        return st.one_of(st.floats(lo, hi, width=width), any_real(width), special(width))
    return st.tuples(*[one(float(g)) for g in DEFAULT_GAINS])


#: Every real of hydrosmc_controller outside the state and the parameters.
BOOKKEEPING_REALS = tuple(name for name, kind in controller_layout() if kind == "real")
#: Fields a corruption action may overwrite behind the API (the structs are public).
REAL_FIELDS = (*BOUNDS, *BOOKKEEPING_REALS)
COUNTER_FIELDS = tuple(name for name, kind in controller_layout()
                       if kind == "uint32" and name not in ("initialized", "params_check"))


def cycle_step():
    """How far the cycle counter moves: mostly on time, sometimes missed, repeated or anything."""
    return st.one_of(st.just(1), st.just(1), st.just(1), st.sampled_from([0, 2, 3]),
                     st.integers(0, 2 ** 32 - 1))


def sample(width: int = 64):
    """One action on a running controller: a step, a burst of healthy samples, a
    parameter change, memory overwritten behind the API, or a restart (init)."""
    step = st.tuples(st.just("step"), measurement(width), reference(width), modes(), cycle_step())
    # a burst of healthy samples, one of them (if its index is in the burst) a missed cycle
    healthy = st.tuples(st.just("healthy"), st.integers(1, 40), st.integers(0, 60))
    change = st.tuples(st.just("params"), parameter_set(width))
    corrupt = st.one_of(
        st.tuples(st.just("corrupt"), st.sampled_from(REAL_FIELDS + GAIN_NAMES),
                  st.one_of(any_real(width), special(width))),
        st.tuples(st.just("corrupt"), st.sampled_from(COUNTER_FIELDS),
                  st.integers(0, 2 ** 32 - 1)))
    restart = st.tuples(st.just("init"), st.floats(0.1, 0.9))
    return st.one_of(step, step, step, step, healthy, change, corrupt, restart)


def healthy_sample(x: float):
    """A valid sample of a piston at rest at ``x`` holding a load, the reference
    there: what the model checks accept (no motion, no flow)."""
    p_b = 0.5 * PARAMS.supply_pressure
    p_a = p_b * PARAMS.area_ratio + 0.1 * PARAMS.supply_pressure
    return (x, p_a, p_b), (x, 0.0, 0.0)


def run_sequence(wrapper: Wrapper, x_p0: float, actions, warm_up: int = 30,
                 seen: set | None = None) -> None:
    """Start a controller, warm it up, apply ``actions``; check every property.

    ``seen`` collects every status word (for the fuzz's coverage report).
    """
    seen = set() if seen is None else seen
    ctl = wrapper.controller()
    code = wrapper.init(ctl, None, x_p0)
    valid = LIMITS.position_min <= wrapper.real(x_p0).value <= LIMITS.position_max
    assert code == (CODE["OK"] if valid else CODE["ERR_RANGE"]), (x_p0, code)
    if not valid:
        code, out = wrapper.step(ctl, (0.1, 0.0, 0.0), (0.1, 0.0, 0.0))
        assert code == CODE["ERR_NOT_INITIALIZED"] and out["u"] == 0.0
        seen.add(out["status"])
        return
    params_valid = True
    rest = float(np.clip(wrapper.real(x_p0).value, LIMITS.soft_min, LIMITS.soft_max))
    if rest != wrapper.real(x_p0).value:      # start inside the soft limits, at rest
        assert wrapper.init(ctl, None, rest) == CODE["OK"]

    def healthy(count, missed=-1):
        for k in range(count):
            meas, ref = healthy_sample(rest)
            result = wrapper.step(ctl, meas, ref, cycle=ctl.last_cycle + (2 if k == missed else 1))
            check_step(*result, ctl, wrapper, params_valid)
            seen.add(result[1]["status"])

    healthy(warm_up)
    for action in actions:
        if action[0] == "step":
            _, meas, ref, flags, advance = action
            result = wrapper.step(ctl, meas, ref, flags, ctl.last_cycle + advance)
            check_step(*result, ctl, wrapper, params_valid)
            seen.add(result[1]["status"])
        elif action[0] == "healthy":
            healthy(action[1], action[2])
        elif action[0] == "init":
            rest = LIMITS.soft_min + action[1] * (LIMITS.soft_max - LIMITS.soft_min)
            params = wrapper.params(params_of(ctl)) if params_valid else None
            assert wrapper.init(ctl, params, rest) == CODE["OK"]
            params_valid = True
        elif action[0] == "corrupt":
            _, name, value = action
            target = ctl.params if name in GAIN_NAMES else (
                ctl.state if name in BOUNDS else ctl)
            setattr(target, name, value)
            params_valid = wrapper.problems(ctl.params) == 0
        else:
            before = params_of(ctl)
            request = wrapper.params(action[1])
            code = wrapper.set_params(ctl, request)
            if wrapper.problems(request) == 0:
                assert code == CODE["OK"]
                params_valid = True
            else:
                assert code == CODE["ERR_PARAMS"]
                assert np.array_equal(params_of(ctl), before, equal_nan=True)
