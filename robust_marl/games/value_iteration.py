"""Equilibrium value iteration on a known model: Nash and robust value iteration.

Both solve, in every state, a *stage game* whose payoff for agent i at joint
action a is ``R_i(s, a) + gamma * sum_s' P(s'|s,a) V_i(s')`` and back up the
equilibrium value (:mod:`robust_marl.games.stage_games`):

* :func:`nash_value_iteration`: the stage game is an ordinary normal-form
  game (:func:`~robust_marl.games.nash.solve_nash`).
* :func:`robust_value_iteration`: agent i's stage payoff is uncertain, in
  the set ``{R + gamma P V_i : R in reward_sets[s][i]}``; the stage game is
  solved by :func:`~robust_marl.games.robust_nash.solve_robust_nash` and the
  backed-up value is the worst-case value (the robust Bellman operator of
  Zhang et al. (NeurIPS 2020) and of Kardeş et al. 2011). Q-values are reported with
  nature's worst-case reward: ``Q_i(s, a) = R*_i(s)[a] + gamma P V_i``.

Equilibrium selection is *sticky* (the stage-games module says why): a
state keeps last sweep's profile while it is still a (robust) stage
equilibrium, within ``sticky_tol``; otherwise ``selection`` picks among the
stage game's equilibria. A fresh welfare choice in every sweep makes the
racing grid's robust value iteration cycle between two profiles.

Each sweep of stage-game solves is followed by exact evaluation of the
selected stationary policy (a linear solve, as in modified policy
iteration), which reaches the fixed point in a handful of sweeps where
plain iteration at ``gamma = 0.99`` would need thousands; iteration stops
when the Bellman residual ``max |T(V) - V|`` is at most ``tol``. Set
``policy_evaluation=False`` for plain value iteration.

**What a result holds**, converged or not: ``q`` is the stage games of the
last sweep (built from the values that sweep started from), ``policy`` the
profiles selected in them and ``values`` those profiles' stage values
``T(V)``; so the three always agree with each other, and ``gap`` (the
largest stage (robust) Nash gap of ``policy`` in ``q``, recomputed from the
definitions) certifies it. ``converged`` says whether ``values`` is also a
fixed point (residual within ``tol``); pass ``require_convergence=True`` to
get an error instead of an unconverged result.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TypedDict, Unpack

import numpy as np

from robust_marl.games.markov_game import MarkovGame
from robust_marl.games.matrix_game import FloatArray, Profile
from robust_marl.games.payoff_sets import joint_distribution
from robust_marl.games.stage_games import StageGames

__all__ = [
    "GameSolution",
    "markov_perfect_gap",
    "nash_value_iteration",
    "policy_values",
    "robust_value_iteration",
    "stage_gap",
]


@dataclass(frozen=True)
class GameSolution:
    """Result of value iteration or Q-learning.

    Attributes:
        q: ``(N, S, *A)`` Q-tables (robust: with nature's worst-case reward).
        values: ``(N, S)`` equilibrium (worst-case) values per agent and state.
        policy: per state, the selected equilibrium strategies.
        nature: ``(N, S, *A)`` nature's worst-case reward tables, or ``None``.
        curve: learning curve. Value iteration: ``{"residual": per sweep,
            "kept": states whose profile was kept, per sweep}``. Learners:
            ``{"samples", "q_change"}`` and, if a reference was given,
            ``"error"`` (max abs difference to it), every ``log_every`` samples.
        iterations: sweeps (value iteration) or samples (learners).
        visits: learners only, ``(S, *A)`` update counts per state and joint action.
        converged: value iteration only: whether the Bellman residual reached
            ``tol`` within ``max_iter`` sweeps; ``None`` for learners.
        gap: the largest (robust) Nash gap of ``policy`` in the stage games
            of ``q`` over non-terminal states, recomputed from the definitions.
    """

    q: FloatArray
    values: FloatArray
    policy: tuple[Profile, ...]
    nature: FloatArray | None
    curve: dict[str, FloatArray]
    iterations: int
    visits: FloatArray | None = None
    converged: bool | None = None
    gap: float = float("nan")


def stage_gap(
    game: MarkovGame, q: FloatArray, nature: FloatArray | None, policy: tuple[Profile, ...]
) -> float:
    """Largest stage (robust) Nash gap of ``policy`` in the stage games given by ``q``.

    Nominal (``nature is None``): the stage game at ``s`` is ``q[:, s]``.
    Robust: the continuation is ``q - nature`` and each agent's payoff set is
    its reward set shifted by it. Terminal states are skipped.
    """
    stages = StageGames(game, nature is not None, "first", 0.0, 0.0)
    gap = 0.0
    for s in (int(k) for k in np.flatnonzero(~game.terminal)):
        cont = q[:, s] - (nature[:, s] if nature is not None else stages.rewards[:, s])
        gap = max(gap, stages.gap(s, cont, policy[s]))
    return gap


def _evaluate(game: MarkovGame, policy: list[Profile], rewards: FloatArray) -> FloatArray:
    """Exact values of a stationary joint policy with per-agent reward tables ``(N, S, *A)``."""
    n = game.n_states
    joint = np.stack([joint_distribution(p) for p in policy])  # (S, *A)
    axes = tuple(range(1, joint.ndim))
    flat = joint.reshape(n, -1)
    p_pi = np.einsum("sat,sa->st", game.transitions.reshape(n, flat.shape[1], n), flat)
    lhs = np.eye(n) - game.gamma * p_pi
    r_pi = np.stack([np.sum(rw * joint, axis=axes) for rw in rewards])
    return np.linalg.solve(lhs, r_pi.T).T


def policy_values(game: MarkovGame, policy: Sequence[Profile], robust: bool) -> FloatArray:
    """Exact ``(N, S)`` values of a stationary joint policy; ``robust``: each agent's worst case.

    With reward-only uncertainty sets chosen per state (rectangular), nature's
    worst case for agent i at state s does not depend on the future, so the
    robust value solves the linear system with reward
    ``min_{R in reward_sets[s][i]} E_policy[R]``.
    """
    if len(policy) != game.n_states:
        raise ValueError(f"policy has {len(policy)} states, game has {game.n_states}")
    if not robust:
        return _evaluate(game, list(policy), np.stack(game.rewards))
    sets = game.reward_sets
    if sets is None:
        raise ValueError("robust policy values need a MarkovGame with reward_sets")
    n = game.n_states
    joint = np.stack([joint_distribution(p) for p in policy])  # (S, *A)
    p_pi = np.einsum("sat,sa->st", game.transitions.reshape(n, -1, n), joint.reshape(n, -1))
    r_pi = np.array(
        [[sets[s][i].worst_value(joint[s]) for s in range(n)] for i in range(game.n_agents)]
    )
    return np.linalg.solve(np.eye(n) - game.gamma * p_pi, r_pi.T).T


def markov_perfect_gap(game: MarkovGame, policy: Sequence[Profile], robust: bool) -> float:
    """Largest stage (robust) Nash gap of ``policy`` against its own exact values.

    Zero (up to rounding) exactly when the stationary policy is a (robust)
    Markov perfect equilibrium: no agent gains at any state by deviating
    once, given everyone's exact (worst-case) continuation under the policy.
    Computed from the model alone, independently of any solver's result.
    """
    values = policy_values(game, policy, robust)
    stages = StageGames(game, robust, "first", 0.0, 0.0)
    cont = game.gamma * game.expected_next(values)
    live = (int(s) for s in np.flatnonzero(~game.terminal))
    return max(stages.gap(s, cont[:, s], policy[s]) for s in live)


def _value_iteration(
    game: MarkovGame,
    stages: StageGames,
    tol: float,
    max_iter: int,
    policy_evaluation: bool,
    require_convergence: bool,
) -> GameSolution:
    if max_iter < 1:
        raise ValueError(f"max_iter must be at least 1, got {max_iter}")
    n_agents, n = game.n_agents, game.n_states
    values = np.zeros((n_agents, n))
    residuals: list[float] = []
    kept_log: list[float] = []
    policy: list[Profile] = []
    nature = np.zeros((n_agents, n, *game.n_actions))
    backed = values
    cont = values
    stalled = False
    for _ in range(max_iter):
        cont = game.gamma * game.expected_next(values)
        backed = np.zeros_like(values)
        policy = []
        kept = 0
        for s in range(n):
            sol = stages.select(s, cont[:, s])
            policy.append(sol.profile)
            backed[:, s] = sol.values
            nature[:, s] = sol.nature
            kept += sol.kept
        residuals.append(float(np.max(np.abs(backed - values))))
        kept_log.append(float(kept))
        if residuals[-1] <= tol:
            break
        # Evaluate the selected policy exactly (fast convergence); fall back to a plain
        # backup if evaluation stops reducing the residual.
        if len(residuals) > 3 and residuals[-1] >= residuals[-4]:
            # No progress over three sweeps: a selection cycle. From now on profiles are
            # kept while they are equilibria (no refresh), and backups are plain.
            stalled = True
            stages.refresh_tol = float("inf")
        values = _evaluate(game, policy, nature) if policy_evaluation and not stalled else backed
    converged = residuals[-1] <= tol
    if require_convergence and not converged:
        raise RuntimeError(
            f"value iteration did not converge in {max_iter} sweeps "
            f"(Bellman residual {residuals[-1]:.3g} > tol {tol:.3g})"
        )
    q = nature + cont
    robust_nature = nature if stages.robust else None
    return GameSolution(
        q=q,
        values=backed,
        policy=tuple(policy),
        nature=robust_nature,
        curve={"residual": np.array(residuals), "kept": np.array(kept_log)},
        iterations=len(residuals),
        converged=converged,
        gap=stage_gap(game, q, robust_nature, tuple(policy)),
    )


def nash_value_iteration(
    game: MarkovGame,
    tol: float = 1e-9,
    max_iter: int = 1_000,
    selection: str = "welfare",
    tie_tol: float = 1e-6,
    policy_evaluation: bool = True,
    sticky_tol: float = 1e-8,
    refresh_tol: float = 1e-3,
    require_convergence: bool = False,
    robust: bool = False,
) -> GameSolution:
    """Nash value iteration on a known model (see the module docstring); ``robust``:
    with reward-uncertainty sets (:func:`robust_value_iteration`)."""
    stages = StageGames(game, robust, selection, tie_tol, sticky_tol, refresh_tol)
    return _value_iteration(game, stages, tol, max_iter, policy_evaluation, require_convergence)


class ValueIterationOptions(TypedDict, total=False):
    """The options of :func:`nash_value_iteration` (its defaults hold where one is left
    out, but for :func:`robust_value_iteration`'s ``sticky_tol``)."""

    tol: float
    max_iter: int
    selection: str
    tie_tol: float
    policy_evaluation: bool
    sticky_tol: float
    refresh_tol: float
    require_convergence: bool


def robust_value_iteration(
    game: MarkovGame, **options: Unpack[ValueIterationOptions]
) -> GameSolution:
    """Robust value iteration on a known model with reward-uncertainty sets (two agents);
    ``sticky_tol`` defaults to 1e-9."""
    options.setdefault("sticky_tol", 1e-9)
    return nash_value_iteration(game, robust=True, **options)
