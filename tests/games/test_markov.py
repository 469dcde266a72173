"""Markov games: grid games, value iteration oracles, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from robust_marl.games import (
    BallSet,
    BoxSet,
    HullSet,
    MarkovGame,
    grid_game_1,
    grid_game_2,
    grid_state_index,
    nash_value_iteration,
    racing_grid_game,
    robust_value_iteration,
    with_box_rewards,
    with_hull_rewards,
)

GAMMA = 0.99


def _follow(
    game: MarkovGame, sol_policy: tuple, max_steps: int = 10
) -> list[tuple[int, float, float]]:
    """Every branch of the (possibly mixed) policy from the start: (steps, return0, return1)."""
    out = []
    frontier = [(game.start_state, 0, 0.0, 0.0, False)]
    while frontier:
        s, t, g0, g1, collided = frontier.pop()
        if game.terminal[s]:
            out.append((t, g0, g1))
            continue
        assert t < max_steps, "policy does not reach the goals"
        x, y = sol_policy[s]
        for a0 in np.flatnonzero(x > 1e-9):
            for a1 in np.flatnonzero(y > 1e-9):
                r = [float(game.rewards[i][s, a0, a1]) for i in range(2)]
                assert min(r) > -0.5, f"collision at {game.state_names[s]}"
                for s2 in np.flatnonzero(game.transitions[s, a0, a1] > 0):
                    frontier.append(
                        (int(s2), t + 1, g0 + GAMMA**t * r[0], g1 + GAMMA**t * r[1], collided)
                    )
    return out


def test_grid_game_1_structure() -> None:
    g = grid_game_1()
    assert g.n_actions == (4, 4) and g.gamma == GAMMA
    assert g.start_state == grid_state_index(g, 0, 2)
    s = g.start_state
    # Both moving towards the centre of the bottom row collide: -1 each, nobody moves.
    assert g.rewards[0][s, 3, 2] == -1.0 and g.rewards[1][s, 3, 2] == -1.0
    assert g.transitions[s, 3, 2, s] == 1.0
    # Moving up from the start is deterministic in grid game 1, stochastic in grid game 2.
    assert g.transitions[s, 0, 0].max() == 1.0
    g2 = grid_game_2()
    assert sorted(
        np.round(g2.transitions[g2.start_state, 0, 0][g2.transitions[g2.start_state, 0, 0] > 0], 6)
    ) == [
        0.25,
        0.25,
        0.25,
        0.25,
    ]


def test_nash_value_iteration_grid_game_1_shortest_paths() -> None:
    g = grid_game_1()
    sol = nash_value_iteration(g, tie_tol=0.1)
    s0 = g.start_state
    # Four moves each; the goal reward comes on the fourth transition.
    expected = 100.0 * GAMMA**3
    np.testing.assert_allclose(sol.values[:, s0], [expected, expected], atol=1e-9)
    branches = _follow(g, sol.policy)
    assert branches
    for steps, r0, r1 in branches:
        assert steps == 4
        assert r0 == pytest.approx(expected) and r1 == pytest.approx(expected)
    assert sol.curve["residual"][-1] <= 1e-9 and sol.converged


def test_uniform_box_without_terminal_states_shifts_values_only() -> None:
    """The design oracle: with the same box radius in every state of a game that never ends,
    equilibria are unchanged and every value drops by radius / (1 - gamma)."""
    g = grid_game_1()
    endless = MarkovGame(
        g.transitions, g.rewards, g.gamma, g.start_state, None, None, g.state_names
    )
    r = 0.5
    nominal = nash_value_iteration(endless, tie_tol=0.1)
    robust = robust_value_iteration(with_box_rewards(endless, r), tie_tol=0.1)
    np.testing.assert_allclose(robust.values, nominal.values - r / (1 - GAMMA), atol=1e-8)
    for p, q in zip(robust.policy, nominal.policy, strict=True):
        for s, t in zip(p, q, strict=True):
            np.testing.assert_allclose(s, t)


def test_box_rewards_leave_terminal_states_at_zero() -> None:
    """A finished game pays nothing in every arena: the terminal state's set is {0}, so nature
    charges the radius only on the four moves to the goals (it charged it forever before)."""
    g = grid_game_1()
    r = 0.5
    boxed = with_box_rewards(g, r)
    term = int(np.flatnonzero(g.terminal)[0])
    assert boxed.reward_sets is not None
    for u in boxed.reward_sets[term]:
        assert isinstance(u, BoxSet) and not np.any(u.lower) and not np.any(u.upper)
    robust = robust_value_iteration(boxed, tie_tol=0.1)
    np.testing.assert_allclose(robust.values[:, term], 0.0, atol=1e-12)
    charged = r * sum(GAMMA**t for t in range(4))
    expected = 100.0 * GAMMA**3 - charged
    np.testing.assert_allclose(robust.values[:, g.start_state], [expected, expected], atol=1e-8)


def test_terminal_reward_sets_must_be_zero() -> None:
    g = grid_game_1()
    term = int(np.flatnonzero(g.terminal)[0])
    zero = np.zeros(g.n_actions)
    sets = [[HullSet([zero]), HullSet([zero])] for _ in range(g.n_states)]
    MarkovGame(g.transitions, g.rewards, g.gamma, g.start_state, g.terminal, sets)
    for bad in (HullSet([zero, zero - 1.0]), BoxSet(zero - 1.0, zero), BallSet(zero, 0.1)):
        sets[term] = [bad, HullSet([zero])]
        with pytest.raises(ValueError, match=rf"reward_sets\[{term}\]\[0\].*terminal"):
            MarkovGame(g.transitions, g.rewards, g.gamma, g.start_state, g.terminal, sets)


def test_robust_value_iteration_hull_is_worst_case() -> None:
    g = grid_game_1()
    rewards = np.stack(g.rewards)
    alt = _alternative_rewards(rewards)
    robust = robust_value_iteration(
        with_hull_rewards(g, [[rewards[i], alt[i]] for i in range(2)]), tie_tol=0.1
    )
    plain = nash_value_iteration(g, tie_tol=0.1)
    assert np.all(robust.values <= plain.values + 1e-9)
    assert robust.values[0, g.start_state] < plain.values[0, g.start_state] - 1.0
    # Nature's choice is inside each state's set.
    for s in range(g.n_states):
        for i in range(2):
            assert HullSet([rewards[i][s], alt[i][s]]).contains(robust.nature[i, s], atol=1e-8)


def _alternative_rewards(rewards: np.ndarray) -> np.ndarray:
    """A second arena: goal reward 95 instead of 100, but no collision penalty."""
    goal = rewards >= 50
    collision = (rewards < 0) & ~goal
    return np.where(goal, rewards - 5.0, np.where(collision, 0.0, rewards))


def test_racing_grid_game() -> None:
    g = racing_grid_game(length=5)
    assert g.n_actions == (3, 3)
    sol = nash_value_iteration(g)
    s0 = g.start_state
    assert np.all(sol.values[:, s0] > 0)
    assert np.all(sol.values[:, s0] <= 10.0)
    assert g.terminal.sum() == 1


def test_markov_bad_input() -> None:
    p = np.zeros((2, 2, 2, 2))
    p[..., 0] = 1.0
    r = [np.zeros((2, 2, 2)), np.zeros((2, 2, 2))]
    MarkovGame(p, r, 0.9)
    with pytest.raises(ValueError, match="gamma"):
        MarkovGame(p, r, 1.0)
    with pytest.raises(ValueError, match="NaN"):
        MarkovGame(p, [np.full((2, 2, 2), np.nan), r[1]], 0.9)
    with pytest.raises(ValueError, match="shape"):
        MarkovGame(p, [np.zeros((2, 2, 3)), r[1]], 0.9)
    bad = p.copy()
    bad[0, 0, 0] = [0.5, 0.2]
    with pytest.raises(ValueError, match="distribution"):
        MarkovGame(bad, r, 0.9)
    with pytest.raises(ValueError, match="empty"):
        with_hull_rewards(MarkovGame(p, r, 0.9), [[], [r[1]]])
    with pytest.raises(ValueError, match="reward_sets"):
        robust_value_iteration(MarkovGame(p, r, 0.9))
