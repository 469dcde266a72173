"""``race train --ray``: a preset's learner with its env steps on a Ray cluster.

:func:`ray_learner` wraps the learner a run built (fresh, resumed or warm-started)
in :class:`robust_marl.algos.ray_learners.RayPPO` or ``RayOffPolicy``; the workers
build the preset's training envs themselves, from the resolved config (the
functions below are pickled by reference, so every node needs this same
checkout installed). Ray is imported only when a run asks for it.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import gymnasium as gym

from racing.envs.multicar_env import MultiCarRaceEnv
from racing.envs.race_env import RaceEnv
from racing.envs.stages import make_env
from racing.experiment.runs.episode_stats import EpisodeStats, ParallelEpisodeStats
from racing.experiment.config.presets import PresetError
from racing.sim.quiet import quiet_native_output


@dataclass(frozen=True)
class RaySettings:
    """How a run uses Ray: ``address`` None starts a local cluster sized to this
    machine, else ``auto`` or the head's ``HOST:PORT``; ``workers`` None: one per
    CPU of the cluster (for PPO at most ``num_envs``)."""

    address: str | None = None
    workers: int | None = None
    cpus_per_worker: float = 1.0
    chunk: int = 64
    push_every: int = 1
    max_restarts: int = 3
    #: Forked processes on this machine, no cluster (``train.rollout_workers``).
    local: bool = False


def _vector_envs(
    config: Mapping[str, Any], first: int, count: int, records: list[dict[str, float]]
) -> Any:
    """Sub-envs ``first .. first + count - 1`` of the preset's training vector env."""
    from racing.experiment.runs.env_factory import train_env_spec, with_object_features
    from robust_marl.algos.ppo import make_vector_env

    stage, opts = train_env_spec(config)

    def one() -> gym.Env[Any, Any]:
        env = make_env(stage, **opts)
        assert isinstance(env, RaceEnv)
        return EpisodeStats(with_object_features(config, env), records)

    with quiet_native_output():
        return make_vector_env([one] * count)


def _parallel_env(config: Mapping[str, Any], worker: int, records: list[dict[str, float]]) -> Any:
    """One copy of the preset's PettingZoo training env."""
    from racing.experiment.runs.env_factory import build_env, train_env_spec

    stage, opts = train_env_spec(config)
    with quiet_native_output():
        env = build_env(config, stage, opts)
    assert isinstance(env, MultiCarRaceEnv)
    return ParallelEpisodeStats(env, records)


def ray_learner(
    config: Mapping[str, Any],
    learner: Any,
    settings: RaySettings,
    sink: list[dict[str, float]],
) -> Any:
    """``learner`` with its env steps on Ray (connect first: :func:`connect`)."""
    from robust_marl.algos.ray_learners import RayOffPolicy, RayPPO
    from robust_marl.algos.maddpg import MADDPG
    from robust_marl.algos.ppo import PPO
    from robust_marl.common.ray_rollouts import cluster_cpus

    name = config["learner"]["name"]
    if not isinstance(learner, PPO | MADDPG):
        raise PresetError(
            f"--ray: learner {name!r} has no Ray rollout workers yet "
            "(ppo, maddpg and robust_maddpg have); train it without --ray"
        )
    have = float(os.cpu_count() or 1) if settings.local else cluster_cpus()
    cpus = max(1, int(have // settings.cpus_per_worker))
    cfg = dict(config)
    if isinstance(learner, MADDPG):
        workers = settings.workers or cpus
        return RayOffPolicy(
            learner,
            functools.partial(_parallel_env, cfg),
            workers,
            chunk=settings.chunk,
            push_every=settings.push_every,
            sink=sink,
            cpus_per_worker=settings.cpus_per_worker,
            max_restarts=settings.max_restarts,
            local=settings.local,
        )
    num_envs = int(config["learner"]["num_envs"])
    workers = settings.workers or min(cpus, num_envs)
    if workers > num_envs:
        raise PresetError(
            f"--workers {workers}: PPO splits learner.num_envs = {num_envs} envs over the "
            "workers; ask for at most that many (or raise learner.num_envs)"
        )
    return RayPPO(
        learner,
        functools.partial(_vector_envs, cfg),
        workers,
        sink=sink,
        cpus_per_worker=settings.cpus_per_worker,
        max_restarts=settings.max_restarts,
        local=settings.local,
    )


def connect(settings: RaySettings) -> bool:
    """Start or join the cluster; True if this process started it (and must stop it).
    Local workers need none."""
    if settings.local:
        return False
    from robust_marl.common.ray_rollouts import start_ray

    return start_ray(settings.address)


def disconnect(learner: Any, started: bool) -> None:
    """End the workers of a Ray learner, and the cluster if this process started it."""
    from robust_marl.common.ray_rollouts import stop_ray

    close = getattr(learner, "close", None) if hasattr(learner, "pool") else None
    try:
        if close is not None:
            close()
    finally:
        if started:
            stop_ray()
