"""Deterministic evaluation episodes for any learner with ``act(obs, explore=False)``.

``evaluate_parallel`` runs a PettingZoo ``ParallelEnv`` (joint actions from a
MADDPG learner); ``evaluate_gym`` a single Gymnasium env (PPO, or anything
whose ``act`` maps one observation to one action). Episode ``k`` is reset with
``seed + k`` so two evaluations of the same policy agree exactly.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np


def parallel_episodes(
    policy: Any, env: Any, episodes: int, seed: int, max_steps: int = 100_000
) -> list[dict[str, float]]:
    """Per-episode returns (``return/<agent>``, mean ``return``) and ``length``."""
    out: list[dict[str, float]] = []
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + k)
        totals = dict.fromkeys(env.possible_agents, 0.0)
        steps = 0
        while env.agents and steps < max_steps:
            actions = policy.act({a: obs[a] for a in env.agents}, explore=False)
            obs, rewards, terms, truncs, _ = env.step({a: actions[a] for a in env.agents})
            steps += 1
            for a, r in rewards.items():
                totals[a] += float(r)
            if any(bool(terms[a]) or bool(truncs[a]) for a in rewards):
                break
        ep = {f"return/{a}": v for a, v in totals.items()}
        ep["return"] = float(np.mean(list(totals.values())))
        ep["length"] = float(steps)
        out.append(ep)
    return out


def gym_episodes(
    policy: Any, env: Any, episodes: int, seed: int, max_steps: int = 100_000
) -> list[dict[str, float]]:
    """Per-episode ``return`` and ``length`` on a single Gymnasium env."""
    out: list[dict[str, float]] = []
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + k)
        total, steps, done = 0.0, 0, False
        while not done and steps < max_steps:
            obs, reward, term, trunc, _ = env.step(policy.act(obs, explore=False))
            total += float(reward)
            steps += 1
            done = bool(term) or bool(trunc)
        out.append({"return": total, "length": float(steps)})
    return out


def mean_stats(episodes: list[dict[str, float]]) -> dict[str, float]:
    """Mean of every key over episodes."""
    keys = sorted({k for e in episodes for k in e})
    return {k: float(np.mean([e[k] for e in episodes])) for k in keys}


def evaluator(
    env: Any, episodes: int, seed: int, parallel: bool
) -> Callable[[Any], dict[str, float]]:
    """A function ``learner -> mean stats`` for :class:`robust_marl.common.training.EvalCallback`."""
    run = parallel_episodes if parallel else gym_episodes
    return lambda learner: mean_stats(run(learner, env, episodes, seed))
