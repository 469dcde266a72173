"""Observation spaces of the envs and the frame stacker behind ``frame_stack``."""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from racing.envs.observation_names import CAMERA_OBSERVATIONS as CAMERA_OBSERVATIONS
from racing.envs.observation_names import LIDAR_OBSERVATIONS as LIDAR_OBSERVATIONS
from racing.envs.observation_names import ObservationName as ObservationName
from racing.errors import RacingError
from racing.race.core import RaceCore
from racing.sensing.camera_config import CameraConfig
from racing.sensing.features import CAR_FEATURE_DIM, FEATURE_BOUND
from racing.sensing.lidar import Lidar, LidarConfig, rectangle_segments
from racing.sensing.randomization import ImageRandomization, ImageRandomizer


class CameraPerturber:
    """Per-car image randomisation between the renderer and the frame stacker."""

    def __init__(self, config: ImageRandomization | None, fov_h: float) -> None:
        self.config = config
        self.fov_h = fov_h
        self._cars: dict[int, ImageRandomizer] = {}

    def __call__(
        self, car: int, frame: NDArray[np.uint8], fresh: bool, rng: np.random.Generator
    ) -> NDArray[np.uint8]:
        if self.config is None:
            return frame
        if car not in self._cars:
            self._cars[car] = ImageRandomizer(self.config, self.fov_h)
        if fresh:
            self._cars[car].new_episode(rng)
        return self._cars[car].apply(frame, rng)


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
    observation: ObservationName,
    camera: CameraConfig,
    stack: int,
    extra_state: int = 0,
    lidar: LidarConfig | None = None,
) -> spaces.Space[Any]:
    """The gymnasium space of one car's ``observation``.

    "camera", "state", "camera_state" (a Dict of camera and state), "lidar" or
    "camera_lidar" (a Dict of camera and lidar); ``extra_state`` more features
    follow the car's own in "state" (opponent features).
    """
    cam = spaces.Box(
        0, 255, shape=(camera.height, camera.width, camera.channels * stack), dtype=np.uint8
    )
    state = spaces.Box(
        -FEATURE_BOUND, FEATURE_BOUND, shape=(CAR_FEATURE_DIM + extra_state,), dtype=np.float32
    )
    cfg = lidar or LidarConfig()
    low, high = cfg.low_high
    scan = spaces.Box(low, high, shape=(cfg.size,), dtype=np.float32)
    if observation == "camera":
        return cam
    if observation == "state":
        return state
    if observation == "camera_state":
        return spaces.Dict({"camera": cam, "state": state})
    if observation == "lidar":
        return scan
    if observation == "camera_lidar":
        return spaces.Dict({"camera": cam, "lidar": scan})
    raise RacingError(
        f"observation must be 'camera', 'state', 'camera_state', 'lidar' or 'camera_lidar', got {observation!r}"
    )


class LidarSensor:
    """Each car's lidar in a race: the track's borders, the boxes and the other cars racing.

    Boxes stay put during an episode, so their sides are read from the world once
    per :meth:`reset`; cars are read every step (a parked or finished car is
    gone from the road, as in the camera).
    """

    def __init__(self, core: RaceCore, config: LidarConfig) -> None:
        self.lidar = Lidar(core.track, config)
        self._boxes: list[tuple[float, float, float, float]] = []

    def reset(self, core: RaceCore) -> None:
        """Read the boxes of the new episode."""
        world = core.world
        self._boxes = [
            side
            for b in range(len(world.box_ids))
            for side in rectangle_segments(*world.box_pose(b), *world.box_sizes[b])
        ]

    def observe(self, core: RaceCore, index: int, rng: np.random.Generator) -> NDArray[np.float32]:
        """Car ``index``'s lidar output now (noise from ``rng``)."""
        car = core.config.world.car
        sides = list(self._boxes)
        for j in range(core.config.num_cars):
            if j != index and core.trackers[j].active:
                other = core.world.car_state(j)
                sides += rectangle_segments(other.x, other.y, other.yaw, car.length, car.width)
        me = core.world.car_state(index)
        extra = np.array(sides, dtype=np.float64).reshape(-1, 4)
        return self.lidar.observe(me.x, me.y, me.yaw, extra, rng)
