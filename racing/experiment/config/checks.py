"""The checks across a preset's keys, after each key has its type and range.

The schema (:mod:`racing.experiment.config.schema`) checks one key at a time;
:func:`check_config` checks what depends on several (a stage and its options, a
learner and the env's actions, files next to the preset) and lets the option
dataclasses (camera, lidar, bots, obstacles, the learner's config) check their
own values. Every error is one line naming the file, or the ``--set`` argument,
that gave the key (:class:`Blame`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from racing.drivers.bots import LaneBotConfig
from racing.envs.track_pool import TRACK_POOLS, is_pool, pool_members
from racing.errors import RacingError
from racing.experiment.config.learner_registry import LEARNERS
from racing.experiment.config.schema import PresetError, suggestion
from racing.rewards.terms import BUILTIN_FUNCTIONS
from racing.sensing.camera_config import CameraConfig
from racing.sensing.lidar import LidarConfig
from racing.sensing.randomization import ImageRandomization
from racing.sim.dynamics import CarConfig
from racing.sim.obstacles import ObstacleConfig
from racing.sim.track import shipped_track_names, unknown_track_message


@dataclasses.dataclass
class Blame:
    """Who said a key: the ``--set`` argument that set it (or a table above it), else
    the source the preset's maker named for it (``origins``: an imported DeepRacer
    folder's file and field), else the preset file."""

    path: str
    sets: dict[str, str] = dataclasses.field(default_factory=dict)
    origins: dict[str, str] = dataclasses.field(default_factory=dict)

    def __call__(self, key: str) -> str:
        hit = _given(self.sets, key)
        if hit is not None:
            return hit
        # A --set of a key inside this table (learner.lr for "learner") counts too.
        inside = [v for k, v in self.sets.items() if k.startswith(key + ".")]
        if inside:
            return inside[-1]
        # Not so for an origin: a generated table has one for nearly every key, and a
        # check of the whole table is about no one of them.
        return _given(self.origins, key) or self.path

    def among(self, *keys: str) -> str:
        """For a check across keys: the first ``--set`` argument that gave one of them,
        else the preset file (the file's own keys clash only if it was written so)."""
        for key in keys:
            hit = self(key)
            if hit != self.path:
                return hit
        return self.path


def _given(sources: Mapping[str, str], key: str) -> str | None:
    """The source of ``key`` or of the nearest table above it, if ``sources`` has one."""
    parts = key.split(".")
    for n in range(len(parts), 0, -1):
        hit = sources.get(".".join(parts[:n]))
        if hit is not None:
            return hit
    return None


def learner_fields(table: Mapping[str, Any]) -> dict[str, Any]:
    """A learner table's fields of its config dataclass (``name`` and ``num_envs`` are the run's)."""
    return {k: v for k, v in table.items() if k not in ("name", "num_envs")}


def _resolve_reward(reward: Any, base: Path, source: str) -> Any:
    if not isinstance(reward, str) or reward == "terms" or reward in BUILTIN_FUNCTIONS:
        return reward
    if reward.endswith(".py") or "/" in reward:
        for candidate in (base / reward, Path(reward)):
            if candidate.is_file():
                return str(candidate.resolve())
        raise PresetError(f"{source}: env.reward: reward file {reward!r} not found")
    options = ["terms", *BUILTIN_FUNCTIONS]
    raise PresetError(
        f"{source}: env.reward = {reward!r} is not a built-in reward or a .py file{suggestion(reward, options)}"
    )


def _resolve_track(track: Any, path: Path, source: str) -> Any:
    """A shipped track's name, a pool (a list of names, or a pool's name) as given, or a
    .npy file resolved against the preset's folder; one line for anything else."""
    if isinstance(track, list):
        return [_resolve_track(t, path, source) for t in track]
    if track in shipped_track_names() or track in TRACK_POOLS:
        return track
    track_file = path.parent / track
    if track.endswith(".npy") and (track_file.is_file() or Path(track).is_file()):
        return str(track_file.resolve() if track_file.is_file() else Path(track).resolve())
    raise PresetError(f"{source}: env.track: {unknown_track_message(track)}")


