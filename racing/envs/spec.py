"""One spec of the env options: :class:`RaceSpec`, written once, read by every env and preset.

Both envs (Gymnasium's :class:`~racing.envs.race_env.RaceEnv` and PettingZoo's
:class:`~racing.envs.multicar_env.MultiCarRaceEnv`) take the same options; before
this module each declared them again, and the preset schema and its defaults
repeated them a third and a fourth time. Now the options, their defaults and
their documentation live in these dataclasses: the envs forward their keyword
arguments here (as PettingZoo's pursuit env forwards to its simulation object),
:func:`build_race` turns a spec into the :class:`~racing.race.core.RaceCore` both
envs drive, and ``racing.experiment.config.presets`` derives its ``[env]`` schema from the
fields (a test ties the two together).
"""

from __future__ import annotations

import dataclasses
import numbers
import typing
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, Self

from racing.envs.actions import ActionMap
from racing.envs.observation_names import CAMERA_OBSERVATIONS, ObservationName, observation_name
from racing.envs.track_pool import TrackPool
from racing.errors import RacingError, dataclass_options
from racing.race.view import Driver
from racing.rewards.terms import RewardConfig
from racing.sensing.camera_config import CameraConfig
from racing.sensing.lidar import LidarConfig, lidar_options
from racing.sensing.randomization import ImageRandomization
from racing.sim.obstacles import ObstacleConfig
from racing.sim.track import Track

if TYPE_CHECKING:
    from racing.race.core import RaceCore
    from racing.sim.world import WorldConfig

#: Which of the car's own features the state observation shows (see ``RaceSpec``).
StateView = Literal["full", "camera"]
STATE_VIEWS: tuple[str, ...] = typing.get_args(StateView)
#: Most camera frames stacked: DeepRacer learners stack 1 - 4; each frame is kept per car.
MAX_FRAME_STACK = 16


