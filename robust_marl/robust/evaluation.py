"""Robust evaluation: how trained policies fare when the reward changes within its set.

:func:`robust_evaluate` runs deterministic episodes of any policy with
``act(obs, explore=False)`` (MADDPG, RobustMADDPG, ...) on a PettingZoo
``ParallelEnv`` whose infos carry each agent's reward terms, and scores every
agent's episodes under several rewards from the agent's
:class:`~robust_marl.robust.WeightSet`. Rewards never change the dynamics,
so one set of recorded episodes serves every reward:

* ``nominal``: the set's nominal weighting (``env_return`` is the env's own
  reward sum, a check: the two agree when the nominal weighting is the env's);
* ``points``: each named vertex (hull) or corner (box) as a fixed reward;
* ``worst_fixed``: the worst *fixed* weighting of the set for the mean episode
  (an arena's reward that is worst for these policies: the worst vertex of a
  hull, exact for a box and a ball too);
* ``stepwise_worst``: the exact worst case of a state-dependent nature,
  ``sum_t min_w w . t_t`` (the lower bound of anything a nature can do);
* ``nature``: a nature network trained against the frozen policies (on
  episodes of its own, other seeds) and scored on the evaluation episodes.

Returns are undiscounted sums; an episode ends when any agent is terminated
or truncated (the learners' convention). Every number comes with the mean and
a 95% Student-t interval over episodes. The result is plain JSON.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from scipy import stats

from robust_marl.common.nets import init_module
from robust_marl.errors import ConfigError
from robust_marl.robust.nature import NatureNet
from robust_marl.robust.weight_sets import WeightSet

__all__ = ["EpisodeRecord", "mean_ci95", "record_episodes", "robust_evaluate"]


def mean_ci95(values: Sequence[float] | np.ndarray) -> dict[str, Any]:
    """Mean, 95% Student-t half-width (None for one value) and count."""
    x = np.asarray(values, dtype=np.float64)
    if x.size == 0:
        raise ConfigError("mean_ci95 needs at least one value")
    half = None
    if x.size > 1:
        half = float(stats.t.ppf(0.975, x.size - 1) * x.std(ddof=1) / math.sqrt(x.size))
    return {"mean": float(x.mean()), "ci95": half, "n": int(x.size)}


@dataclass
class EpisodeRecord:
    """One episode: per agent, centralised inputs ``(T, S)``, terms ``(T, D)``, env rewards."""

    inputs: np.ndarray
    terms: dict[str, np.ndarray]
    rewards: dict[str, np.ndarray]
    last_info: dict[str, dict[str, Any]] = field(default_factory=dict)


def _centralised(env: Any, obs: Mapping[str, Any]) -> np.ndarray:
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


def record_episodes(
    policy: Any,
    env: Any,
    term_names: Sequence[str],
    episodes: int,
    seed: int,
    terms_key: str = "reward_terms",
    max_steps: int = 100_000,
) -> list[EpisodeRecord]:
    """Deterministic episodes (episode ``k`` reset with ``seed + k``) with their term vectors."""
    if episodes < 1:
        raise ConfigError(f"episodes must be >= 1, got {episodes}")
    agents = list(env.possible_agents)
    out: list[EpisodeRecord] = []
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + k)
        xs: list[np.ndarray] = []
        terms: dict[str, list[np.ndarray]] = {a: [] for a in agents}
        rewards: dict[str, list[float]] = {a: [] for a in agents}
        last: dict[str, dict[str, Any]] = {}
        for _ in range(max_steps):
            if not env.agents:
                break
            xs.append(_centralised(env, obs))
            actions = policy.act({a: obs[a] for a in env.agents}, explore=False)
            obs, rew, term, trunc, infos = env.step({a: actions[a] for a in env.agents})
            for a in agents:
                info = infos.get(a)
                table = info.get(terms_key) if isinstance(info, Mapping) else None
                if not isinstance(table, Mapping):
                    raise ConfigError(f"info[{a!r}] has no {terms_key!r} table of reward terms")
                missing = [n for n in term_names if n not in table]
                if missing:
                    raise ConfigError(f"info[{a!r}][{terms_key!r}] lacks term(s) {missing}")
                terms[a].append(np.array([float(table[n]) for n in term_names]))
                rewards[a].append(float(rew[a]))
                last[a] = {key: v for key, v in info.items() if key != terms_key}
            if any(bool(term[a]) or bool(trunc[a]) for a in rew):
                break
        out.append(
            EpisodeRecord(
                inputs=np.stack(xs),
                terms={a: np.stack(v) for a, v in terms.items()},
                rewards={a: np.asarray(v) for a, v in rewards.items()},
                last_info=last,
            )
        )
    return out


def _train_nature(
    weight_set: WeightSet,
    inputs: np.ndarray,
    terms: np.ndarray,
    steps: int,
    hidden: Sequence[int],
    lr: float,
    seed: int,
    batch_size: int = 1024,
) -> tuple[NatureNet, np.ndarray, np.ndarray, float]:
    """Fit a nature (on standardised inputs) minimising ``mean w(x) . t``; returns it,
    the input mean and scale, and its final training loss."""
    mean = inputs.mean(axis=0)
    scale = np.maximum(inputs.std(axis=0), 1e-6)
    x = torch.from_numpy(((inputs - mean) / scale).astype(np.float32))
    t = torch.from_numpy(terms)
    net = NatureNet([spaces.Box(-np.inf, np.inf, (x.shape[1],), np.float32)], weight_set, hidden)
    gen = torch.Generator().manual_seed(seed)
    init_module(net, gen)
    opt = torch.optim.Adam(net.parameters(), lr=lr)
    rng = np.random.default_rng(seed)
    loss = torch.zeros(())
    for _ in range(steps):
        idx = torch.from_numpy(rng.integers(0, len(x), size=min(batch_size, len(x))))
        loss = (net([x[idx]]) * t[idx]).sum(-1).mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
    with torch.no_grad():
        final = float((net([x]) * t).sum(-1).mean())
    return net, mean, scale, final


def _named(weight_set: WeightSet, w: np.ndarray) -> dict[str, float]:
    return {n: float(v) for n, v in zip(weight_set.term_names, w, strict=True)}


def robust_evaluate(
    policy: Any,
    env: Any,
    sets: Mapping[str, WeightSet],
    *,
    episodes: int = 10,
    seed: int = 10_000,
    nature_episodes: int = 10,
    nature_seed: int = 20_000,
    nature_steps: int = 300,
    nature_hidden: Sequence[int] = (64, 64),
    nature_lr: float = 3e-3,
    info_keys: Sequence[str] = (),
    terms_key: str = "reward_terms",
    max_steps: int = 100_000,
    torch_seed: int = 0,
) -> dict[str, Any]:
    """Evaluate ``policy`` on ``env`` for every agent in ``sets`` (see the module docstring).

    All sets must share one ``term_names``. ``info_keys`` are info entries whose
    last-step value is averaged per agent (for example ``completion_pct``).
    ``nature_episodes=0`` skips the trained nature. Returns
    ``{"episodes", "seed", "term_names", "agents": {agent: table}}``.
    """
    if not sets:
        raise ConfigError("robust_evaluate needs a weight set for at least one agent")
    names = {s.term_names for s in sets.values()}
    if len(names) != 1:
        raise ConfigError(f"all weight sets must use the same term_names, got {sorted(names)}")
    term_names = next(iter(names))
    unknown = sorted(set(sets) - set(env.possible_agents))
    if unknown:
        raise ConfigError(
            f"sets name unknown agents {unknown}; agents: {list(env.possible_agents)}"
        )
    evals = record_episodes(policy, env, term_names, episodes, seed, terms_key, max_steps)
    trains = (
        record_episodes(policy, env, term_names, nature_episodes, nature_seed, terms_key, max_steps)
        if nature_episodes > 0
        else []
    )
    table: dict[str, Any] = {}
    for i, (agent, ws) in enumerate(sets.items()):
        sums = np.stack([e.terms[agent].sum(axis=0) for e in evals])  # (E, D)
        row: dict[str, Any] = {
            "nominal": mean_ci95(sums @ ws.nominal),
            "env_return": mean_ci95([e.rewards[agent].sum() for e in evals]),
        }
        try:
            points = ws.points()
        except ValueError:
            points = {}  # too many box corners to list; worst_fixed stays exact
        row["points"] = {n: mean_ci95(sums @ w) for n, w in points.items()}
        w_fixed = ws.worst_case(sums.mean(axis=0))[0]
        row["worst_fixed"] = {**mean_ci95(sums @ w_fixed), "weights": _named(ws, w_fixed)}
        row["stepwise_worst"] = mean_ci95(
            [float(ws.worst_value(e.terms[agent]).sum()) for e in evals]
        )
        if trains:
            net, mu, sd, loss = _train_nature(
                ws,
                np.concatenate([e.inputs for e in trains]),
                np.concatenate([e.terms[agent] for e in trains]),
                nature_steps,
                nature_hidden,
                nature_lr,
                torch_seed + i,
            )
            rets, picked = [], []
            with torch.no_grad():
                for e in evals:
                    x = torch.from_numpy(((e.inputs - mu) / sd).astype(np.float32))
                    w = net([x]).numpy()
                    picked.append(w)
                    rets.append(float(np.sum(w * e.terms[agent])))
            row["nature"] = {
                **mean_ci95(rets),
                "train_loss_per_step": loss,
                "mean_weights": _named(ws, np.concatenate(picked).mean(axis=0)),
            }
        row["info"] = {}
        for key in info_keys:
            vals = [e.last_info[agent].get(key) for e in evals]
            if any(not isinstance(v, int | float) for v in vals):
                raise ConfigError(f"info[{agent!r}][{key!r}] is missing or not a number")
            row["info"][key] = float(np.mean(np.asarray(vals, dtype=np.float64)))
        row["length"] = mean_ci95([len(e.inputs) for e in evals])
        table[agent] = row
    return {
        "episodes": episodes,
        "seed": seed,
        "term_names": list(term_names),
        "agents": table,
    }
