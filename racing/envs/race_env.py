"""Single-learner DeepRacer env (Gymnasium): time trial, and the base of stages 1 and 2."""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any, Literal

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from racing.bots import make_bot
from racing.envs.core import CoreConfig, RaceCore
from racing.obstacles import ObstacleConfig
from racing.rewards import TERM_NAMES, RewardSpec, make_reward_spec
from racing.sensors import CAR_FEATURE_DIM, FEATURE_BOUND, BulletCamera, CameraConfig
from racing.track import Track, get_track
from racing.world import CarSpec, WorldConfig

ObservationKind = Literal["camera", "state", "both"]

# DeepRacer-like default discrete action space: 5 steering angles x 2 speeds.
DEFAULT_DISCRETE_ACTIONS: tuple[tuple[float, float], ...] = tuple(
    (steer, speed) for steer in (-30.0, -15.0, 0.0, 15.0, 30.0) for speed in (1.0, 2.0)
)


def resolve_track(track: str | Path | Track) -> Track:
    return track if isinstance(track, Track) else get_track(track)


def obstacle_config_from(
    obstacles: ObstacleConfig | dict[str, Any] | int | None,
) -> ObstacleConfig | None:
    """An ObstacleConfig from a preset value: None, a count, a dict of fields, or a config."""
    if obstacles is None or isinstance(obstacles, ObstacleConfig):
        return obstacles
    if isinstance(obstacles, int):
        return ObstacleConfig(count=obstacles)
    fields = dict(obstacles)
    valid = set(ObstacleConfig.__dataclass_fields__)
    unknown = sorted(set(fields) - valid)
    if unknown:
        raise ValueError(f"unknown obstacle option(s) {unknown}; valid: {sorted(valid)}")
    if "size" in fields:
        fields["size"] = tuple(fields["size"])
    if "positions" in fields:
        fields["positions"] = tuple((float(p), str(lane)) for p, lane in fields["positions"])
    return ObstacleConfig(**fields)


def camera_config_from(camera: CameraConfig | dict[str, Any] | None) -> CameraConfig:
    if camera is None:
        return CameraConfig()
    if isinstance(camera, CameraConfig):
        return camera
    return CameraConfig(**camera)


class ActionMap:
    """Turns an env action (Box or Discrete) into a (steering deg, speed m/s) command."""

    def __init__(
        self,
        kind: str | Sequence[Sequence[float]],
        speed_range: tuple[float, float],
        car: CarSpec,
    ) -> None:
        if isinstance(kind, str) and kind == "continuous":
            lo, hi = speed_range
            if not car.min_speed <= lo < hi <= car.max_speed:
                raise ValueError(
                    f"speed_range must satisfy {car.min_speed} <= low < high <= {car.max_speed}, got {speed_range}"
                )
            self.table: NDArray[np.float64] | None = None
            # Learners want a normalised Box; the physical ranges live here.
            self.low = np.array([-car.max_steering_deg, lo])
            self.high = np.array([car.max_steering_deg, hi])
            self._bounds = (-car.max_steering_deg, float(lo), car.max_steering_deg, float(hi))
            self.space: spaces.Space[Any] = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        else:
            table = (
                np.asarray(DEFAULT_DISCRETE_ACTIONS, dtype=np.float64)
                if isinstance(kind, str) and kind == "discrete"
                else np.asarray(kind, dtype=np.float64)
            )
            if table.ndim != 2 or table.shape[1] != 2 or len(table) < 1:
                raise ValueError(
                    f"action_space must be 'continuous', 'discrete' or a list of (steering, speed) pairs, got {kind!r}"
                )
            self.table = table
            self.space = spaces.Discrete(len(table))

    def __call__(self, action: Any) -> tuple[float, float]:
        if self.table is not None:
            a = int(np.asarray(action).reshape(()))
            if not 0 <= a < len(self.table):
                raise ValueError(f"discrete action {a} out of range [0, {len(self.table)})")
            steer, speed = self.table[a]
            return float(steer), float(speed)
        if isinstance(action, np.ndarray) and action.shape == (2,) and action.dtype.kind == "f":
            # The common case, without building a new array.
            v0, v1 = action.tolist()
        else:
            arr = np.asarray(action, dtype=np.float64).reshape(-1)
            if arr.shape != (2,):
                raise ValueError(
                    f"continuous action must be 2 finite numbers (steering, speed), got {action!r}"
                )
            v0, v1 = float(arr[0]), float(arr[1])
        if not (math.isfinite(v0) and math.isfinite(v1)):
            raise ValueError(
                f"continuous action must be 2 finite numbers (steering, speed), got {action!r}"
            )
        a0 = min(max(v0, -1.0), 1.0)
        a1 = min(max(v1, -1.0), 1.0)
        lo0, lo1, hi0, hi1 = self._bounds
        return (
            lo0 + (a0 + 1.0) / 2.0 * (hi0 - lo0),
            lo1 + (a1 + 1.0) / 2.0 * (hi1 - lo1),
        )

    def encode(self, steering_deg: float, speed: float) -> Any:
        """The env action for a physical (steering deg, speed m/s) command (continuous),
        or the index of the nearest table entry (discrete)."""
        if self.table is not None:
            return int(np.argmin(np.abs(self.table - [steering_deg, speed]).sum(axis=1)))
        phys = np.clip([steering_deg, speed], self.low, self.high)
        return (2.0 * (phys - self.low) / (self.high - self.low) - 1.0).astype(np.float32)


