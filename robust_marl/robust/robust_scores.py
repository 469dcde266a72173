"""Robust evaluation: how trained policies fare when the reward changes within its set.

:func:`robust_evaluate` plays deterministic episodes of any policy with
``act(obs, explore=False)`` (MADDPG, RobustMADDPG, ...) on a PettingZoo
``ParallelEnv`` whose infos carry each agent's reward terms, through the
project's one evaluation loop
(:func:`robust_marl.common.episodes.play_episodes`), and
:func:`robust_scores` scores every agent's recorded episodes under several
rewards from the agent's :class:`~robust_marl.robust.WeightSet` (``race eval``
calls it on the episodes it plays for DeepRacer's metrics). Rewards never
change the dynamics, so one set of recorded episodes serves every reward:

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
or truncated (the learners' convention; ``until="all"``: when every car is done,
as a race is scored). Every number comes with the mean and
a 95% Student-t interval and the standard deviation over episodes. The result
is plain JSON.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from scipy import stats

from robust_marl.common.episodes import EpisodeRecord, play_episodes
from robust_marl.common.nets import init_module
from robust_marl.errors import ConfigError
from robust_marl.robust.nature import NatureNet
from robust_marl.robust.weight_sets import MAX_CORNERS, WeightSet

__all__ = ["mean_ci95", "robust_evaluate", "robust_scores", "robust_table", "shared_terms"]


def mean_ci95(values: Sequence[float] | np.ndarray) -> dict[str, Any]:
    """Mean, sample standard deviation and 95% Student-t half-width (both None for one
    value) and count. The std is the spread of the values themselves (over episodes,
    say), which the half-width shrinks with the count."""
    x = np.asarray(values, dtype=np.float64)
    if x.size == 0:
        raise ConfigError("mean_ci95 needs at least one value")
    half = std = None
    if x.size > 1:
        std = float(x.std(ddof=1))
        half = float(stats.t.ppf(0.975, x.size - 1) * std / math.sqrt(x.size))
    return {"mean": float(x.mean()), "std": std, "ci95": half, "n": int(x.size)}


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


def shared_terms(sets: Mapping[str, WeightSet], agents: Sequence[str]) -> tuple[str, ...]:
    """The one ``term_names`` of all sets (an error if they differ or name unknown agents)."""
    if not sets:
        raise ConfigError("robust evaluation needs a weight set for at least one agent")
    names = {s.term_names for s in sets.values()}
    if len(names) != 1:
        raise ConfigError(f"all weight sets must use the same term_names, got {sorted(names)}")
    unknown = sorted(set(sets) - set(agents))
    if unknown:
        raise ConfigError(f"sets name unknown agents {unknown}; agents: {list(agents)}")
    return next(iter(names))


def robust_scores(
    evals: Sequence[EpisodeRecord],
    sets: Mapping[str, WeightSet],
    nature_records: Sequence[EpisodeRecord] = (),
    *,
    nature_steps: int = 300,
    nature_hidden: Sequence[int] = (64, 64),
    nature_lr: float = 3e-3,
    info_keys: Sequence[str] = (),
    torch_seed: int = 0,
) -> dict[str, dict[str, Any]]:
    """Score recorded episodes (module docstring) for every agent of ``sets``.

    The records must hold term vectors over the sets' ``term_names``
    (:func:`~robust_marl.common.episodes.play_episodes` with ``term_names``);
    a trained nature needs ``nature_records`` with centralised inputs. A box with
    more than :data:`~robust_marl.robust.weight_sets.MAX_CORNERS` corners lists
    none: its worst fixed weighting and state-wise worst are closed-form per term.
    """
    table: dict[str, Any] = {}
    for i, (agent, ws) in enumerate(sets.items()):
        for e in evals:
            if e.terms[agent].shape[1:] != (ws.dim,):
                raise ConfigError(f"records lack {agent!r}'s term vectors over {ws.term_names}")
        sums = np.stack([e.terms[agent].sum(axis=0) for e in evals])  # (E, D)
        row: dict[str, Any] = {
            "nominal": mean_ci95(sums @ ws.nominal),
            "env_return": mean_ci95([e.ret(agent) for e in evals]),
        }
        points = ws.points() if ws.point_count() <= MAX_CORNERS else {}
        row["points"] = {n: mean_ci95(sums @ w) for n, w in points.items()}
        w_fixed = ws.worst_case(sums.mean(axis=0))[0]
        row["worst_fixed"] = {**mean_ci95(sums @ w_fixed), "weights": _named(ws, w_fixed)}
        row["stepwise_worst"] = mean_ci95(
            [float(ws.worst_value(e.terms[agent]).sum()) for e in evals]
        )
        if nature_records:
            # An agent's steps are the episode's first T_a joint steps.
            net, mu, sd, loss = _train_nature(
                ws,
                np.concatenate([e.inputs[: len(e.terms[agent])] for e in nature_records]),
                np.concatenate([e.terms[agent] for e in nature_records]),
                nature_steps,
                nature_hidden,
                nature_lr,
                torch_seed + i,
            )
            rets, picked = [], []
            with torch.no_grad():
                for e in evals:
                    x = e.inputs[: len(e.terms[agent])]
                    w = net([torch.from_numpy(((x - mu) / sd).astype(np.float32))]).numpy()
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
        row["length"] = mean_ci95([len(e.terms[agent]) for e in evals])
        table[agent] = row
    return table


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
    until: str = "any",
) -> dict[str, Any]:
    """Play and score ``policy`` on ``env`` for every agent in ``sets`` (module docstring).

    All sets must share one ``term_names``. ``info_keys`` are info entries whose
    last-step value is averaged per agent (for example ``completion_pct``).
    ``nature_episodes=0`` skips the trained nature. Returns
    ``{"episodes", "seed", "term_names", "agents": {agent: table}}``.
    """
    term_names = shared_terms(sets, env.possible_agents)

    def play(n: int, s: int) -> list[EpisodeRecord]:
        return play_episodes(
            policy, env, n, s, term_names=term_names, terms_key=terms_key,
            record_inputs=True, until=until, max_steps=max_steps,
        )  # fmt: skip

    evals = play(episodes, seed)
    trains = play(nature_episodes, nature_seed) if nature_episodes > 0 else []
    table = robust_scores(
        evals, sets, trains, nature_steps=nature_steps, nature_hidden=nature_hidden,
        nature_lr=nature_lr, info_keys=info_keys, torch_seed=torch_seed,
    )  # fmt: skip
    return {"episodes": episodes, "seed": seed, "term_names": list(term_names), "agents": table}


def _cell(x: Mapping[str, Any] | None) -> str:
    if x is None:
        return "-"
    half = "" if x["ci95"] is None else f" ± {x['ci95']:.1f}"
    return f"{x['mean']:.1f}{half} (n={x['n']})"


def robust_table(table: Mapping[str, Mapping[str, Any]]) -> str:
    """:func:`robust_scores`' returns as text, one column per agent: mean ± 95% (n)."""
    agents = list(table)
    names = sorted({n for r in table.values() for n in r["points"]})
    rows: list[tuple[str, Any]] = [("return, nominal reward", lambda r: r["nominal"])]
    rows += [(f"return at {n}", lambda r, n=n: r["points"].get(n)) for n in names]
    rows += [
        ("worst fixed weighting (arena)", lambda r: r["worst_fixed"]),
        ("exact state-wise worst", lambda r: r["stepwise_worst"]),
        ("trained-nature worst", lambda r: r.get("nature")),
    ]
    cols = [[_cell(get(table[a])) for a in agents] for _, get in rows]
    width = max(len(label) for label, _ in rows)
    cw = [max(len(a), *(len(c[j]) for c in cols)) for j, a in enumerate(agents)]
    lines = [" " * width + "  " + "  ".join(a.rjust(w) for a, w in zip(agents, cw, strict=True))]
    for (label, _), cells in zip(rows, cols, strict=True):
        lines.append(
            label.ljust(width)
            + "  "
            + "  ".join(c.rjust(w) for c, w in zip(cells, cw, strict=True))
        )
    return "\n".join(lines)
