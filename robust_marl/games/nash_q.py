"""Nash-Q and robust Nash-Q learning from sampled transitions.

* :func:`nash_q` (Hu & Wellman 2003): every agent's Q-table is kept;
  ``Q_i(s,a) <- (1 - alpha) Q_i(s,a) + alpha (r_i + gamma NashQ_i(s'))``,
  where ``NashQ_i(s')`` is agent i's value at the selected equilibrium of
  the stage game ``(Q_1(s'), ..., Q_N(s'))``.
* :func:`robust_nash_q`: the robust Nash-Q of Zhang et al. (NeurIPS 2020), target
  ``R*_i(s)[a] + gamma NashQ_i(s')`` with ``R*`` nature's worst-case reward
  for the taken action at the robust stage equilibrium. It is implemented by
  learning the continuation part ``C_i(s,a) ≈ gamma E[V_i(s')]`` by the
  same Robbins-Monro update, so the stage game at s is the robust game with
  sets ``{R + C_i(s) : R in reward_sets[s][i]}`` and ``Q_i = R*_i + C_i``;
  this is that update with nature's reward re-evaluated at the
  current tables instead of averaged into Q.

Learners explore off-policy, as in Hu & Wellman's offline experiments.
With ``exploration="uniform"`` each episode starts in a uniformly drawn
non-terminal state and every agent acts uniformly at random; with
``exploration="least_visited"`` (default) an episode starts in the
least-visited non-terminal state and the least-tried joint action is taken
(ties broken at random), which visits every (state, joint action) about
equally often. An episode ends on a terminal state or after
``max_episode_steps``. Step size for the n-th update of ``(s, a)`` is
``n ** -alpha_exponent`` (Robbins-Monro for exponents in (0.5, 1]).
Rewards are the game's (expected) reward tables ``R(s, a)``, a known function
of state and joint action; transitions are only sampled. Terminal states are
not learned (episodes end there): their continuation is 0, which is also
their value in value iteration, because a terminal state's reward and reward
set are zero (:class:`~robust_marl.games.markov_game.MarkovGame` checks it).

Equilibrium selection is the sticky rule of value iteration
(:mod:`robust_marl.games.stage_games`): each state caches its stage profile
and keeps it while it is still a stage equilibrium of the current tables
within ``sticky_tol`` (checked whenever the state's tables have changed);
only then is the stage game solved again and ``selection`` applied. The
final policy is the cache checked against the final tables, so ``q``,
``values`` and ``policy`` of the result agree, and ``gap`` reports its
largest stage gap (recomputed from the definitions).
"""

from __future__ import annotations

from typing import TypedDict, Unpack

import numpy as np

from robust_marl.games.markov_game import MarkovGame
from robust_marl.games.matrix_game import FloatArray, Profile
from robust_marl.games.payoff_sets import joint_distribution
from robust_marl.games.stage_games import StageGames
from robust_marl.games.value_iteration import GameSolution, stage_gap

__all__ = ["nash_q", "robust_nash_q"]


def _check(
    rng: np.random.Generator, exploration: str, n_samples: int, alpha_exponent: float
) -> None:
    if not isinstance(rng, np.random.Generator):
        raise ValueError("rng must be a numpy.random.Generator")
    if exploration not in ("uniform", "least_visited"):
        raise ValueError(f"exploration must be 'uniform' or 'least_visited', got {exploration!r}")
    if n_samples < 1:
        raise ValueError(f"n_samples must be positive, got {n_samples}")
    if not 0.5 < alpha_exponent <= 1.0:
        raise ValueError(
            f"alpha_exponent must be in (0.5, 1] for Robbins-Monro steps, got {alpha_exponent}"
        )