class FrameStacker:
    """Keeps the last k camera frames of each car, stacked as channels."""

    def __init__(self, k: int) -> None:
        if k < 1:
            raise ValueError(f"frame_stack must be >= 1, got {k}")
        self.k = k
        self._frames: dict[int, deque[NDArray[np.uint8]]] = {}

    def reset(self, car: int, frame: NDArray[np.uint8]) -> NDArray[np.uint8]:
        self._frames[car] = deque([frame] * self.k, maxlen=self.k)
        return self.get(car)

    def push(self, car: int, frame: NDArray[np.uint8]) -> NDArray[np.uint8]:
        self._frames[car].append(frame)
        return self.get(car)

    def get(self, car: int) -> NDArray[np.uint8]:
        return np.concatenate(list(self._frames[car]), axis=2)


def observation_space_for(
    kind: ObservationKind, camera: CameraConfig, stack: int
) -> spaces.Space[Any]:
    cam = spaces.Box(
        0, 255, shape=(camera.height, camera.width, camera.channels * stack), dtype=np.uint8
    )
    state = spaces.Box(-FEATURE_BOUND, FEATURE_BOUND, shape=(CAR_FEATURE_DIM,), dtype=np.float32)
    if kind == "camera":
        return cam
    if kind == "state":
        return state
    if kind == "both":
        return spaces.Dict({"camera": cam, "state": state})
    raise ValueError(f"observation must be 'camera', 'state' or 'both', got {kind!r}")


