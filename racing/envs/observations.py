"""Observation spaces of the envs and the frame stacker behind ``frame_stack``."""

from __future__ import annotations

from collections import deque
from typing import Any, Literal

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from racing.errors import RacingError
from racing.sensing.camera_config import CameraConfig
from racing.sensing.features import CAR_FEATURE_DIM, FEATURE_BOUND

ObservationKind = Literal["camera", "state", "both"]


class FrameStacker:
    """Keeps the last k camera frames of each car, stacked as channels."""

    def __init__(self, k: int) -> None:
        if k < 1:
            raise RacingError(f"frame_stack must be >= 1, got {k}")
        self.k = k
        self._frames: dict[int, deque[NDArray[np.uint8]]] = {}

    def reset(self, car: int, frame: NDArray[np.uint8]) -> NDArray[np.uint8]:
        """Start the car's stack filled with copies of ``frame``, and return it."""
        self._frames[car] = deque([frame] * self.k, maxlen=self.k)
        return self.get(car)

    def push(self, car: int, frame: NDArray[np.uint8]) -> NDArray[np.uint8]:
        """Add the car's newest frame (the oldest drops out), and return the stack."""
        self._frames[car].append(frame)
        return self.get(car)

    def get(self, car: int) -> NDArray[np.uint8]:
        """The car's last k frames, oldest first, concatenated along the channel axis."""
        return np.concatenate(list(self._frames[car]), axis=2)


def observation_space_for(
    kind: ObservationKind, camera: CameraConfig, stack: int, extra_state: int = 0
) -> spaces.Space[Any]:
    """The gymnasium space of one car's observation of ``kind`` ("camera", "state" or "both");
    ``extra_state`` more features follow the car's own in "state" (opponent features)."""
    cam = spaces.Box(
        0, 255, shape=(camera.height, camera.width, camera.channels * stack), dtype=np.uint8
    )
    state = spaces.Box(
        -FEATURE_BOUND, FEATURE_BOUND, shape=(CAR_FEATURE_DIM + extra_state,), dtype=np.float32
    )
    if kind == "camera":
        return cam
    if kind == "state":
        return state
    if kind == "both":
        return spaces.Dict({"camera": cam, "state": state})
    raise RacingError(f"observation must be 'camera', 'state' or 'both', got {kind!r}")
