"""Rewards: DeepRacer-style reward functions and named reward-term vectors.

Every step the env computes a vector of named reward *terms* (see
:data:`TERM_NAMES`) for each car; the reward is always a weighting of those
terms, ``reward = sum(weights[k] * terms[k])``. A plain DeepRacer
``reward_function(params)`` enters as the term ``"function"`` with weight 1, so
the same rule covers built-in term weightings, built-in reward functions and a
user's own reward file. The robust learner builds its uncertainty sets from
these same terms, which is why the reward is never anything but their weighting.
"""

from __future__ import annotations

import dis
import importlib.util
import logging
import math
import numbers
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from racing.errors import RacingError, StopRequested

RewardFunction = Callable[[dict[str, Any]], float]

# Reward terms, per car and per step:
#   progress   lap progress gained this step, in percent points (a full lap sums to 100)
#   speed      commanded speed / max speed, in [0, 1]
#   center     1 at the centre line, 0 at a border or beyond
#   heading    cosine of the angle between the car and the track direction
#   offtrack   1 on the step the car leaves the track
#   crash      1 on a step with a contact with a box or another car
#   overtake   cars passed minus cars that passed us this step (races)
#   lap        1 on the step a lap is completed
#   proximity  closeness to the nearest object, 1 - d / 1 m, clipped to [0, 1]
#   step       1 every step (a negative weight is a time penalty)
#   function   the value of a DeepRacer reward_function(params), when one is configured
#   steer_change  |commanded steering - the step before's| / the full steering range, in
#              [0, 1] (a negative weight asks for smooth steering rather than a zig-zag)
TERM_NAMES: tuple[str, ...] = (
    "progress",
    "speed",
    "center",
    "heading",
    "offtrack",
    "crash",
    "overtake",
    "lap",
    "proximity",
    "step",
    "function",
    "steer_change",
)

DEFAULT_WEIGHTS: dict[str, float] = {
    "progress": 1.0,
    "center": 0.05,
    "offtrack": -10.0,
    "crash": -10.0,
    "lap": 10.0,
}


class RewardFunctionError(RacingError):
    """A reward function could not be loaded, raised, or returned a non-finite value."""


def load_reward_file(path: str | Path) -> RewardFunction:
    """Load ``reward_function`` from a DeepRacer reward file, unchanged."""
    p = Path(path)
    if not p.is_file():
        raise RewardFunctionError(f"{p}: reward file not found")
    module_spec = importlib.util.spec_from_file_location(f"_reward_{p.stem}", p)
    if module_spec is None or module_spec.loader is None:
        raise RewardFunctionError(f"{p}: not a Python file")
    module = importlib.util.module_from_spec(module_spec)
    try:
        module_spec.loader.exec_module(module)
    except (KeyboardInterrupt, StopRequested):
        raise
    except BaseException as exc:  # a user's file may raise anything at import, sys.exit too
        raise RewardFunctionError(f"{p}: importing failed: {_what(exc)}") from exc
    fn = getattr(module, "reward_function", None)
    if not callable(fn):
        raise RewardFunctionError(f"{p}: defines no reward_function(params)")
    fn.__reward_source__ = str(p)
    return fn


def _what(exc: BaseException) -> str:
    """One line about an exception from user code (``sys.exit(3)`` said as such)."""
    if isinstance(exc, SystemExit):
        return f"it called sys.exit({exc.code!r})"
    text = str(exc).splitlines()[0] if str(exc) else ""
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


_RAISE = dis.opmap["RAISE_VARARGS"]


def _raised_by_reward_code(exc: KeyboardInterrupt, fn: RewardFunction) -> bool:
    """Whether a ``raise KeyboardInterrupt`` statement in the reward function's own
    file raised ``exc``, not a Ctrl-C or a stop signal (which must still stop the run).

    A signal's KeyboardInterrupt is raised either by a Python handler (its innermost
    frame is the handler's, in another file) or by Python's default SIGINT handler,
    which raises it at whatever instruction the interpreter checked for signals, never
    at a ``raise`` instruction. So the exception is the reward's own only when its
    innermost frame is in the reward's file and stopped at a ``raise``.
    """
    code = getattr(fn, "__code__", None)
    tb = exc.__traceback__
    if code is None or tb is None:
        return False
    while tb.tb_next is not None:
        tb = tb.tb_next
    frame_code = tb.tb_frame.f_code
    if frame_code.co_filename != code.co_filename:
        return False
    raw = frame_code.co_code
    return 0 <= tb.tb_lasti < len(raw) and raw[tb.tb_lasti] == _RAISE