def _learn(
    game: MarkovGame,
    stages: StageGames,
    n_samples: int,
    rng: np.random.Generator,
    alpha_exponent: float,
    max_episode_steps: int,
    log_every: int,
    reference: FloatArray | None,
    exploration: str,
) -> GameSolution:
    _check(rng, exploration, n_samples, alpha_exponent)
    robust = stages.robust
    n_agents, n = game.n_agents, game.n_states
    shape = (n_agents, n, *game.n_actions)
    if reference is not None and reference.shape != shape:
        raise ValueError(f"reference Q has shape {reference.shape}, expected {shape}")
    rewards = stages.rewards
    # Learned table: Q (nominal) or the continuation C (robust).
    table = np.zeros(shape)
    counts = np.zeros((n, *game.n_actions))
    cached: list[Profile | None] = [None] * n  # the sticky rule's current profile per state
    checked = np.zeros(n, dtype=bool)  # cached profile verified against the current tables
    nature = np.zeros(shape)  # nature's tables at the cached profile (robust)
    nature_ok = np.zeros(n, dtype=bool)
    starts = np.flatnonzero(~game.terminal)
    cum = np.cumsum(game.transitions, axis=-1)

    def cont_of(s: int) -> FloatArray:
        return table[:, s] if robust else table[:, s] - rewards[:, s]

    def stage_at(s: int) -> Profile:
        if not checked[s]:
            sol = stages.select(s, cont_of(s), need_nature=False)
            if not sol.kept:
                nature_ok[s] = False
            cached[s] = sol.profile
            checked[s] = True
        pol = cached[s]
        assert pol is not None
        return pol

    def value_at(s: int) -> FloatArray:
        if game.terminal[s]:
            return np.zeros(n_agents)
        joint = joint_distribution(stage_at(s))
        axes = tuple(range(1, joint.ndim + 1))
        own = np.sum(table[:, s] * joint, axis=axes)
        if not robust:
            return own
        sets = game.reward_sets
        assert sets is not None
        return own + np.array([u.worst_value(joint) for u in sets[s]])

    def current_q() -> FloatArray:
        if not robust:
            return table.copy()
        for s in (int(k) for k in starts):
            pol = stage_at(s)
            if not nature_ok[s]:
                nature[:, s] = stages.evaluate(s, cont_of(s), pol, need_nature=True).nature
                nature_ok[s] = True
        return nature + table

    samples_log, change_log, error_log = [], [], []
    last = current_q()
    steps = 0
    n_joint = int(np.prod(game.n_actions))
    state_visits = np.zeros(n)

    def next_start() -> int:
        if exploration == "uniform":
            return int(rng.choice(starts))
        v = state_visits[starts]
        return int(rng.choice(starts[v == v.min()]))

    state = next_start()
    for t in range(1, n_samples + 1):
        if exploration == "uniform":
            action = tuple(int(rng.integers(k)) for k in game.n_actions)
        else:
            c = counts[state].ravel()
            pick = int(rng.choice(np.flatnonzero(c == c.min())))
            action = tuple(int(a) for a in np.unravel_index(pick, game.n_actions))
        state_visits[state] += 1.0 / n_joint
        nxt = int(np.searchsorted(cum[(state, *action)], rng.random(), side="right"))
        nxt = min(nxt, n - 1)
        idx = (state, *action)
        counts[idx] += 1.0
        alpha = counts[idx] ** -alpha_exponent
        target = game.gamma * value_at(nxt)
        cell: tuple[slice | int, ...] = (slice(None), *idx)
        if not robust:
            target = target + rewards[cell]
        table[cell] += alpha * (target - table[cell])
        checked[state] = False
        nature_ok[state] = False
        steps += 1
        if game.terminal[nxt] or steps >= max_episode_steps:
            state, steps = next_start(), 0
        else:
            state = nxt
        if t % log_every == 0 or t == n_samples:
            q = current_q()
            samples_log.append(t)
            change_log.append(float(np.max(np.abs(q - last))))
            if reference is not None:
                error_log.append(float(np.max(np.abs(q - reference))))
            last = q
    # The final policy: the cache, checked against the final tables.
    q = current_q()
    zero = np.zeros((n_agents, *game.n_actions))
    policy: list[Profile] = []
    values = np.zeros((n_agents, n))
    for s in range(n):
        if game.terminal[s]:
            policy.append(stages.solve(s, zero, need_nature=False).profile)  # any profile
        else:
            policy.append(stage_at(s))
            values[:, s] = value_at(s)
    curve = {"samples": np.array(samples_log, dtype=float), "q_change": np.array(change_log)}
    if reference is not None:
        curve["error"] = np.array(error_log)
    nature_out = nature.copy() if robust else None
    return GameSolution(
        q,
        values,
        tuple(policy),
        nature_out,
        curve,
        n_samples,
        counts,
        gap=stage_gap(game, q, nature_out, tuple(policy)),
    )


def nash_q(
    game: MarkovGame,
    n_samples: int,
    rng: np.random.Generator,
    alpha_exponent: float = 0.7,
    selection: str = "welfare",
    tie_tol: float = 1e-6,
    sticky_tol: float = 1e-6,
    refresh_tol: float = 1e-3,
    max_episode_steps: int = 100,
    log_every: int = 1000,
    reference: FloatArray | None = None,
    exploration: str = "least_visited",
    robust: bool = False,
) -> GameSolution:
    """Nash-Q learning (Hu & Wellman 2003) from sampled transitions (see the module
    docstring); ``robust``: with nature's worst-case reward (:func:`robust_nash_q`)."""
    return _learn(
        game,
        StageGames(game, robust, selection, tie_tol, sticky_tol, refresh_tol),
        n_samples,
        rng,
        alpha_exponent,
        max_episode_steps,
        log_every,
        reference,
        exploration,
    )


class NashQOptions(TypedDict, total=False):
    """The learning options of :func:`nash_q` (its defaults hold where one is left out)."""

    alpha_exponent: float
    selection: str
    tie_tol: float
    sticky_tol: float
    refresh_tol: float
    max_episode_steps: int
    log_every: int
    reference: FloatArray | None
    exploration: str


def robust_nash_q(
    game: MarkovGame, n_samples: int, rng: np.random.Generator, **options: Unpack[NashQOptions]
) -> GameSolution:
    """Robust Nash-Q learning with nature's worst-case reward (see the module docstring)."""
    return nash_q(game, n_samples, rng, robust=True, **options)
