"""The envs of a resolved preset: training (vectorised or PettingZoo) and evaluation."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym

from racing.envs.multicar_env import MultiCarRaceEnv
from racing.envs.object_features import HORIZON, ObjectFeatures
from racing.envs.race_env import RaceEnv
from racing.envs.stages import make_env, make_parallel_env
from racing.experiment.config.learner_registry import LEARNERS
from racing.experiment.config.presets import RUN_ENV_KEYS
from racing.experiment.runs.episode_stats import (
    EpisodeRecords,
    EpisodeStats,
    Guard,
    ParallelEpisodeStats,
    stats_in_subprocess,
)
from racing.sim.quiet import quiet_native_output
from robust_marl.algos.ppo import make_vector_env


def env_spec(
    config: Mapping[str, Any],
    *,
    evaluation: bool = False,
    video: bool = False,
    bots: list[Any] | None = None,
) -> tuple[str, dict[str, Any]]:
    """(stage, env options) for a resolved config.

    ``evaluation`` applies the ``[eval]`` limits (and drops the image randomisation),
    ``video`` adds the on-car camera (observation "camera_state", or "camera_lidar" for a
    lidar policy) for the video inset, ``bots`` replaces the opponents.
    Whether the stage is built as a Gymnasium or a PettingZoo env is the
    learner's choice (:func:`build_env`).
    """
    stage = str(config["stage"])
    opts: dict[str, Any] = {k: v for k, v in config["env"].items() if k not in RUN_ENV_KEYS}
    opts["speed_range"] = tuple(opts["speed_range"])
    if evaluation:
        # Image randomisation is a training-time augmentation: evaluations see clean frames.
        opts.pop("image_randomization", None)
        opts["max_steps"] = config["eval"]["max_steps"]
        opts["random_start"] = config["eval"]["random_start"]
    if video and opts["observation"] == "state":
        opts["observation"] = "camera_state"
    if video and opts["observation"] == "lidar":
        opts["observation"] = "camera_lidar"
    if bots is not None:
        opts["bots"] = bots
    return stage, opts


def build_env(config: Mapping[str, Any], stage: str, opts: dict[str, Any]) -> Any:
    """The stage's env for the config's learner: a multi-agent learner always gets
    the PettingZoo env (stages 0-2 as a one-learner race, see
    :func:`racing.envs.stages.make_parallel_env`), a single-agent one the Gymnasium env."""
    if LEARNERS[config["learner"]["name"]].multi_agent:
        return make_parallel_env(stage, **opts)
    return make_env(stage, **opts)


def privileged_key(config: Mapping[str, Any]) -> str:
    """The observation key only the learner's value function reads ("" if none)."""
    return str(config["learner"].get("critic_obs", "") or "")


def train_env_spec(config: Mapping[str, Any]) -> tuple[str, dict[str, Any]]:
    """:func:`env_spec` for training envs (here or on Ray workers): a camera run whose
    value function reads the privileged state trains on observation "camera_state"."""
    stage, opts = env_spec(config)
    if privileged_key(config) == "state" and opts["observation"] == "camera":
        opts["observation"] = "camera_state"
    return stage, opts


def reward_label(config: Mapping[str, Any]) -> str:
    """``env.reward = ...`` as the preset gives it, for messages about the reward: a
    reward file's path in full (the user needs it), a table of weights cut at 80 characters."""
    reward = config["env"].get("reward")
    text = str(reward)
    if isinstance(reward, str):
        return f"env.reward = {text}"
    return f"env.reward = {text if len(text) <= 80 else text[:77] + '...'}"


def make_train_env(
    config: Mapping[str, Any], sink: list[dict[str, float]], guard: Guard | None = None
) -> Any:
    """The training env: a vector env of ``num_envs`` copies, or one ParallelEnv;
    ``guard`` is entered around every env step (see GracefulStop.interruptible).

    A learner whose value function reads the privileged state (``learner.critic_obs``)
    trains on observation "camera_state" (camera for the policy, state + box features for
    the critic); its evaluation envs give the camera alone."""
    entry = LEARNERS[config["learner"]["name"]]
    stage, opts = train_env_spec(config)
    if entry.multi_agent:
        with quiet_native_output():
            env = build_env(config, stage, opts)
        assert isinstance(env, MultiCarRaceEnv)
        return ParallelEpisodeStats(env, sink, guard, reward_name=reward_label(config))

    def one() -> gym.Env[Any, Any]:
        env = make_env(stage, **opts)
        assert isinstance(env, RaceEnv)
        return EpisodeStats(
            with_object_features(config, env), sink, guard, reward_name=reward_label(config)
        )

    n = int(config["learner"]["num_envs"])
    if config["train"].get("env_processes"):

        def bare() -> gym.Env[Any, Any]:
            env = make_env(stage, **opts)
            assert isinstance(env, RaceEnv)
            return with_object_features(config, env)

        worker = stats_in_subprocess(bare, reward_label(config))
        return EpisodeRecords(make_vector_env([worker] * n, asynchronous=True), sink)
    with quiet_native_output():
        return make_vector_env([one] * n)


def make_eval_env(
    config: Mapping[str, Any],
    video: bool = False,
    bots: list[Any] | None = None,
    training: bool = False,
) -> Any:
    """The evaluation env of ``config``; ``training``: the one of the periodic
    evaluations during training (``train.eval_random_start``)."""
    stage, opts = env_spec(config, evaluation=True, video=video, bots=bots)
    if training:
        opts["random_start"] = bool(config["train"].get("eval_random_start", False))
    with quiet_native_output():
        env = build_env(config, stage, opts)
    return env if isinstance(env, MultiCarRaceEnv) else with_object_features(config, env)


def with_object_features(config: Mapping[str, Any], env: RaceEnv) -> Any:
    """``env`` wrapped with :class:`ObjectFeatures` when the preset asks for them."""
    k = int(config["env"].get("object_features", 0))
    view = str(config["env"].get("object_features_view", "track"))
    # A camera-only env (a privileged-critic run acting) has no state to extend.
    sees_state = env.observation_name in ("state", "camera_state")
    if k < 1 or not sees_state:
        return env
    return ObjectFeatures(env, k, horizon=object_features_horizon(config), view=view)


def object_features_horizon(config: Mapping[str, Any]) -> float:
    """How far ahead (metres) a config's box features look (``env.object_features_horizon``)."""
    return float(config["env"].get("object_features_horizon", HORIZON))
