"""The one evaluation loop: deterministic episodes of any policy with ``act(obs, explore=False)``.

:func:`play_episodes` plays a PettingZoo ``ParallelEnv`` (joint actions, e.g. a
MADDPG learner) or a single Gymnasium env (PPO, or anything whose ``act`` maps
one observation to one action), episode ``k`` reset with ``seed + k`` so two
evaluations of the same policy agree exactly, and records per agent the
rewards, the reward terms (summed, and as vectors over ``term_names`` when
asked), the last info, and optionally the centralised input (``env.state()``
or all observations) a nature network needs. Every evaluation of the project
reads these records: the training callbacks (:func:`evaluator`), the robust
evaluation (:mod:`robust_marl.robust.robust_scores`) and ``race eval``
(``racing.experiment.runs.eval_episodes``, which adds DeepRacer's metrics and a video
through the ``on_reset`` / ``on_step`` hooks).

When does an episode end? ``until="any"`` (the learners' convention): when any
agent is terminated or truncated. ``until="all"`` (a race): when every agent
is done; an agent that finished keeps its last observation, the policy still
acts for it, and only live agents' actions are sent.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from robust_marl.errors import ConfigError

__all__ = [
    "EpisodeRecord",
    "evaluator",
    "gym_episodes",
    "mean_stats",
    "parallel_episodes",
    "play_episodes",
]

#: The agent name a single Gymnasium env's records use unless told otherwise.
GYM_AGENT = "agent"


@dataclass
class EpisodeRecord:
    """One episode, per agent: rewards ``(T_a,)``, term vectors ``(T_a, D)`` over the
    requested ``term_names`` (``D = 0`` without), sums of every term the infos
    reported, and the last info; ``inputs`` ``(T, S)``: the centralised input before
    each joint step (empty unless recorded). An agent's steps are the episode's
    first ``T_a`` steps (a car that finished stays finished)."""

    rewards: dict[str, np.ndarray]
    terms: dict[str, np.ndarray]
    term_sums: dict[str, dict[str, float]]
    last_info: dict[str, dict[str, Any]]
    length: int
    inputs: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))

    def ret(self, agent: str) -> float:
        """The agent's undiscounted return."""
        return float(self.rewards[agent].sum())


def centralised_input(env: Any, obs: Mapping[str, Any]) -> np.ndarray:
    """``env.state()`` if the env has one, else all agents' vector observations, flattened."""
    if hasattr(env, "state_space") and callable(getattr(env, "state", None)):
        return np.asarray(env.state(), np.float64).reshape(-1)
    parts = []
    for a in env.possible_agents:
        x = obs[a]
        if isinstance(x, Mapping) or np.asarray(x).dtype == np.uint8:
            raise ConfigError(
                "nature needs env.state() or vector observations; this env has neither"
            )
        parts.append(np.asarray(x, np.float64).reshape(-1))
    return np.concatenate(parts)


def _term_vector(
    info: Any, agent: str, term_names: Sequence[str], terms_key: str
) -> np.ndarray | None:
    if not term_names:
        return None
    table = info.get(terms_key) if isinstance(info, Mapping) else None
    if not isinstance(table, Mapping):
        raise ConfigError(f"info[{agent!r}] has no {terms_key!r} table of reward terms")
    missing = [n for n in term_names if n not in table]
    if missing:
        raise ConfigError(
            f"info[{agent!r}][{terms_key!r}] lacks term(s) {missing}; it has {sorted(table)}"
        )
    return np.array([float(table[n]) for n in term_names], np.float64)


class _Episode:
    """Accumulates one episode's record."""

    def __init__(self, agents: Sequence[str], infos: Mapping[str, Any], dim: int) -> None:
        self.rewards: dict[str, list[float]] = {a: [] for a in agents}
        self.terms: dict[str, list[np.ndarray]] = {a: [] for a in agents}
        self.sums: dict[str, dict[str, float]] = {a: {} for a in agents}
        self.last: dict[str, dict[str, Any]] = {a: dict(infos.get(a) or {}) for a in agents}
        self.inputs: list[np.ndarray] = []
        self.dim = dim
        self.steps = 0

    def add(self, agent: str, reward: float, info: Any, vec: np.ndarray | None, key: str) -> None:
        self.rewards[agent].append(float(reward))
        if vec is not None:
            self.terms[agent].append(vec)
        info = info if isinstance(info, Mapping) else {}
        table = info.get(key)
        if isinstance(table, Mapping):
            sums = self.sums[agent]
            for k, v in table.items():
                sums[k] = sums.get(k, 0.0) + float(v)
        self.last[agent] = {k: v for k, v in info.items() if k != key}

    def record(self) -> EpisodeRecord:
        return EpisodeRecord(
            rewards={a: np.asarray(v, np.float64) for a, v in self.rewards.items()},
            terms={a: np.stack(v) if v else np.zeros((0, self.dim)) for a, v in self.terms.items()},
            term_sums=self.sums,
            last_info=self.last,
            length=self.steps,
            inputs=np.stack(self.inputs) if self.inputs else np.zeros((0, 0)),
        )


