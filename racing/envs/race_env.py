"""Single-learner DeepRacer env (Gymnasium): time trial, and the base of stages 1 and 2."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from racing.envs.actions import DEFAULT_DISCRETE_ACTIONS, reset_poses
from racing.envs.car_sensors import CarSensors, car_info, spec_observation_space
from racing.envs.copies import RebuiltOnCopy
from racing.envs.observations import (
    ObservationName,
)
from racing.envs.spec import RaceSpec, build_race
from racing.envs.track_pool import POOL_RACES_KEPT
from racing.errors import RacingError
from racing.race.core import RaceCore
from racing.race.view import RaceView
from racing.rewards.terms import TERM_NAMES, make_reward_config
from racing.sensing.bullet_camera import BulletCamera
from racing.sensing.camera_config import CameraConfig
from racing.sim.track import Track


class RaceEnv(RebuiltOnCopy, gym.Env[Any, Any]):
    """## Description

    A DeepRacer time trial in PyBullet: one DeepRacer-sized car (0.30 x 0.20 m)
    drives laps of a track given in DeepRacer's route format, seeing the road
    through its on-car front camera. Control runs at 15 Hz; the physics runs in
    sub-steps. Stages 1 and 2 (boxes, bot cars) build on this env.

    ## Action space

    ``action_space="continuous"`` (default): ``Box(-1, 1, (2,))``, mapped linearly
    to (steering angle in [-30, 30] degrees, + = left; speed in ``speed_range``
    m/s, default (0.5, 3.0), always inside DeepRacer's [0.1, 4]);
    ``env.action_map.encode(steering, speed)`` gives the action for a physical command. ``"discrete"``: 10
    (steering, speed) pairs, 5 angles x 2 speeds; or give your own list of pairs.

    ## Observation space

    ``observation="camera"`` (default): uint8 ``(H, W, C * frame_stack)``, 160x120
    grayscale by default (see :class:`~racing.sensing.camera_config.CameraConfig`: resolution, RGB,
    stereo). ``"state"``: the privileged float32 vector of
    :data:`~racing.sensing.features.CAR_FEATURE_NAMES`. ``"camera_state"``: a Dict of the two.
    ``"lidar"``: float32 lidar readings (:mod:`racing.sensing.lidar`, ``lidar={...}``:
    DeepRacer's 64 beams over +-150 degrees by default, or its sector outputs);
    ``"camera_lidar"``: a Dict of camera and lidar (DeepRacer's camera + LIDAR sensors).

    ## Rewards

    ``reward`` is a DeepRacer ``reward_function(params)`` (a callable, a path to a
    reward ``.py`` file, or a built-in name such as ``"center_line"``), or a dict of
    weights over the named reward terms of :data:`~racing.rewards.TERM_NAMES`
    (default :data:`~racing.rewards.DEFAULT_WEIGHTS`). ``info["params"]`` is the
    DeepRacer params dict, ``info["reward_terms"]`` the term vector; the reward is
    exactly the weighted sum of the terms.

    ## Starting state

    With ``random_start=True`` (default) a uniformly random point of the track with
    a small lateral offset, facing the driving direction; otherwise waypoint 0.

    ## Obstacles and bots (stages 1 and 2)

    ``obstacles``: an :class:`~racing.sim.obstacles.ObstacleConfig` (or a dict of its
    fields, or a box count): static boxes in the lanes, alternating, random or at
    given (progress %, lane) positions. ``bots``: a list of bot descriptions
    (:class:`~racing.drivers.bots.LaneBotConfig` fields as dicts, or
    ``{"policy": callable, "observation": "state"}`` for a frozen policy): cars
    the env drives itself. Boxes and bots are DeepRacer "objects" in ``params``.

    ## Episode end

    Terminated on lap complete, off-track (all four wheels off the road), crash
    (a contact with a box or a car), reversed (progress fell for 15 steps) or
    immobilised (moved < 2 mm a step for 15 steps). Truncated at ``max_steps``.
    ``info`` carries ``completion_pct``, ``lap_time``, ``offtrack_count``,
    ``crash_count`` and ``episode_status``. With ``offtrack_penalty`` (seconds),
    DeepRacer's evaluation rule: off-track, reversed and immobilised put the car
    back on the centre line and hold it there for the penalty (``episode_status``
    "pause", reward 0), counted in ``info["reset_count"]``; only a lap or a crash
    ends the episode. ``laps``: laps to drive; ``info["lap_times"]`` times each.

    ## Arguments

    ``track`` (shipped name, path to a ``.npy`` or a Track), ``observation``,
    ``action_space``, ``speed_range``, ``reward``, ``camera`` (CameraConfig or
    dict), ``frame_stack``, ``max_steps``, ``laps``, ``offtrack_penalty``,
    ``reverse_direction``, ``random_start``,
    ``control_hz``, ``physics_substeps``, ``obstacles``, ``bots``: the fields of
    :class:`~racing.envs.spec.RaceSpec`, where each is documented once (or pass
    ``spec=RaceSpec(...)``); ``render_mode`` (``"rgb_array"``: a 320x240
    chase-camera frame).

    ## Version History

    * v1 (``racing/FixedOpponent-v1``): the cars are dark, each of its own hue. The
      bright red and blue of the first two cars had the road's gray in the camera
      (``tests/sensing/test_camera_contrast.py``), so a grayscale camera could not see
      the first bot on the road. Dynamics and state observations are unchanged; in
      ``TimeTrial`` and ``ObjectAvoidance`` only a frame with a bot in view changes.
    * v0: the registered ids ``racing/TimeTrial-v0``, ``racing/ObjectAvoidance-v0``
      and ``racing/FixedOpponent-v0``. Changes that kept the dynamics and the
      observations of existing options: the fast camera became the default
      renderer (matched against TinyRenderer); cars out of reach coast without
      the contact solver (same trajectories to 1e-9); the options moved into
      ``RaceSpec`` and the race is read through ``env.race`` (a ``RaceView``).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 15}  # noqa: RUF012 (Gymnasium API)

    def __init__(
        self,
        track: str | Path | Track | Sequence[str] = RaceSpec.track,
        *,
        render_mode: str | None = None,
        spec: RaceSpec | None = None,
        **options: Any,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise RacingError(
                f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}"
            )
        self.render_mode = render_mode
        # The options live in one place, RaceSpec; the env only adapts the race to Gymnasium.
        self.spec_options = spec or RaceSpec.from_options({"track": track, **options})
        opts = self.spec_options
        self.observation_name: ObservationName = opts.observation
        self.observation_space = spec_observation_space(opts)
        self.reward_spec = make_reward_config(opts.reward)
        self._pool = opts.track_pool()
        race = build_race(opts, [self.reward_spec], self._pool.track(self._pool.names[0]))
        # A pool's races, built on first draw and kept (building a world and its camera
        # textures costs about a second; swapping races costs nothing).
        self._cores: dict[str, RaceCore] = {self._pool.names[0]: race.core}
        self.track = race.track
        self.action_map = race.action_map
        self.action_space = self.action_map.space
        self.core: RaceCore | None = race.core
        self._overtakes = 0  # this episode's (the overtake term is per step)
        self._sensors = CarSensors(race.core, opts)
        self._chase: BulletCamera | None = None

    @property
    def race(self) -> RaceView:
        """A read-only view of the race (cars, track, metrics), for drivers and tools."""
        return self._require_core().view

    # ------------------------------------------------------------------ API
    def _observe(self, fresh: bool) -> Any:
        return self._sensors.observe(self._require_core(), 0, fresh, self.np_random)

    def _info(self) -> dict[str, Any]:
        # this episode's overtakes, as MultiCarRaceEnv counts them
        return car_info(self._require_core(), 0, self._overtakes)

    def _require_core(self) -> RaceCore:
        if self.core is None:
            raise RuntimeError("the env is closed")
        return self.core

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Start an episode; reseeds when ``seed`` is given; ``options["poses"]`` (one
        (x, y, yaw) row; the older name ``pose`` is read too) fixes the start."""
        super().reset(seed=seed)
        if len(self._pool) > 1:
            self._race_on(self._pool.draw(self.np_random))
        core = self._require_core()
        core.reset(self.np_random, reset_poses(options, core.config.num_cars))
        self._overtakes = 0
        return self._observe(fresh=True), self._info()

    def _race_on(self, name: str) -> None:
        """Make the pool member ``name`` the race of the coming episode."""
        core = self._cores.pop(name, None)
        if core is None:
            self._require_core()
            core = build_race(self.spec_options, [self.reward_spec], self._pool.track(name)).core
        self._cores[name] = core  # the most recently raced last
        while len(self._cores) > POOL_RACES_KEPT:
            self._cores.pop(next(iter(self._cores))).close()
        self.core = core
        self.track = core.track
        self._chase = None
        self._sensors.race_changed(core)

    def close(self) -> None:
        """Release every physics client of the env's races; safe to call twice."""
        for core in self._cores.values():
            core.close()
        self._cores.clear()
        self.core = None

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        """Apply the action for one control step (bots drive themselves); the gymnasium 5-tuple.

        Truncation (the step limit) is reported only when the episode did not terminate.
        """
        core = self._require_core()
        if not core.trackers:
            raise RuntimeError("call reset() before step()")
        command = self.action_map(action)
        core.step({0: command})
        core.retire_fallen_bots()
        self._overtakes += int(core.terms[0]["overtake"])
        terminated = core.terminated(0)
        truncated = (not terminated) and core.truncated()
        return (
            self._observe(fresh=False),
            float(core.reward[0]),
            terminated,
            truncated,
            self._info(),
        )

    def render(self) -> NDArray[np.uint8] | None:
        """A chase-camera RGB frame behind the ego car in "rgb_array" mode, else None."""
        if self.render_mode != "rgb_array":
            return None
        core = self._require_core()
        if self._chase is None:
            self._chase = BulletCamera(
                replace(
                    CameraConfig(), width=320, height=240, grayscale=False, fov_h=1.2, far=25.0
                ),
                core.world,
            )
        st = core.world.car_state(0)
        back = np.array([st.x - 0.9 * math.cos(st.yaw), st.y - 0.9 * math.sin(st.yaw), 0.55])
        ahead = np.array([st.x + 0.6 * math.cos(st.yaw), st.y + 0.6 * math.sin(st.yaw), 0.0])
        direction = ahead - back
        return self._chase.render_rgb(core.world, back, direction / np.linalg.norm(direction))


__all__ = ["DEFAULT_DISCRETE_ACTIONS", "TERM_NAMES", "RaceEnv"]
