"""Ball-set robust games: every random game solved, certified by a gap computed here.

The check is independent of the library's best response. For a Frobenius
ball ``||R - C||_F <= r`` the worst case of a mixed pair ``(x, y)`` is
``x^T C y - r ||x y^T||_F = x^T C y - r ||x|| ||y||``. A player's best
worst-case value against the other's strategy is
``max_x c^T x - lam ||x||`` over the simplex (``c`` its deviation payoffs,
``lam = r * ||other||``); by the minimax theorem that equals
``min_{||u|| <= lam} max_a (c - u)_a``, i.e. the least ``t`` with
``||(c - t)_+|| <= lam``, a monotone scalar equation solved here by bisection.
"""

from __future__ import annotations

import numpy as np
import pytest

from robust_marl.games import (
    BallSet,
    MarkovGame,
    MatrixGame,
    RobustMatrixGame,
    robust_value_iteration,
    solve_robust_nash,
)
from robust_marl.games.robust_game import rescaled
from robust_marl.games.robust_n_player import solve_robust_nash_n_player
from robust_marl.games.value_iteration import markov_perfect_gap

ISSUE_C0 = np.array([[-2.4489, -1.8097], [-3.5293, -2.0273]])
ISSUE_C1 = np.array([[3.0785, 3.6237], [1.8420, 2.4092]])


def _best_value(c: np.ndarray, lam: float) -> float:
    """Least ``t`` with ``||(c - t)_+||_2 <= lam``: the best worst-case value (bisection)."""
    hi = float(c.max())
    lo = hi - lam - 1.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if np.linalg.norm(np.clip(c - mid, 0.0, None)) <= lam:
            hi = mid
        else:
            lo = mid
        if hi - lo <= 1e-15 * max(1.0, abs(hi)):
            break
    return hi


def _ball_gap(centers: list[np.ndarray], radii: list[float], x: np.ndarray, y: np.ndarray) -> float:
    """Robust Nash gap of ``(x, y)`` in a two-player ball game, from the closed forms above."""
    gap = 0.0
    for i, (c, r) in enumerate(zip(centers, radii, strict=True)):
        own, other = (x, y) if i == 0 else (y, x)
        mat = c if i == 0 else c.T
        dev = mat @ other
        lam = r * float(np.linalg.norm(other))
        worst = float(own @ dev) - lam * float(np.linalg.norm(own))
        gap = max(gap, _best_value(dev, lam) - worst)
    return gap


