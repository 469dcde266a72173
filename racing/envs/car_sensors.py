"""What an env's cars see and report: one object for the sensors, one function for the info.

The single-car (:class:`~racing.envs.race_env.RaceEnv`) and multi-car
(:class:`~racing.envs.multicar_env.MultiCarRaceEnv`) envs observe a car the
same way (perturbed and stacked camera frames, the state vector, lidar, as the
spec's ``observation`` asks) and attach the same metrics to each step, so both
adapt the race to their API through this module.
"""

from __future__ import annotations

from typing import Any

from gymnasium import spaces

from racing.envs.observations import (
    CAMERA_OBSERVATIONS,
    LIDAR_OBSERVATIONS,
    CameraPerturber,
    FrameStacker,
    LidarSensor,
    ObservationName,
    observation_space_for,
)
from racing.envs.opponent_features import PER_CAR, state_observation
from racing.envs.spec import RaceSpec
from racing.race.core import RaceCore

__all__ = ["CarSensors", "car_info", "spec_observation_space"]


def spec_observation_space(opts: RaceSpec) -> spaces.Space[Any]:
    """The observation space of one car under ``opts`` (the same for every car)."""
    return observation_space_for(
        opts.observation,
        opts.camera_config(),
        opts.frame_stack,
        PER_CAR * opts.opponent_features,
        opts.lidar_config(),
    )


class CarSensors:
    """The sensors behind every car's observation in one race: frame stacks, lidar, perturber."""

    def __init__(self, core: RaceCore, opts: RaceSpec) -> None:
        self.observation: ObservationName = opts.observation
        self._opts = opts
        self._stack = FrameStacker(opts.frame_stack)
        self._lidar = (
            LidarSensor(core, opts.lidar_config())
            if self.observation in LIDAR_OBSERVATIONS
            else None
        )
        self._perturb = CameraPerturber(opts.randomization_config(), opts.camera_config().fov_h)

    def race_changed(self, core: RaceCore) -> None:
        """Point the lidar at a new race (its rays are cast against that world's obstacles)."""
        if self._lidar is not None:
            self._lidar = LidarSensor(core, self._opts.lidar_config())

    def observe(self, core: RaceCore, i: int, fresh: bool, rng: Any) -> Any:
        """Car ``i``'s observation; ``fresh`` at an episode's start (stacks and lidar restart).

        The lidar restarts once per race, with car 0's first observation.
        """
        out: dict[str, Any] = {}
        if self.observation in CAMERA_OBSERVATIONS:
            frame = self._perturb(i, core.camera_image(i), fresh, rng)
            out["camera"] = self._stack.reset(i, frame) if fresh else self._stack.push(i, frame)
        if self.observation in ("state", "camera_state"):
            out["state"] = state_observation(
                core, i, self._opts.opponent_features, self._opts.state_view,
                self._opts.camera_config(),
            )  # fmt: skip
        if self._lidar is not None:
            if fresh and i == 0:
                self._lidar.reset(core)
            out["lidar"] = self._lidar.observe(core, i, rng)
        if self.observation in ("camera_state", "camera_lidar"):
            return out
        return out[self.observation]


def car_info(core: RaceCore, i: int, overtakes: int) -> dict[str, Any]:
    """Car ``i``'s step info: the race metrics, this episode's overtakes, params and reward terms."""
    info = core.metrics(i)
    info["overtakes"] = overtakes
    info["params"] = core.params[i]
    info["reward_terms"] = core.terms[i]
    return info
