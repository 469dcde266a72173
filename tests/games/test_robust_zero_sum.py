"""Robust zero-sum Markov games: the max-min operator contracts, its fixed point is certified."""

from __future__ import annotations

from itertools import product

import numpy as np
import pytest

from robust_marl.games import (
    BallSet,
    MarkovGame,
    robust_max_min_operator,
    robust_zero_sum_value_iteration,
    with_box_rewards,
    with_hull_rewards,
)

GAMMA = 0.9


def _zero_sum_game(seed: int, n_states: int = 4, m: int = 3, n: int = 3) -> MarkovGame:
    rng = np.random.default_rng(seed)
    p = rng.dirichlet(np.ones(n_states), size=(n_states, m, n))
    r = rng.normal(size=(n_states, m, n))
    return MarkovGame(p, [r, -r], GAMMA)


def _hull_game(seed: int) -> MarkovGame:
    g = _zero_sum_game(seed)
    rng = np.random.default_rng(seed + 100)
    r = g.rewards[0]
    row = [r, r + 0.4 * rng.normal(size=r.shape), r - 0.2]
    col = [-r, -r + 0.3 * rng.normal(size=r.shape)]
    return with_hull_rewards(g, [row, col])


def _exhaustive_worst_case(game: MarkovGame, policy: np.ndarray) -> np.ndarray:
    """The row policy's worst-case value by brute force: every deterministic choice of
    (vertex, column) per state, each evaluated by a linear solve; the minimum per state."""
    sets = game.reward_sets
    assert sets is not None
    n_states, n_cols = game.n_states, game.n_actions[1]
    verts = [sets[s][0].vertices for s in range(n_states)]  # type: ignore[union-attr]
    choices = [list(product(range(v.shape[0]), range(n_cols))) for v in verts]
    best = np.full(n_states, np.inf)
    for pick in product(*choices):
        r = np.array([policy[s] @ verts[s][k][:, j] for s, (k, j) in enumerate(pick)])
        p = np.stack([policy[s] @ game.transitions[s, :, j] for s, (_, j) in enumerate(pick)])
        best = np.minimum(best, np.linalg.solve(np.eye(n_states) - game.gamma * p, r))
    return best


@pytest.mark.parametrize("set_shape", ["hull", "box"])
def test_robust_max_min_operator_is_a_gamma_contraction(set_shape: str) -> None:
    rng = np.random.default_rng(1)
    ratios = []
    for seed in range(4):
        game = (
            _hull_game(seed) if set_shape == "hull" else with_box_rewards(_zero_sum_game(seed), 0.3)
        )
        for agent in (0, 1):
            for _ in range(5):
                v, w = rng.normal(scale=3.0, size=(2, game.n_states))
                tv, _ = robust_max_min_operator(game, v, agent)
                tw, _ = robust_max_min_operator(game, w, agent)
                ratios.append(np.max(np.abs(tv - tw)) / np.max(np.abs(v - w)))
                # Shifting V by a constant shifts T V by gamma times it (the other half of Blackwell).
                tc, _ = robust_max_min_operator(game, v + 1.0, agent)
                np.testing.assert_allclose(tc, tv + GAMMA, atol=1e-9)
    assert max(ratios) <= GAMMA + 1e-9
    assert max(ratios) > 0.5 * GAMMA, (
        "the pairs should probe the contraction, not sit far inside it"
    )


def test_robust_zero_sum_fixed_point_is_certified() -> None:
    game = _hull_game(0)
    fast = robust_zero_sum_value_iteration(game)
    plain = robust_zero_sum_value_iteration(game, policy_evaluation=False, tol=1e-11)
    assert fast.converged and plain.converged
    assert fast.iterations < plain.iterations / 5
    np.testing.assert_allclose(fast.values, plain.values, atol=1e-8)
    assert fast.gap <= 1e-9
    # The fixed point of T: one more application changes nothing.
    again, _ = robust_max_min_operator(game, fast.values)
    np.testing.assert_allclose(again, fast.values, atol=1e-9)
    # The returned policy guarantees the value against every deterministic minimiser.
    np.testing.assert_allclose(_exhaustive_worst_case(game, fast.policy), fast.values, atol=1e-8)


def test_robust_zero_sum_oracles() -> None:
    game = _zero_sum_game(3)
    r = game.rewards[0]
    single = with_hull_rewards(game, [[r], [-r]])
    lower = robust_zero_sum_value_iteration(single, agent=0)
    upper = robust_zero_sum_value_iteration(single, agent=1)
    # Singleton sets: Shapley's value, the same from both sides.
    np.testing.assert_allclose(lower.values, -upper.values, atol=1e-9)
    # A box of radius rho on the row player's payoffs only lowers its value by rho / (1 - gamma).
    rho = 0.25
    boxed = with_box_rewards(game, rho)
    np.testing.assert_allclose(
        robust_zero_sum_value_iteration(boxed).values, lower.values - rho / (1 - GAMMA), atol=1e-8
    )
    # Uncertainty makes both agents more cautious: the two guarantees no longer meet.
    hull = _hull_game(3)
    gap = (
        robust_zero_sum_value_iteration(hull, 0).values
        + robust_zero_sum_value_iteration(hull, 1).values
    )
    assert np.all(gap < -1e-3)


def test_robust_zero_sum_bad_input() -> None:
    game = _zero_sum_game(0)
    with pytest.raises(ValueError, match="reward_sets"):
        robust_zero_sum_value_iteration(game)
    r = game.rewards[0]
    ball = MarkovGame(
        game.transitions,
        game.rewards,
        game.gamma,
        reward_sets=[[BallSet(r[s], 0.1), BallSet(-r[s], 0.1)] for s in range(game.n_states)],
    )
    with pytest.raises(ValueError, match="ball"):
        robust_zero_sum_value_iteration(ball)
    general = MarkovGame(game.transitions, [r, r], game.gamma)
    with pytest.raises(ValueError, match="sum to zero"):
        robust_zero_sum_value_iteration(with_box_rewards(general, 0.1))
    with pytest.raises(ValueError, match="values have shape"):
        robust_max_min_operator(with_box_rewards(game, 0.1), np.zeros(2))