def check_config(config: dict[str, Any], path: Path, blame: Blame | None = None) -> None:
    """Checks across keys (stage vs options, files, learner vs env, value ranges);
    each error names the file, or the ``--set`` argument, that gave the key."""
    where = blame or Blame(str(path))
    env = config["env"]
    stage = config["stage"]
    env["track"] = _resolve_track(env["track"], path, where("env.track"))
    if is_pool(env["track"]):
        if stage == "multicar":
            raise PresetError(
                f"{where('env.track')}: a track pool is for one learner car (stage is 'multicar')"
            )
        try:
            pool_members(env["track"], env.get("track_exclude", ()))
        except RacingError as exc:
            raise PresetError(f"{where('env.track')}: {exc}") from exc
    env["reward"] = _resolve_reward(env["reward"], path.parent, where("env.reward"))
    if "num_cars" in env and stage != "multicar":
        raise PresetError(
            f"{where('env.num_cars')}: env.num_cars is only for stage 'multicar' (stage is {stage!r})"
        )
    for key in ("grid_spacing", "start_slots"):
        if key in env and stage not in ("multicar", "fixed_opponent"):
            raise PresetError(
                f"{where('env.' + key)}: env.{key} is only for races (stage is {stage!r})"
            )
    if stage == "time_trial" and (env.get("obstacles") or env.get("bots")):
        raise PresetError(
            f"{where.among('env.obstacles', 'env.bots', 'stage')}: stage 'time_trial' "
            "has no env.obstacles or env.bots; "
            "use stage 'object_avoidance' or 'fixed_opponent'"
        )
    entry = LEARNERS[config["learner"]["name"]]
    # A camera policy with a privileged value function gets the features in its critic.
    critic_state = config["learner"].get("critic_obs", "") == "state"
    if env.get("object_features", 0) and (
        entry.multi_agent
        or (env["observation"] == "camera" and not critic_state)
        or env["object_features"] < 0
    ):
        raise PresetError(
            f"{where.among('env.object_features', 'learner.name', 'env.observation')}: "
            "env.object_features needs a single-car learner on 'state' or 'camera_state' "
            "observations (or a camera one with learner.critic_obs = 'state') and a count >= 0"
        )
    if config["learner"].get("critic_obs", "") not in ("", "state"):
        raise PresetError(
            f"{where('learner.critic_obs')}: learner.critic_obs must be '' or 'state', got {config['learner']['critic_obs']!r}"
        )
    if critic_state and env["observation"] != "camera":
        raise PresetError(
            f"{where.among('learner.critic_obs', 'env.observation')}: "
            "learner.critic_obs = 'state' is for env.observation = 'camera' "
            f"(the policy sees the camera, the value function the state), got {env['observation']!r}"
        )
    if stage == "multicar" and not entry.multi_agent:
        raise PresetError(
            f"{where.among('stage', 'learner.name')}: learner {entry.name!r} trains one car; stage 'multicar' needs a multi-agent "
            f"learner ({', '.join(n for n, e in LEARNERS.items() if e.multi_agent)})"
        )
    if env["action_space"] != "continuous" and entry.name != "ppo":
        raise PresetError(
            f"{where.among('env.action_space', 'learner.name')}: env.action_space: learner {entry.name!r} needs 'continuous' actions "
            "(only 'ppo' learns a discrete action list)"
        )
    positive = {
        "env.max_steps": env["max_steps"],
        "env.laps": env["laps"],
        "env.frame_stack": env["frame_stack"],
        "learner.num_envs": config["learner"].get("num_envs", 1),
        "train.log_every": config["train"]["log_every"],
        "train.eval_episodes": config["train"]["eval_episodes"],
        "eval.episodes": config["eval"]["episodes"],
        "eval.max_steps": config["eval"]["max_steps"],
    }
    for key, value in positive.items():
        if value < 1:
            raise PresetError(f"{where(key)}: {key} must be >= 1, got {value}")
    for key in ("total_steps", "eval_every", "checkpoint_every"):
        if config["train"][key] < 0:
            raise PresetError(
                f"{where('train.' + key)}: train.{key} must be >= 0, got {config['train'][key]}"
            )
    # The option dataclasses check their own values; report them as preset errors.
    checks: list[tuple[str, Any]] = [
        ("learner", lambda: entry.make_config(learner_fields(config["learner"]), config["seed"])),
        ("env.camera", lambda: CameraConfig(**_tuples(env.get("camera", {})))),
        ("env.lidar", lambda: LidarConfig(**_tuples(env.get("lidar", {})))),
        ("env.speed_range", lambda: _check_speed_range(env["speed_range"])),
    ]
    if env["action_space"] == "continuous" and env.get("steering_range") is not None:
        checks.append(("env.steering_range", lambda: _check_steering_range(env["steering_range"])))
    if isinstance(env.get("image_randomization"), Mapping):
        checks.append(
            ("env.image_randomization", lambda: ImageRandomization(**env["image_randomization"]))
        )
    if isinstance(env.get("obstacles"), Mapping):
        checks.append(("env.obstacles", lambda: ObstacleConfig(**_tuples(env["obstacles"]))))
    for k, bot in enumerate(env.get("bots", [])):
        checks.append((f"env.bots[{k}]", lambda b=bot: LaneBotConfig(**_tuples(b))))
    for key, build in checks:
        try:
            build()
        except (ValueError, TypeError) as exc:
            raise PresetError(f"{where(key)}: {key}: {str(exc).splitlines()[0]}") from exc