@dataclass(frozen=True)
class RaceSpec:
    """The options of a single-learner race (time trial, stages 1 and 2).

    ``track``: a shipped name, a path to a DeepRacer route ``.npy`` or a Track; or a
    pool, one track drawn each episode (:mod:`racing.envs.track_pool`): a list of
    names, or a named pool ("deepracer": the drivable DeepRacer loops less the
    held-out ones). ``track_exclude``: names the pool never draws.
    ``observation``: "camera" (the car's own camera), "state" (the privileged
    vector of :data:`~racing.sensing.features.CAR_FEATURE_NAMES`) or "camera_state"
    (a Dict of the two; the older name "both" is read as it).
    ``action_space``: "continuous", "discrete" or a list of (steering, speed) pairs.
    ``speed_range``: the continuous action's speeds, m/s. ``steering_range``: its
    steering angles, degrees (None: DeepRacer's full [-30, 30]). ``reward``: a DeepRacer
    ``reward_function(params)``, a reward ``.py`` path, a built-in name, or a dict
    of term weights (None: the default weights). ``camera``: a
    :class:`~racing.sensing.camera_config.CameraConfig` or a dict of its fields.
    ``frame_stack``: camera frames stacked as channels. ``max_steps``: truncation.
    ``laps``: laps to complete. ``random_start``: random poses instead of the grid.
    ``control_hz``, ``physics_substeps``: rates. ``obstacles``: boxes (a count, a
    dict of :class:`~racing.sim.obstacles.ObstacleConfig` fields, or one).
    ``bots``: cars the env drives itself (dicts of
    :class:`~racing.drivers.bots.LaneBotConfig` fields, or policy bots).
    ``opponent_features``: the k nearest other cars appended to the state
    observation (:mod:`racing.envs.opponent_features`; 0: none).
    ``lidar``: a :class:`~racing.sensing.lidar.LidarConfig` or a dict of its
    fields (``output``: DeepRacer's LIDAR, SECTOR_LIDAR or DISCRETIZED_SECTOR_LIDAR,
    the older key ``kind`` is read as it; defaults are DeepRacer's), read with ``observation="lidar"`` or ``"camera_lidar"``.
    ``image_randomization``: camera perturbations for sim-to-real (an
    :class:`~racing.sensing.randomization.ImageRandomization` or a dict of its
    fields; None: clean frames), drawn from the env's seeded generator.
    ``grid_spacing``: metres between grid slots. ``start_slots``: the grid slot of
    each car, learners then bots (0 = front; stage 2 puts the learner behind its bots).
    ``state_view``: "full" state vector, or "camera": the features that place the car
    on the map or read its steering are zeroed, leaving what two camera frames show
    (:data:`~racing.sensing.features.CAMERA_VISIBLE_FEATURES`), and the opponent
    features list only the cars inside the camera's view (for teachers of camera
    students).
    ``reverse_direction``: drive the track the other way round (DeepRacer's reversed
    direction: the route's rows reversed, ``params["is_reversed"]`` True).
    ``offtrack_penalty``: None (default, training) ends a car's episode when it leaves
    the road, drives backwards or stops; seconds: DeepRacer's evaluation rule instead,
    the car is put back on the centre line where it was the step before, held there
    that long (zero reward, steps and lap time running on) and ``info["reset_count"]``
    counts it, so an evaluation can count several off-tracks (a crash still ends it).
    With ``laps`` > 1, ``params["progress"]`` is the current lap's (100 on the step a
    lap ends) and ``info["lap_times"]`` the time of each lap.
    """

    track: str | Path | Track | Sequence[str] = "reinvent2018"
    track_exclude: Sequence[str] = ()
    observation: ObservationName = "camera"
    action_space: str | Sequence[Sequence[float]] = "continuous"
    speed_range: tuple[float, float] = (0.5, 3.0)
    steering_range: tuple[float, float] | None = None
    reward: Any = None
    camera: CameraConfig | dict[str, Any] | None = None
    frame_stack: int = 1
    max_steps: int = 1000
    laps: int = 1
    random_start: bool = True
    control_hz: float = 15.0
    physics_substeps: int = 4
    obstacles: ObstacleConfig | dict[str, Any] | int | None = None
    bots: Sequence[Any] | None = None
    opponent_features: int = 0
    lidar: LidarConfig | dict[str, Any] | None = None
    image_randomization: ImageRandomization | dict[str, Any] | None = None
    grid_spacing: float = 0.6
    start_slots: Sequence[int] | None = None
    state_view: StateView = "full"
    reverse_direction: bool = False
    offtrack_penalty: float | None = None

    def __post_init__(self) -> None:
        # A frozen dataclass: the old name "both" becomes "camera_state" in place.
        object.__setattr__(self, "observation", observation_name(self.observation))
        if isinstance(self.frame_stack, bool) or not isinstance(self.frame_stack, numbers.Integral):
            raise RacingError(f"frame_stack must be a whole number, got {self.frame_stack!r}")
        if not 1 <= self.frame_stack <= MAX_FRAME_STACK:
            raise RacingError(
                f"frame_stack must be 1 to {MAX_FRAME_STACK} frames, got {self.frame_stack}"
            )

    @classmethod
    def from_options(cls, options: dict[str, Any]) -> Self:
        """A spec from keyword options; an unknown option is one line naming it."""
        valid = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(options) - set(valid))
        if unknown:
            raise TypeError(f"{cls.__name__}: unknown option(s) {unknown}; valid: {valid}")
        return cls(**options)

    @property
    def num_learners(self) -> int:
        """Cars the caller drives (the rest are bots)."""
        return 1

    def camera_config(self) -> CameraConfig:
        """The camera option as a config (defaults when unset)."""
        if self.camera is None:
            return CameraConfig()
        if isinstance(self.camera, CameraConfig):
            return self.camera
        return CameraConfig(**self.camera)

    def lidar_config(self) -> LidarConfig:
        """The lidar option as a config (DeepRacer's defaults when unset)."""
        if self.lidar is None:
            return LidarConfig()
        if isinstance(self.lidar, LidarConfig):
            return self.lidar
        return LidarConfig(**dataclass_options(LidarConfig, lidar_options(self.lidar), "lidar"))

    def randomization_config(self) -> ImageRandomization | None:
        """The image randomisation as a config (None: off)."""
        value = self.image_randomization
        if value is None or isinstance(value, ImageRandomization):
            return value if value is None or value.active else None
        valid = set(ImageRandomization.__dataclass_fields__)
        unknown = sorted(set(value) - valid)
        if unknown:
            raise RacingError(
                f"unknown image_randomization option(s) {unknown}; valid: {sorted(valid)}"
            )
        config = ImageRandomization(**value)
        return config if config.active else None

    def obstacle_config(self) -> ObstacleConfig | None:
        """The obstacles option as a config (None: no boxes)."""
        obstacles = self.obstacles
        if obstacles is None or isinstance(obstacles, ObstacleConfig):
            return obstacles
        if isinstance(obstacles, int):
            return ObstacleConfig(count=obstacles)
        fields = dataclass_options(ObstacleConfig, obstacles, "obstacle")
        if "size" in fields:
            fields["size"] = tuple(fields["size"])
        if "positions" in fields:
            fields["positions"] = tuple((float(p), str(lane)) for p, lane in fields["positions"])
        return ObstacleConfig(**fields)

    def world_config(self) -> WorldConfig:
        """Simulation rates."""
        from racing.sim.world import WorldConfig  # imports PyBullet: only when a race is built

        return WorldConfig(control_hz=self.control_hz, physics_substeps=self.physics_substeps)

    def track_pool(self) -> TrackPool:
        """The tracks the env draws from (one, unless ``track`` is a pool)."""
        return TrackPool(self.track, self.track_exclude, self.reverse_direction)

    def resolve_track(self) -> Track:
        """The track option loaded (a pool's first member; turned round when
        ``reverse_direction``)."""
        pool = self.track_pool()
        return pool.track(pool.names[0])

    def core_extras(self) -> dict[str, Any]:
        """CoreConfig fields of the grid."""
        slots = None if self.start_slots is None else tuple(int(k) for k in self.start_slots)
        return {"grid_spacing": self.grid_spacing, "start_slots": slots}