def _ball_games(count: int, seed: int) -> list[tuple[list[np.ndarray], list[float]]]:
    """Random games of 2 to 6 actions a side; radii log-uniform from 0.01 to 3 (payoffs ~ N(0, 1))."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        m, n = (int(v) for v in rng.integers(2, 7, size=2))
        centers = [rng.normal(size=(m, n)), rng.normal(size=(m, n))]
        radii = [float(np.exp(rng.uniform(np.log(0.01), np.log(3.0)))) for _ in range(2)]
        out.append((centers, radii))
    return out


def _robust(centers: list[np.ndarray], radii: list[float]) -> RobustMatrixGame:
    sets = [BallSet(c, r) for c, r in zip(centers, radii, strict=True)]
    return RobustMatrixGame(MatrixGame(centers), sets)


def _check_profile(prof: tuple[np.ndarray, ...], shape: tuple[int, ...]) -> None:
    for p, n in zip(prof, shape, strict=True):
        assert p.shape == (n,)
        assert np.all(p >= 0.0)
        assert abs(p.sum() - 1.0) <= 1e-12


@pytest.mark.parametrize("seed", [10, 11, 12, 13])
def test_every_random_ball_game_is_solved_and_certified_independently(seed: int) -> None:
    worst = 0.0
    for centers, radii in _ball_games(60, seed):
        res = solve_robust_nash(_robust(centers, radii))
        assert res.converged, (seed, radii, res.method, res.gap)
        _check_profile(res.strategies, centers[0].shape)
        scale = max(float(np.abs(c).max()) + r for c, r in zip(centers, radii, strict=True))
        gap = _ball_gap(centers, radii, *res.strategies)
        worst = max(worst, gap / scale)
    assert worst <= 1e-8


def test_the_reported_two_by_two_ball_game_is_solved() -> None:
    res = solve_robust_nash(_robust([ISSUE_C0, ISSUE_C1], [0.5, 0.8]))
    assert res.converged
    x, y = res.strategies
    assert _ball_gap([ISSUE_C0, ISSUE_C1], [0.5, 0.8], x, y) <= 1e-10
    np.testing.assert_allclose(x, [1.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(y, [0.225, 0.775], atol=2e-3)


def test_n_player_solver_solves_the_two_player_ball_games() -> None:
    games = [([ISSUE_C0, ISSUE_C1], [0.5, 0.8]), *_ball_games(25, 20)]
    for centers, radii in games:
        res = solve_robust_nash_n_player(_robust(centers, radii))
        assert res.converged, (radii, res.method, res.gap)
        scale = max(float(np.abs(c).max()) + r for c, r in zip(centers, radii, strict=True))
        assert _ball_gap(centers, radii, *res.strategies) <= 1e-8 * scale


def _random_ball_markov_game(rng: np.random.Generator) -> MarkovGame:
    """2-4 states, 2-3 actions per agent, random transitions, ball reward sets."""
    n_states = int(rng.integers(2, 5))
    shape = tuple(int(v) for v in rng.integers(2, 4, size=2))
    p = rng.dirichlet(np.ones(n_states), size=(n_states, *shape))
    rewards = [rng.normal(size=(n_states, *shape)) for _ in range(2)]
    sets = [
        [BallSet(r[s], float(np.exp(rng.uniform(np.log(0.05), np.log(1.5))))) for r in rewards]
        for s in range(n_states)
    ]
    return MarkovGame(p, rewards, float(rng.uniform(0.5, 0.9)), reward_sets=sets)


@pytest.mark.slow
def test_robust_value_iteration_on_random_ball_markov_games() -> None:
    # 40 random games over two seeds. Every stage game must be solved (an unsolved one
    # raises) and every converged solution certified. Sweeps of general-sum robust value
    # iteration need not converge: one game of seed 7 cycles between two sets of pure
    # stage equilibria under both selection rules (docs/results/games_ball_sets.md), so
    # that one non-converged game is allowed and counted, not hidden.
    cycling = 0
    for seed in (7, 8):
        rng = np.random.default_rng(seed)
        for _ in range(20):
            game = _random_ball_markov_game(rng)
            sol = robust_value_iteration(game, selection="first")
            if not sol.converged:
                cycling += 1
                continue
            scale = max(1.0, float(np.abs(sol.values).max()))
            assert markov_perfect_gap(game, sol.policy, robust=True) <= 1e-8 * scale
    assert cycling <= 1


def _scaled_games() -> list[RobustMatrixGame]:
    """A hull, a box and a ball game with mixed robust equilibria, payoffs of order one."""
    rng = np.random.default_rng(3)
    out = []
    for set_shape in ("hull", "box", "ball"):
        for _ in range(3):
            a, b = rng.normal(size=(3, 4)), rng.normal(size=(3, 4))
            nominal = MatrixGame([a, b])
            if set_shape == "hull":
                verts = [
                    np.concatenate([p[None], p + 0.5 * rng.normal(size=(2, 3, 4))]) for p in (a, b)
                ]
                out.append(RobustMatrixGame.hull(nominal, verts))
            elif set_shape == "box":
                out.append(
                    RobustMatrixGame.box(
                        nominal, [rng.uniform(0, 0.5, size=(3, 4)) for _ in range(2)]
                    )
                )
            else:
                out.append(RobustMatrixGame.ball(nominal, [0.4, 0.7]))
    return out


def test_scaled_games_get_the_same_strategies_and_relative_gaps() -> None:
    from robust_marl.games import robust_nash_gap

    for game in _scaled_games():
        results = {}
        for k in (1e-6, 1.0, 1e6):
            scaled = rescaled(game, k)
            res = solve_robust_nash(scaled)
            biggest = max(float(np.abs(p).max()) for p in scaled.nominal.payoffs)
            assert res.converged
            assert robust_nash_gap(scaled, res.strategies) <= 1e-8 * biggest
            assert abs(res.gap - robust_nash_gap(scaled, res.strategies)) <= 1e-9 * biggest
            results[k] = res
        for k in (1e-6, 1e6):
            assert results[k].method == results[1.0].method
            for p, q in zip(results[k].strategies, results[1.0].strategies, strict=True):
                np.testing.assert_allclose(p, q, atol=1e-9)
            np.testing.assert_allclose(results[k].values, k * results[1.0].values, rtol=1e-9)


def test_radius_as_zero_dimensional_array_is_refused_in_one_line() -> None:
    nominal = MatrixGame([np.zeros((2, 2)), np.zeros((2, 2))])
    for make in (RobustMatrixGame.box, RobustMatrixGame.ball):
        with pytest.raises(ValueError, match="0-d array") as info:
            make(nominal, np.array(0.1))
        assert "\n" not in str(info.value)
        with pytest.raises(ValueError, match="3 radii for 2 players"):
            make(nominal, [0.1, 0.2, 0.3])
    assert RobustMatrixGame.box(nominal, np.float64(0.1)).sets[0].upper[0, 0] == pytest.approx(0.1)