def _check_speed_range(speed_range: Sequence[float]) -> None:
    car = CarConfig()
    lo, hi = speed_range
    if not car.min_speed <= lo < hi <= car.max_speed:
        raise PresetError(
            f"must satisfy {car.min_speed:g} <= low < high <= {car.max_speed:g} m/s, "
            f"got {list(speed_range)}"
        )


def _check_steering_range(steering_range: Sequence[float]) -> None:
    top = CarConfig().max_steering_deg
    lo, hi = steering_range
    if not -top <= lo < hi <= top:
        raise PresetError(
            f"must satisfy {-top:g} <= low < high <= {top:g} degrees, got {list(steering_range)}"
        )


def _tuples(d: Mapping[str, Any]) -> dict[str, Any]:
    return {
        k: tuple(tuple(x) if isinstance(x, list) else x for x in v) if isinstance(v, list) else v
        for k, v in d.items()
    }


#: Hidden layers of a learner's nets: how many, and how wide each. Beyond these a
#: net of a few state inputs gains nothing and the weights alone take gigabytes
#: (``[100000, 100000]`` is 10^10 weights).
MAX_HIDDEN_LAYERS = 8
MAX_HIDDEN_WIDTH = 4096


#: Learners whose rollouts can run in worker processes (train.rollout_workers, --ray).
ROLLOUT_WORKER_LEARNERS = ("ppo", "maddpg", "robust_maddpg")


def check_run_values(config: Mapping[str, Any], blame: Blame) -> None:
    """Values that are well-typed but unusable: a ``name`` that would put the run
    outside ``runs/`` (it names ``runs/<name>``), rollout workers a learner cannot use,
    hidden-layer lists out of range."""
    name = str(config["name"])
    if not name or "/" in name or "\\" in name or name in (".", "..") or "\0" in name:
        raise PresetError(
            f"{blame('name')}: name = {name!r} must be a plain folder name (no path "
            "separators, not '.' or '..'): the run goes to runs/<name>"
        )
    workers = int(config["train"].get("rollout_workers", 0))
    if workers:
        learner = str(config["learner"]["name"])
        if learner not in ROLLOUT_WORKER_LEARNERS:
            raise PresetError(
                f"{blame('train.rollout_workers')}: learner {learner!r} has no rollout "
                f"workers ({', '.join(ROLLOUT_WORKER_LEARNERS)} have); set it to 0"
            )
        if config["train"].get("env_processes"):
            raise PresetError(
                f"{blame('train.rollout_workers')}: train.rollout_workers and "
                "train.env_processes both put the envs in other processes: set one"
            )
        num_envs = int(config["learner"].get("num_envs", 1))
        if learner == "ppo" and workers > num_envs:
            raise PresetError(
                f"{blame('train.rollout_workers')}: PPO splits learner.num_envs = {num_envs} "
                f"envs over the workers; {workers} is more (at most {num_envs})"
            )
    for key, value in config["learner"].items():
        if key != "hidden" and not key.endswith("_hidden"):
            continue
        widths = list(value) if isinstance(value, list | tuple) else [value]
        ok = 1 <= len(widths) <= MAX_HIDDEN_LAYERS and all(
            isinstance(w, int) and not isinstance(w, bool) and 1 <= w <= MAX_HIDDEN_WIDTH
            for w in widths
        )
        if not ok:
            raise PresetError(
                f"{blame('learner.' + key)}: learner.{key} = {list(widths)} must be 1 to "
                f"{MAX_HIDDEN_LAYERS} layer widths, each an integer in [1, {MAX_HIDDEN_WIDTH}]"
            )
