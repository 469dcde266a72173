"""The env's action spaces and their decoding into DeepRacer's (steering, speed) commands.

Also the checks of what a caller hands the envs per episode and per step (start poses).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from racing.errors import RacingError
from racing.sim.dynamics import CarConfig

# DeepRacer-like default discrete action space: 5 steering angles x 2 speeds.
DEFAULT_DISCRETE_ACTIONS: tuple[tuple[float, float], ...] = tuple(
    (steer, speed) for steer in (-30.0, -15.0, 0.0, 15.0, 30.0) for speed in (1.0, 2.0)
)


class ActionMap:
    """Turns an env action (Box or Discrete) into a (steering deg, speed m/s) command."""

    def __init__(
        self,
        action_space: str | Sequence[Sequence[float]],
        speed_range: tuple[float, float],
        car: CarConfig,
        steering_range: tuple[float, float] | None = None,
    ) -> None:
        if isinstance(action_space, str) and action_space == "continuous":
            lo, hi = speed_range
            if not car.min_speed <= lo < hi <= car.max_speed:
                raise RacingError(
                    f"speed_range must satisfy {car.min_speed} <= low < high <= {car.max_speed}, got {speed_range}"
                )
            top = car.max_steering_deg
            s_lo, s_hi = steering_range if steering_range is not None else (-top, top)
            if not -top <= s_lo < s_hi <= top:
                raise RacingError(
                    f"steering_range must satisfy {-top} <= low < high <= {top}, got {steering_range}"
                )
            self.table: NDArray[np.float64] | None = None
            # Learners want a normalised Box; the physical ranges live here.
            self.low = np.array([float(s_lo), lo])
            self.high = np.array([float(s_hi), hi])
            self._bounds = (float(s_lo), float(lo), float(s_hi), float(hi))
            self.space: spaces.Space[Any] = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        else:
            table = (
                np.asarray(DEFAULT_DISCRETE_ACTIONS, dtype=np.float64)
                if isinstance(action_space, str) and action_space == "discrete"
                else np.asarray(action_space, dtype=np.float64)
            )
            if table.ndim != 2 or table.shape[1] != 2 or len(table) < 1:
                raise RacingError(
                    f"action_space must be 'continuous', 'discrete' or a list of (steering, speed) pairs, got {action_space!r}"
                )
            self.table = table
            self.space = spaces.Discrete(len(table))

    def __call__(self, action: Any) -> tuple[float, float]:
        if self.table is not None:
            a = self._discrete_index(action)
            steer, speed = self.table[a]
            return float(steer), float(speed)
        if isinstance(action, np.ndarray) and action.shape == (2,) and action.dtype.kind == "f":
            # The common case, without building a new array.
            v0, v1 = action.tolist()
        else:
            arr = np.asarray(action, dtype=np.float64).reshape(-1)
            if arr.shape != (2,):
                raise RacingError(
                    f"continuous action must be 2 finite numbers (steering, speed), got {action!r}"
                )
            v0, v1 = float(arr[0]), float(arr[1])
        if not (math.isfinite(v0) and math.isfinite(v1)):
            raise RacingError(
                f"continuous action must be 2 finite numbers (steering, speed), got {action!r}"
            )
        a0 = min(max(v0, -1.0), 1.0)
        a1 = min(max(v1, -1.0), 1.0)
        lo0, lo1, hi0, hi1 = self._bounds
        return (
            lo0 + (a0 + 1.0) / 2.0 * (hi0 - lo0),
            lo1 + (a1 + 1.0) / 2.0 * (hi1 - lo1),
        )

    def _discrete_index(self, action: Any) -> int:
        """The table index of a discrete action: one whole number in range, else one line."""
        n = 0 if self.table is None else len(self.table)
        if isinstance(action, (int, np.integer)) and not isinstance(action, bool):
            a = int(action)
        else:
            arr = np.asarray(action) if not isinstance(action, str) else np.asarray(None)
            value = arr.reshape(()).item() if arr.size == 1 and arr.dtype.kind in "iuf" else None
            if value is None or not math.isfinite(value) or value != int(value):
                raise RacingError(
                    f"discrete action must be one whole number in [0, {n}), got {action!r}"
                )
            a = int(value)
        if not 0 <= a < n:
            raise RacingError(f"discrete action {a} out of range [0, {n})")
        return a

    def encode(self, steering_deg: float, speed: float) -> Any:
        """The env action for a physical (steering deg, speed m/s) command (continuous),
        or the index of the nearest table entry (discrete)."""
        if self.table is not None:
            return int(np.argmin(np.abs(self.table - [steering_deg, speed]).sum(axis=1)))
        phys = np.clip([steering_deg, speed], self.low, self.high)
        return (2.0 * (phys - self.low) / (self.high - self.low) - 1.0).astype(np.float32)


def pose_option(value: Any, cars: int, key: str) -> NDArray[np.float64]:
    """A reset option's start pose(s) as (cars, 3) finite (x, y, yaw) rows, else one line."""
    try:
        poses = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        poses = np.full(1, np.nan)
    want = "(x, y, yaw)" if cars == 1 else f"{cars} rows of (x, y, yaw)"
    if poses.size != 3 * cars or not np.isfinite(poses).all():
        raise RacingError(f'reset options["{key}"] must be {want}, finite numbers; got {value!r}')
    return poses.reshape(cars, 3)


def reset_poses(options: dict[str, Any] | None, cars: int) -> NDArray[np.float64] | None:
    """The start poses a reset's ``options["poses"]`` fixes (None: the env draws them).

    Both envs read the one name ``poses``; the single-car env's older ``pose`` is still
    read, so a caller written for either name keeps working."""
    if not options:
        return None
    for key in ("poses", "pose"):
        if key in options:
            return pose_option(options[key], cars, key)
    return None