def play_episodes(
    policy: Any,
    env: Any,
    episodes: int,
    seed: int,
    *,
    term_names: Sequence[str] = (),
    terms_key: str = "reward_terms",
    record_inputs: bool = False,
    until: str = "any",
    obs_fn: Callable[[Any], Any] | None = None,
    on_reset: Callable[[int, Any], None] | None = None,
    on_step: Callable[[int, Any, list[str]], None] | None = None,
    gym_agent: str = GYM_AGENT,
    max_steps: int = 100_000,
) -> list[EpisodeRecord]:
    """Deterministic episodes (module docstring); a term in ``term_names`` that an
    agent's info lacks is an error, never a silent 0.

    ``obs_fn`` picks what the policy sees from an observation (for example one
    part of a Dict observation); ``on_reset(k, obs)`` and ``on_step(k, obs,
    live_agents)`` see every raw observation (a video writer). A single
    Gymnasium env's one agent is named ``gym_agent``.
    """
    if episodes < 1:
        raise ConfigError(f"episodes must be >= 1, got {episodes}")
    if until not in ("any", "all"):
        raise ConfigError(f"until must be 'any' or 'all', got {until!r}")
    pick = obs_fn or (lambda o: o)
    parallel = hasattr(env, "possible_agents")
    out: list[EpisodeRecord] = []
    for k in range(episodes):
        obs, infos = env.reset(seed=seed + k)
        if on_reset is not None:
            on_reset(k, obs)
        if not parallel:
            ep = _Episode([gym_agent], {gym_agent: infos}, len(term_names))
            done = False
            while not done and ep.steps < max_steps:
                if record_inputs:
                    raise ConfigError("a single Gymnasium env has no centralised input")
                obs, reward, term, trunc, info = env.step(policy.act(pick(obs), explore=False))
                ep.steps += 1
                vec = _term_vector(info, gym_agent, term_names, terms_key)
                ep.add(gym_agent, float(reward), info, vec, terms_key)
                done = bool(term) or bool(trunc)
                if on_step is not None:
                    on_step(k, obs, [] if done else [gym_agent])
            out.append(ep.record())
            continue
        agents = list(env.possible_agents)
        ep = _Episode(agents, infos, len(term_names))
        last_obs = {a: pick(obs[a]) for a in env.agents}
        while env.agents and ep.steps < max_steps:
            if record_inputs:
                ep.inputs.append(centralised_input(env, obs if until == "any" else last_obs))
            seen = last_obs if until == "all" else {a: last_obs[a] for a in env.agents}
            actions = policy.act(seen, explore=False)
            obs, rewards, terms, truncs, infos = env.step({a: actions[a] for a in env.agents})
            ep.steps += 1
            for a, r in rewards.items():
                vec = _term_vector(infos.get(a), a, term_names, terms_key)
                ep.add(a, float(r), infos.get(a), vec, terms_key)
                if a in obs:
                    last_obs[a] = pick(obs[a])
            if on_step is not None:
                on_step(k, obs, list(env.agents))
            if until == "any" and any(bool(terms[a]) or bool(truncs[a]) for a in rewards):
                break
        out.append(ep.record())
    return out


def _returns(records: list[EpisodeRecord]) -> list[dict[str, float]]:
    out = []
    for rec in records:
        ep = {f"return/{a}": rec.ret(a) for a in rec.rewards}
        ep["return"] = float(np.mean([rec.ret(a) for a in rec.rewards]))
        ep["length"] = float(rec.length)
        out.append(ep)
    return out


def parallel_episodes(
    policy: Any, env: Any, episodes: int, seed: int, max_steps: int = 100_000
) -> list[dict[str, float]]:
    """Per-episode returns (``return/<agent>``, mean ``return``) and ``length``."""
    return _returns(play_episodes(policy, env, episodes, seed, max_steps=max_steps))


def gym_episodes(
    policy: Any, env: Any, episodes: int, seed: int, max_steps: int = 100_000
) -> list[dict[str, float]]:
    """Per-episode ``return`` and ``length`` on a single Gymnasium env."""
    recs = play_episodes(policy, env, episodes, seed, max_steps=max_steps)
    return [{"return": r.ret(GYM_AGENT), "length": float(r.length)} for r in recs]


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
