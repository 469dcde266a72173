"""Robust value iteration: sticky selection converges on the racing grid; results are consistent."""

from __future__ import annotations

import numpy as np
import pytest

from robust_marl.games import (
    MarkovGame,
    MatrixGame,
    RobustMatrixGame,
    racing_grid_game,
    robust_value_iteration,
    robust_values,
    with_hull_rewards,
)
from robust_marl.games.payoff_sets import shift_set
from robust_marl.games.stage_games import StageGames


def _racing_arenas() -> MarkovGame:
    """The racing grid with a second arena: collisions cost 3 times more, the prize is 8."""
    game = racing_grid_game(length=5)
    r = np.stack(game.rewards)
    alt = np.where(r < 0, 3.0 * r, 0.8 * r)
    return with_hull_rewards(game, [[r[i], alt[i]] for i in range(2)])


def _check_consistent(game: MarkovGame, sol: object) -> None:
    """Policy, values and q of a result describe the same stage games (recomputed here)."""
    assert game.reward_sets is not None
    for s in np.flatnonzero(~game.terminal):
        cont = sol.q[:, s] - sol.nature[:, s]  # type: ignore[attr-defined]
        nominal = MatrixGame([r[s] + c for r, c in zip(game.rewards, cont, strict=True)])
        shifted = [shift_set(u, c) for u, c in zip(game.reward_sets[s], cont, strict=True)]
        stage = RobustMatrixGame(nominal, shifted, require_nominal=False)
        vals = robust_values(stage, sol.policy[s])  # type: ignore[attr-defined]
        np.testing.assert_allclose(vals, sol.values[:, s], atol=1e-9)  # type: ignore[attr-defined]


def test_robust_value_iteration_converges_on_the_racing_grid() -> None:
    """Welfare selection afresh in every sweep two-cycles here (residual 0.515 for ever, at
    states where a failed sprint or a collision loops back); the sticky rule converges."""
    game = _racing_arenas()
    sol = robust_value_iteration(game, tie_tol=1e-3, max_iter=40)
    assert sol.converged
    assert sol.curve["residual"][-1] <= 1e-9
    assert sol.gap <= 1e-7
    assert sol.curve["kept"][-1] == game.n_states
    _check_consistent(game, sol)
    s0 = game.start_state
    assert sol.values[0, s0] == pytest.approx(sol.values[1, s0])  # the grid is symmetric
    assert 0.0 < sol.values[0, s0] < 4.0  # at most the worst-case prize 8 split in two


def test_unconverged_value_iteration_is_consistent_or_raises() -> None:
    game = _racing_arenas()
    sol = robust_value_iteration(game, tie_tol=1e-3, max_iter=2)
    assert not sol.converged and sol.iterations == 2
    assert sol.gap <= 1e-7  # the policy is an equilibrium of the stage games of q
    _check_consistent(game, sol)
    with pytest.raises(RuntimeError, match="did not converge in 2 sweeps"):
        robust_value_iteration(game, tie_tol=1e-3, max_iter=2, require_convergence=True)


def test_sticky_rule_keeps_an_equilibrium_until_it_stops_being_one() -> None:
    """Coordination at one state: once (0, 0) is chosen it is kept while it is an equilibrium,
    though welfare now prefers (1, 1); it is dropped when it stops being an equilibrium."""
    p = np.zeros((1, 2, 2, 1))
    p[..., 0] = 1.0
    rewards = np.array([[[1.0, 0.0], [0.0, 2.0]]])
    game = MarkovGame(p, [rewards, rewards], 0.5)
    stages = StageGames(game, robust=False, selection="welfare", tie_tol=1e-9, sticky_tol=1e-9)
    boost = np.zeros((2, 2, 2))
    boost[:, 0, 0] = 2.0  # (0, 0) pays 3 each, (1, 1) pays 2: welfare picks (0, 0)
    first = stages.select(0, boost)
    assert not first.kept
    np.testing.assert_allclose(first.profile[0], [1.0, 0.0])
    kept = stages.select(0, np.zeros((2, 2, 2)))  # (0, 0) pays 1 < 2, still an equilibrium
    assert kept.kept
    np.testing.assert_allclose(kept.profile[1], [1.0, 0.0])
    np.testing.assert_allclose(kept.values, [1.0, 1.0])
    lure = np.zeros((2, 2, 2))
    lure[:, 1, 0] = lure[:, 0, 1] = 1.5  # from (0, 0), deviating now pays 1.5 > 1
    moved = stages.select(0, lure)
    assert not moved.kept
    np.testing.assert_allclose(moved.profile[0], [0.0, 1.0])
    # The same rule with a refresh tolerance re-selects on a large move even while still Nash.
    fresh = StageGames(game, False, "welfare", 1e-9, 1e-9, refresh_tol=0.1)
    fresh.select(0, boost)
    assert not fresh.select(0, np.zeros((2, 2, 2))).kept
    with pytest.raises(ValueError, match="selection"):
        StageGames(game, robust=False, selection="fancy", tie_tol=0.0, sticky_tol=0.0)
