"""Phased (synchronous) Nash-Q and robust Nash-Q from a generative model of the game.

The learner of :mod:`robust_marl.games.nash_q` follows trajectories and
updates one (state, joint action) at a time against targets that move with
every update. This one is the phased Q-learning of Kearns & Singh (1999,
"Finite-sample convergence rates for Q-learning and indirect algorithms")
carried over to Nash-Q: a generative model is asked for next states of
*every* non-terminal (state, joint action), ``samples_per_phase`` of them
per phase, and within a phase the targets are frozen at the stage
equilibria of the previous phase's tables:

    C_i(s, a) <- mean over the phase's samples s' of  gamma * NashV_i(s')

where ``NashV_i(s')`` is agent i's (worst-case) value at the stage
equilibrium selected at ``s'`` from the previous phase's tables. Within a
phase this is the Robbins-Monro update with step ``1/n`` for the n-th
sample of that (state, joint action) (the sample mean); across phases it is
the stochastic counterpart of one plain sweep of value iteration, with the
same stage games: nominal ``R_i(s, a) + C_i(s, a)``, robust the reward sets
shifted by ``C_i(s)``, and nature's worst case re-evaluated at the current
tables (as in :func:`~robust_marl.games.nash_q.robust_nash_q`). Rewards
are the game's (expected) reward tables; only transitions are sampled.

**Equilibrium selection** is the sticky rule of value iteration, seeded the
same way: the first phase's stage games are the rewards alone (tables start
at 0, as value iteration's values do), each state keeps its profile while it
is still an equilibrium, and there is no refresh (``refresh_tol`` infinite).
Estimates are only approximately tied where the exact game is tied, so pure
profiles count as equilibria within ``pure_tol`` of the stage game's payoff
scale and welfare ties within ``tie_tol``
(:mod:`robust_marl.games.stage_games`); both must exceed the estimation
error and stay below the game's own margins, or the learner may reach
another of the game's equilibria than value iteration. Where the game has
several Markov perfect equilibria (the racing grid does), the learner is
compared with :func:`~robust_marl.games.value_iteration.robust_value_iteration`
run with the same rule (``refresh_tol=inf``, the same ``tie_tol``).

Sampling: the ``samples_per_phase`` next states of one (state, joint
action) enter the phase's update only through how often each next state
occurs, so they are drawn as one multinomial count vector, which has exactly
the distribution of the counts of that many independent draws from
``P(. | s, a)``; every sample is counted in ``iterations`` and ``visits``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TypedDict, Unpack

import numpy as np

from robust_marl.games.markov_game import MarkovGame
from robust_marl.games.matrix_game import FloatArray, Profile
from robust_marl.games.stage_games import StageGames
from robust_marl.games.value_iteration import GameSolution, stage_gap

__all__ = ["phased_nash_q", "phased_robust_nash_q"]


def _phase_sizes(phases: int, samples_per_phase: int | Sequence[int]) -> list[int]:
    if isinstance(samples_per_phase, int | np.integer):
        if phases < 1:
            raise ValueError(f"phases must be positive, got {phases}")
        sizes = [int(samples_per_phase)] * phases
    else:
        sizes = [int(k) for k in samples_per_phase]
        if len(sizes) != phases:
            raise ValueError(f"samples_per_phase has {len(sizes)} entries for {phases} phases")
    if not sizes or min(sizes) < 1:
        raise ValueError(f"every phase needs at least one sample per pair, got {sizes}")
    return sizes


def _learn(
    game: MarkovGame,
    stages: StageGames,
    phases: int,
    samples_per_phase: int | Sequence[int],
    rng: np.random.Generator,
    reference: FloatArray | None,
) -> GameSolution:
    if not isinstance(rng, np.random.Generator):
        raise ValueError("rng must be a numpy.random.Generator")
    sizes = _phase_sizes(phases, samples_per_phase)
    n_agents, n = game.n_agents, game.n_states
    if reference is not None and reference.shape != (n_agents, n):
        raise ValueError(f"reference values have shape {reference.shape}, expected {(n_agents, n)}")
    live = np.flatnonzero(~game.terminal)
    cont = np.zeros((n_agents, n, *game.n_actions))  # learned C_i(s, a) = gamma E[V_i(s')]
    rows = game.transitions[live].reshape(-1, n)  # P(. | s, a) of the non-terminal pairs
    visits = np.zeros((n, *game.n_actions))

    def sweep() -> tuple[FloatArray, list[Profile | None]]:
        values = np.zeros((n_agents, n))
        policy: list[Profile | None] = [None] * n
        for s in (int(k) for k in live):
            sol = stages.select(s, cont[:, s], need_nature=False)
            values[:, s], policy[s] = sol.values, sol.profile
        return values, policy

    samples_log: list[float] = []
    change_log: list[float] = []
    error_log: list[float] = []
    values, _ = sweep()
    total = 0
    for size in sizes:
        counts = np.stack([rng.multinomial(size, p) for p in rows]) / size  # empirical P
        new = game.gamma * np.einsum("kt,it->ik", counts, values)
        cont[:, live] = new.reshape(n_agents, len(live), *game.n_actions)
        visits[live] += size
        total += size * rows.shape[0]
        old = values
        values, _ = sweep()
        samples_log.append(float(total))
        change_log.append(float(np.max(np.abs(values - old))))
        if reference is not None:
            error_log.append(float(np.max(np.abs(values - reference))))
    values, last = sweep()
    zero = np.zeros((n_agents, *game.n_actions))
    policy: list[Profile] = []
    nature = np.zeros_like(cont)
    for s in range(n):
        prof = last[s]
        if prof is None:  # terminal: any profile, value 0
            prof = stages.solve(s, zero, need_nature=False).profile
        elif stages.robust:
            nature[:, s] = stages.evaluate(s, cont[:, s], prof, need_nature=True).nature
        policy.append(prof)
    if stages.robust:
        q, nature_out = nature + cont, nature
    else:
        q, nature_out = stages.rewards + cont, None
    curve = {"samples": np.array(samples_log), "value_change": np.array(change_log)}
    if reference is not None:
        curve["error"] = np.array(error_log)
    return GameSolution(
        q,
        values,
        tuple(policy),
        nature_out,
        curve,
        total,
        visits,
        gap=stage_gap(game, q, nature_out, tuple(policy)),
    )


def phased_nash_q(
    game: MarkovGame,
    phases: int,
    samples_per_phase: int | Sequence[int],
    rng: np.random.Generator,
    selection: str = "welfare",
    tie_tol: float = 0.02,
    pure_tol: float = 5e-3,
    sticky_tol: float = 1e-9,
    reference: FloatArray | None = None,
    robust: bool = False,
) -> GameSolution:
    """Phased Nash-Q from a generative model (see the module docstring).

    Args:
        game: the Markov game.
        phases: number of phases (sweeps over every non-terminal state and joint action).
        samples_per_phase: next-state samples per (state, joint action) in each
            phase: one number for all phases, or one per phase.
        rng: the only source of randomness.
        selection, tie_tol, pure_tol, sticky_tol: the stage-game selection rule
            (:class:`~robust_marl.games.stage_games.StageGames`); no refresh.
        reference: ``(N, S)`` values to log the largest difference to after each phase.
        robust: with nature's worst-case reward (:func:`phased_robust_nash_q`).

    Returns:
        A :class:`~robust_marl.games.value_iteration.GameSolution`; ``curve``
        holds ``samples`` (cumulative), ``value_change`` and, with a
        reference, ``error`` per phase; ``iterations`` is the number of samples.
    """
    stages = StageGames(game, robust, selection, tie_tol, sticky_tol, float("inf"), pure_tol)
    return _learn(game, stages, phases, samples_per_phase, rng, reference)


class PhasedNashQOptions(TypedDict, total=False):
    """The options of :func:`phased_nash_q` (its defaults hold where one is left out)."""

    selection: str
    tie_tol: float
    pure_tol: float
    sticky_tol: float
    reference: FloatArray | None


def phased_robust_nash_q(
    game: MarkovGame,
    phases: int,
    samples_per_phase: int | Sequence[int],
    rng: np.random.Generator,
    **options: Unpack[PhasedNashQOptions],
) -> GameSolution:
    """Phased robust Nash-Q from a generative model (arguments as :func:`phased_nash_q`)."""
    return phased_nash_q(game, phases, samples_per_phase, rng, robust=True, **options)