def _fresh(value: Any) -> Any:
    """A copy of a params value: lists and dicts anew (so user code cannot change what
    the next step or another car sees), immutable scalars and tuples shared."""
    if isinstance(value, list):
        return [_fresh(v) for v in value]
    if isinstance(value, dict):
        return {k: _fresh(v) for k, v in value.items()}
    return value


#: A reward call slower than this on average (over SLOW_REWARD_CALLS calls) or once
#: slower than SLOW_REWARD_ONCE_S is reported: the simulator's own step costs ~1 ms.
SLOW_REWARD_S = 0.010
SLOW_REWARD_CALLS = 20
SLOW_REWARD_ONCE_S = 0.5
_log = logging.getLogger("racing.rewards")


@dataclass
class _Timing:
    calls: int = 0
    seconds: float = 0.0
    warned: bool = False


_TIMINGS: dict[int, _Timing] = {}


def _timing(fn: RewardFunction) -> _Timing:
    t = getattr(fn, "__reward_timing__", None)
    if isinstance(t, _Timing):
        return t
    t = _Timing()
    try:
        fn.__reward_timing__ = t  # type: ignore[attr-defined]
    except (AttributeError, TypeError):  # a builtin or a bound method: keep it here
        t = _TIMINGS.setdefault(id(fn), t)
    return t


def call_reward_function(fn: RewardFunction, params: dict[str, Any]) -> float:
    """Call a reward function on a copy of ``params`` and check that it returned a
    finite real number (not a bool or a string); a slow function is reported once."""
    name = getattr(fn, "__reward_source__", getattr(fn, "__name__", repr(fn)))
    step = params.get("steps")
    timing = _timing(fn)
    t0 = time.perf_counter()
    try:
        value = fn(_fresh(params))
    except KeyboardInterrupt as exc:
        if _raised_by_reward_code(exc, fn):
            raise RewardFunctionError(
                f"reward function {name} raised KeyboardInterrupt at step {step}"
            ) from exc
        raise
    except StopRequested:
        raise
    except BaseException as exc:  # SystemExit and friends too: one line, not an exit
        raise RewardFunctionError(
            f"reward function {name} failed at step {step}: {_what(exc)}"
        ) from exc
    dt = time.perf_counter() - t0
    timing.calls += 1
    timing.seconds += dt
    if not timing.warned and (
        dt > SLOW_REWARD_ONCE_S
        or (timing.calls >= SLOW_REWARD_CALLS and timing.seconds / timing.calls > SLOW_REWARD_S)
    ):
        timing.warned = True
        per = timing.seconds / timing.calls
        _log.warning(
            "reward function %s is slow: %.3g s per call over %d call(s) (more than %g ms); "
            "every env step calls it once per car",
            name,
            per,
            timing.calls,
            SLOW_REWARD_S * 1e3,
        )
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise RewardFunctionError(
            f"reward function {name} returned {_short(value)} at step {step}, not a real number"
        )
    out = float(value)
    if not math.isfinite(out):
        raise RewardFunctionError(f"reward function {name} returned {out} at step {step}")
    return out


def _short(value: Any) -> str:
    text = repr(value)
    text = text if len(text) <= 40 else text[:37] + "..."
    return f"{type(value).__name__} {text}"


# ---------------------------------------------------------------------- built-in functions
def center_line_reward(params: dict[str, Any]) -> float:
    """Follow the centre line: three bands of distance from the centre (DeepRacer's example 1)."""
    half = params["track_width"] / 2
    d = params["distance_from_center"]
    if params["is_offtrack"] or d > half:
        return 1e-3
    if d <= 0.1 * half:
        return 1.0
    if d <= 0.25 * half:
        return 0.5
    if d <= 0.5 * half:
        return 0.1
    return 1e-3