class RaceEnv(gym.Env[Any, Any]):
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
    grayscale by default (see :class:`~racing.sensors.CameraConfig`: resolution, RGB,
    stereo). ``"state"``: the privileged float32 vector of
    :data:`~racing.sensors.CAR_FEATURE_NAMES`. ``"both"``: a Dict of the two.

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

    ``obstacles``: an :class:`~racing.obstacles.ObstacleConfig` (or a dict of its
    fields, or a box count): static boxes in the lanes, alternating, random or at
    given (progress %, lane) positions. ``bots``: a list of bot specs
    (:class:`~racing.bots.LaneBotConfig` fields as dicts, or
    ``{"policy": callable, "observation": "state"}`` for a frozen policy): cars
    the env drives itself. Boxes and bots are DeepRacer "objects" in ``params``.

    ## Episode end

    Terminated on lap complete, off-track (all four wheels off the road), crash
    (a contact with a box or a car), reversed (progress fell for 15 steps) or
    immobilised (moved < 2 mm a step for 15 steps). Truncated at ``max_steps``.
    ``info`` carries ``completion_pct``, ``lap_time``, ``offtrack_count``,
    ``crash_count`` and ``episode_status``.

    ## Arguments

    ``track`` (shipped name, path to a ``.npy`` or a Track), ``observation``,
    ``action_space``, ``speed_range``, ``reward``, ``camera`` (CameraConfig or
    dict), ``frame_stack``, ``max_steps``, ``laps``, ``random_start``,
    ``control_hz``, ``physics_substeps``, ``render_mode`` (``"rgb_array"``: a
    320x240 chase-camera frame).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 15}  # noqa: RUF012 (Gymnasium API)

    def __init__(
        self,
        track: str | Path | Track = "reinvent2018",
        *,
        observation: ObservationKind = "camera",
        action_space: str | Sequence[Sequence[float]] = "continuous",
        speed_range: tuple[float, float] = (0.5, 3.0),
        reward: Any = None,
        camera: CameraConfig | dict[str, Any] | None = None,
        frame_stack: int = 1,
        max_steps: int = 1000,
        laps: int = 1,
        random_start: bool = True,
        control_hz: float = 15.0,
        physics_substeps: int = 4,
        obstacles: ObstacleConfig | dict[str, Any] | int | None = None,
        bots: Sequence[Any] | None = None,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}"
            )
        self.render_mode = render_mode
        self.track = resolve_track(track)
        self.observation_kind: ObservationKind = observation
        cam_cfg = camera_config_from(camera)
        world_cfg = WorldConfig(control_hz=control_hz, physics_substeps=physics_substeps)
        self.action_map = ActionMap(action_space, tuple(speed_range), world_cfg.car)  # type: ignore[arg-type]
        self.action_space = self.action_map.space
        self.observation_space = observation_space_for(observation, cam_cfg, frame_stack)
        self.reward_spec = make_reward_spec(reward)
        bot_list = [make_bot(b, self.action_map) for b in (bots or [])]
        self._core_config = CoreConfig(
            num_cars=1 + len(bot_list),
            obstacles=obstacle_config_from(obstacles),
            world=world_cfg,
            camera=cam_cfg if observation in ("camera", "both") else None,
            laps=laps,
            max_steps=max_steps,
            random_start=random_start,
        )
        rewards = [self.reward_spec] + [RewardSpec() for _ in bot_list]
        bot_map = {1 + k: b for k, b in enumerate(bot_list)}
        # A policy bot that reads a camera needs the race to render cameras.
        if (
            any(getattr(b, "observation", "") == "camera" for b in bot_list)
            and self._core_config.camera is None
        ):
            self._core_config = replace(self._core_config, camera=cam_cfg)
        self.core: RaceCore | None = RaceCore(self.track, self._core_config, rewards, bot_map)
        self._stack = FrameStacker(frame_stack)
        self._chase: BulletCamera | None = None

    # ------------------------------------------------------------------ API
    def _observe(self, fresh: bool) -> Any:
        core = self._require_core()
        obs: dict[str, Any] = {}
        if self.observation_kind in ("camera", "both"):
            frame = core.camera_image(0)
            obs["camera"] = self._stack.reset(0, frame) if fresh else self._stack.push(0, frame)
        if self.observation_kind in ("state", "both"):
            obs["state"] = core.features(0)
        if self.observation_kind == "both":
            return obs
        return obs[self.observation_kind]

    def _info(self) -> dict[str, Any]:
        core = self._require_core()
        info = core.metrics(0)
        info["params"] = core.params[0]
        info["reward_terms"] = core.terms[0]
        return info

    def _require_core(self) -> RaceCore:
        if self.core is None:
            raise RuntimeError("the env is closed")
        return self.core

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        super().reset(seed=seed)
        core = self._require_core()
        poses = (
            None
            if not options or "pose" not in options
            else np.asarray(options["pose"], dtype=np.float64)
        )
        core.reset(self.np_random, poses)
        return self._observe(fresh=True), self._info()

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        core = self._require_core()
        if not core.trackers:
            raise RuntimeError("call reset() before step()")
        command = self.action_map(action)
        core.step({0: command})
        for i in core.bots:
            events = core.trackers[i].events
            # Bots race on after a lap; a bot that crashed or left the road leaves the race.
            if core.trackers[i].active and any(v for k, v in events.items() if k != "lap_complete"):
                core.park(i)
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

    def close(self) -> None:
        if self.core is not None:
            self.core.close()
            self.core = None


__all__ = ["DEFAULT_DISCRETE_ACTIONS", "TERM_NAMES", "RaceEnv"]