@dataclass(frozen=True)
class MultiCarSpec(RaceSpec):
    """A stage-3 race: :class:`RaceSpec`'s options plus the number of learner cars.

    ``num_cars``: learner cars (agents). Cars start on the grid by default
    (``random_start=False``).
    """

    random_start: bool = False
    num_cars: int = 2

    @property
    def num_learners(self) -> int:
        """Cars the caller drives (the rest are bots)."""
        return self.num_cars


@dataclass
class BuiltRace:
    """What :func:`build_race` makes of a spec."""

    track: Track
    core: RaceCore
    action_map: ActionMap
    camera: CameraConfig


def build_race(
    spec: RaceSpec, rewards: Sequence[RewardConfig], track: Track | None = None
) -> BuiltRace:
    """The race core of a spec, with one reward config per learner car (on ``track``:
    default the spec's, a pool's first member).

    Bots get neutral reward configs (their rewards are computed, never used). A
    camera is rendered when the learners observe it or a policy bot reads one.
    """
    if spec.opponent_features < 0:
        raise RacingError(f"opponent_features must be >= 0, got {spec.opponent_features}")
    if spec.state_view not in STATE_VIEWS:
        raise RacingError(f"state_view must be one of {STATE_VIEWS}, got {spec.state_view!r}")
    if spec.num_learners < 1:
        raise RacingError(f"num_cars must be >= 1, got {spec.num_learners}")
    if len(rewards) != spec.num_learners:
        raise RacingError(
            f"need one reward per learner car ({spec.num_learners}), got {len(rewards)}"
        )
    if track is None:
        pool = spec.track_pool()
        if len(pool) > 1:  # RaceEnv draws a pool's track itself and passes it in
            raise RacingError(
                "env.track: a track pool (one track per episode) is for the single-learner "
                "stages; the multicar env races one track"
            )
        track = pool.track(pool.names[0])
    # The simulator side is imported here: the specs alone (a config check) need none of it.
    from racing.drivers.bots import make_bot
    from racing.race.core import CoreConfig, RaceCore

    camera = spec.camera_config()
    world = spec.world_config()
    steering = None if spec.steering_range is None else tuple(spec.steering_range)
    action_map = ActionMap(
        spec.action_space,
        tuple(spec.speed_range),  # type: ignore[arg-type]
        world.car,
        steering,  # type: ignore[arg-type]
    )
    bots = [make_bot(b, action_map) for b in (spec.bots or [])]
    needs_camera = spec.observation in CAMERA_OBSERVATIONS or any(
        getattr(b, "observation", "") == "camera" for b in bots
    )
    config = CoreConfig(
        num_cars=spec.num_learners + len(bots),
        world=world,
        camera=camera if needs_camera else None,
        laps=spec.laps,
        max_steps=spec.max_steps,
        random_start=spec.random_start,
        offtrack_penalty=spec.offtrack_penalty,
        obstacles=spec.obstacle_config(),
        **spec.core_extras(),
    )
    bot_map: dict[int, Driver] = {spec.num_learners + k: b for k, b in enumerate(bots)}
    core = RaceCore(track, config, [*rewards, *(RewardConfig() for _ in bots)], bot_map)
    return BuiltRace(track, core, action_map, camera)


__all__ = ["BuiltRace", "MultiCarSpec", "RaceSpec", "build_race"]