def progress_speed_reward(params: dict[str, Any]) -> float:
    """Go fast while staying on the road: speed fraction, scaled by how centred the car is."""
    if params["is_offtrack"] or not params["all_wheels_on_track"]:
        return 1e-3
    half = params["track_width"] / 2
    centred = max(0.0, 1.0 - params["distance_from_center"] / half)
    return float(1e-3 + (params["speed"] / 4.0) * (0.5 + 0.5 * centred))


def _object_ahead(params: dict[str, Any]) -> int | None:
    """Index of the next object ahead along the track, or None without objects."""
    closest = params.get("closest_objects", [-1, -1])
    if not params.get("objects_location") or closest[1] < 0:
        return None
    return int(closest[1])


def bubble_reward(params: dict[str, Any], bubble_radius: float = 0.8) -> float:
    """Object avoidance with a "bubble": full reward on the road, shrinking to zero as
    the car closes on the next object ahead *in its own lane* inside the bubble radius;
    passing an object in the other lane costs nothing."""
    if params["is_offtrack"] or params["is_crashed"] or not params["all_wheels_on_track"]:
        return 1e-3
    reward = 1.0
    k = _object_ahead(params)
    if k is not None:
        ox, oy = params["objects_location"][k]
        d = math.hypot(ox - params["x"], oy - params["y"])
        same_lane = params["objects_left_of_center"][k] == params["is_left_of_center"]
        if same_lane and d < bubble_radius:
            reward *= (d / bubble_radius) ** 2
    return float(max(reward, 1e-3))


def make_safe_angle_reward(safe_angle_deg: float = 45.0, horizon: float = 2.0) -> RewardFunction:
    """A safe-angle reward: penalise heading toward an object ahead (within `horizon` m)
    whose bearing from the car's heading is inside +-`safe_angle_deg`."""
    if not 0 < safe_angle_deg < 90:
        raise RacingError(f"safe angle must be in (0, 90) degrees, got {safe_angle_deg}")

    def safe_angle_reward(params: dict[str, Any]) -> float:
        if params["is_offtrack"] or params["is_crashed"] or not params["all_wheels_on_track"]:
            return 1e-3
        reward = 1.0
        yaw = math.radians(params["heading"])
        for ox, oy in params.get("objects_location", []):
            dx, dy = ox - params["x"], oy - params["y"]
            fwd = dx * math.cos(yaw) + dy * math.sin(yaw)
            dist = math.hypot(dx, dy)
            if fwd <= 0 or dist > horizon:
                continue
            bearing = abs(math.degrees(math.atan2(-dx * math.sin(yaw) + dy * math.cos(yaw), fwd)))
            if bearing < safe_angle_deg:
                # Heading straight at it scores 0; at the edge of the safe cone, full reward.
                reward = min(reward, bearing / safe_angle_deg)
        return float(max(reward, 1e-3))

    safe_angle_reward.__name__ = f"safe_angle_{safe_angle_deg:g}"
    return safe_angle_reward


safe_angle_reward = make_safe_angle_reward(45.0)


def relative_information_reward(params: dict[str, Any], safe_distance: float = 1.0) -> float:
    """Racing with relative information about the nearest car (distance, heading, speed):
    the progress-and-speed reward, reduced when closing fast on a car ahead that we are
    pointed at inside `safe_distance`, with a bonus for leading the race."""
    base = progress_speed_reward(params)
    if params["is_crashed"]:
        return 1e-3
    k = params.get("closest_car", -1)
    if k is None or k < 0:
        return base
    fwd, left = params["other_cars_location"][k]
    dist = params["other_cars_distance"][k]
    closing = -params["other_cars_speed"][k]  # > 0 when we are faster than it
    factor = 1.0
    if fwd > 0 and dist < safe_distance and abs(math.degrees(math.atan2(left, fwd))) < 30.0:
        factor = (dist / safe_distance) * (0.5 if closing > 0 else 1.0)
    lead_bonus = 0.2 if params.get("race_position", 1) == 1 else 0.0
    return float(max(base * factor + lead_bonus * base, 1e-3))


