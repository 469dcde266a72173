"""Box positions for the state observation (stage 1 from the state vector).

The env's state vector (:data:`racing.sensing.features.CAR_FEATURE_NAMES`) describes the
car and the road ahead but no obstacles, so a state-vector policy cannot see
the boxes of stage 1. :class:`ObjectFeatures` appends, for the ``k`` nearest
boxes ahead along the track (within ``horizon`` metres), the distance to the
box along the track as a fraction of ``horizon``, the box's lateral offset from
the centre line as a fraction of the road's half width (+ = left; the car's own
``lateral`` feature is on the same scale), and a presence flag; an empty slot is
``(1, 0, 0)``. It is the
privileged counterpart of what the camera shows, as the DeepRacer ``params``
``objects_location`` / ``objects_distance`` are for reward functions.

``view = "track"`` lists every box from 0.5 m behind the car's centre (one beside
the car can still be hit); ``view = "camera"`` lists only the boxes inside the
on-car camera's view frustum (:mod:`racing.sensing.visibility`): the features of a
teacher whose camera student must copy it, since a student cannot act on a box
it cannot see (see ``presets/stage1_camera_teacher.toml``).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from racing.envs.race_env import RaceEnv
from racing.errors import RacingError
from racing.sensing.camera_config import CameraConfig
from racing.sensing.features import FEATURE_BOUND
from racing.sensing.visibility import box_in_view

BEHIND = 0.5  # metres: a box whose centre the car has just passed can still be hit
#: Metres ahead along the track within which boxes are listed (``env.object_features_horizon``).
HORIZON = 4.0
#: Which boxes the features list: all near the car, or those the camera shows.
VIEWS = ("track", "camera")


class ObjectFeatures(gym.ObservationWrapper[Any, Any, Any]):
    """Appends ``3 * k`` box features to a RaceEnv's state observation."""

    def __init__(
        self, env: gym.Env[Any, Any], k: int = 2, horizon: float = HORIZON, view: str = "track"
    ) -> None:
        super().__init__(env)
        if k < 1:
            raise RacingError(f"object_features must be >= 1 boxes, got {k}")
        if not isinstance(env.unwrapped, RaceEnv):
            raise RacingError("object features need a single-car RaceEnv")
        if view not in VIEWS:
            raise RacingError(f"object_features_view must be one of {VIEWS}, got {view!r}")
        if not horizon > 0:
            raise RacingError(f"object_features_horizon must be > 0 metres, got {horizon}")
        self.k = k
        self.horizon = horizon
        self.view = view
        self.camera: CameraConfig = env.unwrapped.spec_options.camera_config()
        self._boxes = np.zeros((0, 2))  # distance along the track, lateral / half width
        self._poses: list[tuple[float, float, float]] = []  # x, y, yaw of each box
        base = env.observation_space
        extra = spaces.Box(
            -FEATURE_BOUND, FEATURE_BOUND, shape=(base_dim(base) + 3 * k,), dtype=np.float32
        )
        if isinstance(base, spaces.Dict):
            self.observation_space = spaces.Dict({**base.spaces, "state": extra})
        else:
            self.observation_space = extra

    def reset(self, **kwargs: Any) -> Any:
        """Reset the env and note where each box stands along the track (boxes stay put)."""
        obs, info = self.env.reset(**kwargs)
        core = self.env.unwrapped.core  # type: ignore[attr-defined]
        world = core.world
        rows = []
        self._poses = [world.box_pose(b) for b in range(len(world.box_ids))]
        for x, y, _ in self._poses:
            proj = core.track.project(np.array([x, y]))
            half = max(float(proj.track_width) / 2, 1e-6)
            rows.append((float(proj.projection_distance), float(proj.lateral) / half))
        self._boxes = np.array(rows, dtype=np.float64).reshape(-1, 2)
        return self.observation(obs), info

    def features(self) -> NDArray[np.float32]:
        """The ``k`` nearest boxes ahead within ``horizon``, 3 numbers each.

        A slot is (distance / horizon, lateral / half width, 1); an empty slot reads (1, 0, 0),
        "nothing before the horizon", so a missing box looks far away.
        """
        core = self.env.unwrapped.core  # type: ignore[attr-defined]
        track = core.track
        st = core.world.car_state(0)
        out = np.zeros((self.k, 3), dtype=np.float32)
        out[:, 0] = 1.0
        if len(self._boxes):
            here = float(track.project(np.array([st.x, st.y])).projection_distance)
            # Boxes a little behind the car's centre still touch it: look from 0.5 m back.
            ahead = self._boxes[:, 0] - here + BEHIND
            if track.closed:
                ahead = np.mod(ahead, track.length)
            ahead -= BEHIND
            order = [i for i in np.argsort(ahead) if -BEHIND <= ahead[i] <= self.horizon]
            if self.view == "camera":
                order = [i for i in order if self._visible(i, (st.x, st.y, st.yaw))]
            for slot, i in enumerate(order[: self.k]):
                out[slot] = (ahead[i] / self.horizon, self._boxes[i, 1], 1.0)
        return out.reshape(-1)

    def _visible(self, box: int, car: tuple[float, float, float]) -> bool:
        obstacles = self.env.unwrapped.core.config.obstacles  # type: ignore[attr-defined]
        return box_in_view(self._poses[box], obstacles.size, obstacles.height, car, self.camera)

    def observation(self, observation: Any) -> Any:
        """The env's observation with the box features appended to its state vector."""
        if isinstance(observation, dict):
            return {
                **observation,
                "state": np.concatenate([observation["state"], self.features()]),
            }
        return np.concatenate([observation, self.features()]).astype(np.float32)


def base_dim(space: spaces.Space[Any]) -> int:
    """Length of the state vector in ``space`` (a Box, or a Dict's "state"); camera-only raises."""
    state = space.spaces.get("state") if isinstance(space, spaces.Dict) else space
    if not isinstance(state, spaces.Box) or len(state.shape) != 1:
        raise RacingError("object features need observation 'state' or 'camera_state'")
    return int(state.shape[0])