BUILTIN_FUNCTIONS: dict[str, RewardFunction] = {
    "center_line": center_line_reward,
    "progress_speed": progress_speed_reward,
    "bubble": bubble_reward,
    "safe_angle": safe_angle_reward,
    "safe_angle_30": make_safe_angle_reward(30.0),
    "relative_information": relative_information_reward,
}


@dataclass
class RewardConfig:
    """How a car's reward is made from its terms: weights, plus an optional reward function."""

    weights: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_WEIGHTS))
    function: RewardFunction | None = None

    def __post_init__(self) -> None:
        unknown = sorted(set(self.weights) - set(TERM_NAMES))
        if unknown:
            raise RacingError(f"unknown reward term(s) {unknown}; valid terms: {list(TERM_NAMES)}")
        for k, w in self.weights.items():
            if not math.isfinite(float(w)):
                raise RacingError(f"reward weight {k!r} must be finite, got {w}")
        if self.function is not None:
            self.weights.setdefault("function", 1.0)

    def weight_vector(self) -> list[float]:
        """The weights in TERM_NAMES order, 0 for absent terms."""
        return [float(self.weights.get(k, 0.0)) for k in TERM_NAMES]

    def combine(self, terms: Mapping[str, float]) -> float:
        """The car's reward: the weighted sum of its terms."""
        w = self.weights
        # Absent weights are zero: skipping them gives the same sum, in TERM_NAMES order.
        return float(sum(w[k] * terms[k] for k in TERM_NAMES if k in w))


def make_reward_config(reward: Any) -> RewardConfig:
    """A RewardConfig from a preset value: a RewardConfig, a term-weight dict, a built-in
    function name, "terms" (the default weights), a path to a reward file, or a callable."""
    if isinstance(reward, RewardConfig):
        return reward
    if reward is None or reward == "terms":
        return RewardConfig()
    if isinstance(reward, Mapping):
        return RewardConfig(weights={str(k): float(v) for k, v in reward.items()})
    if callable(reward):
        return RewardConfig(weights={}, function=reward)
    if isinstance(reward, str | Path):
        text = str(reward)
        if text in BUILTIN_FUNCTIONS:
            return RewardConfig(weights={}, function=BUILTIN_FUNCTIONS[text])
        if text.endswith(".py") or Path(text).exists():
            return RewardConfig(weights={}, function=load_reward_file(text))
        raise RacingError(
            f"unknown reward {text!r}; use a term-weight table, 'terms', a path to a reward .py file, "
            f"or one of {sorted(BUILTIN_FUNCTIONS)}"
        )
    raise RacingError(
        f"reward must be a name, a path, a dict of term weights or a callable, got {type(reward).__name__}"
    )


def compute_terms(
    params: dict[str, Any],
    *,
    progress_delta: float,
    max_speed: float,
    heading_error_rad: float,
    lap_completed: bool,
    overtakes: int,
    nearest_object_distance: float | None,
    function_value: float,
    steering_change_deg: float = 0.0,
    max_steering_deg: float = 30.0,
) -> dict[str, float]:
    """The named reward terms of one car for one step (see TERM_NAMES)."""
    half = max(params["track_width"] / 2, 1e-6)
    proximity = (
        0.0 if nearest_object_distance is None else max(0.0, 1.0 - nearest_object_distance / 1.0)
    )
    return {
        "progress": float(progress_delta),
        "speed": float(params["speed"]) / max_speed,
        "center": max(0.0, 1.0 - float(params["distance_from_center"]) / half),
        "heading": math.cos(heading_error_rad),
        "offtrack": 1.0 if params["is_offtrack"] else 0.0,
        "crash": 1.0 if params["is_crashed"] else 0.0,
        "overtake": float(overtakes),
        "lap": 1.0 if lap_completed else 0.0,
        "proximity": proximity,
        "step": 1.0,
        "function": float(function_value),
        "steer_change": min(1.0, float(steering_change_deg) / (2.0 * max_steering_deg)),
    }
