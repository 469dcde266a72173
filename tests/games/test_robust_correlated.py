"""Robust correlated equilibria: obedience holds at every point of the sets, the LP is optimal."""

from __future__ import annotations

from itertools import product

import numpy as np
import pytest
from scipy.optimize import linprog

from robust_marl.games import (
    BallSet,
    BoxSet,
    HullSet,
    MatrixGame,
    RobustMatrixGame,
    robust_ce_gap,
    solve_nash,
    solve_robust_correlated,
)


def _obedience_slacks(mu: np.ndarray, payoff: np.ndarray, player: int) -> list[float]:
    """``sum_{a_-i} mu(a, a_-i) (R(a, a_-i) - R(b, a_-i))`` for every a != b, by explicit loops."""
    out = []
    n = mu.shape[player]
    for a, b in product(range(n), repeat=2):
        if a == b:
            continue
        total = 0.0
        for idx in np.ndindex(mu.shape):
            if idx[player] != a:
                continue
            dev = list(idx)
            dev[player] = b
            total += mu[idx] * (payoff[idx] - payoff[tuple(dev)])
        out.append(total)
    return out


def _games(set_shape: str, count: int, seed: int, n_players: int) -> list[RobustMatrixGame]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        shape = tuple(int(v) for v in rng.integers(2, 4, size=n_players))
        pay = [rng.normal(size=shape) for _ in range(n_players)]
        if set_shape == "hull":
            sets = [
                HullSet(np.concatenate([p[None], p + 0.15 * rng.normal(size=(2, *shape))]))
                for p in pay
            ]
        else:
            sets = [BoxSet.around(p, rng.uniform(0.0, 0.1, size=shape)) for p in pay]
        out.append(RobustMatrixGame(MatrixGame(pay), sets))
    return out


@pytest.mark.parametrize(
    ("set_shape", "n_players"), [("hull", 2), ("hull", 3), ("box", 2), ("box", 3)]
)
def test_obedience_holds_at_every_point_of_the_sets(set_shape: str, n_players: int) -> None:
    rng = np.random.default_rng(5)
    feasible = 0
    for game in _games(set_shape, 6, seed=10 * n_players + len(set_shape), n_players=n_players):
        res = solve_robust_correlated(game)
        assert res.gap == pytest.approx(robust_ce_gap(game, res.distribution))
        if not res.feasible:
            assert res.gap > 1e-9  # no robust CE: the least violation is reported, not hidden
            continue
        feasible += 1
        mu = res.distribution
        assert mu.min() >= 0.0 and mu.sum() == pytest.approx(1.0)
        assert res.gap <= 1e-9
        for i, s in enumerate(game.sets):
            if isinstance(s, HullSet):
                # Vertices, then random points of the hull (implied by linearity; checked anyway).
                weights = [*np.eye(len(s.vertices)), *rng.dirichlet(np.ones(len(s.vertices)), 5)]
                points = [np.tensordot(w, s.vertices, axes=1) for w in weights]
                worst = float(np.min(np.tensordot(s.vertices, mu, axes=n_players)))
            else:
                assert isinstance(s, BoxSet)
                points = [rng.uniform(s.lower, s.upper) for _ in range(5)]
                worst = float(np.sum(s.lower * mu))
                # The least slack over the box, for each constraint, by its own LP over R.
                n = game.shape[i]
                for a, b in product(range(n), repeat=2):
                    if a != b:
                        coef = np.zeros_like(mu)
                        sl_a = [slice(None)] * n_players
                        sl_b = [slice(None)] * n_players
                        sl_a[i], sl_b[i] = a, b
                        coef[tuple(sl_a)] += mu[tuple(sl_a)]
                        coef[tuple(sl_b)] -= mu[tuple(sl_a)]
                        box = list(zip(s.lower.ravel(), s.upper.ravel(), strict=True))
                        least = linprog(coef.ravel(), bounds=box, method="highs").fun
                        assert least >= -1e-9
            for r in points:
                assert min(_obedience_slacks(mu, r, i)) >= -1e-9
            assert res.values[i] == pytest.approx(worst, abs=1e-9)
    assert feasible >= 3, "most of these lightly perturbed games have a robust CE"


def test_singleton_sets_give_the_welfare_best_correlated_equilibrium() -> None:
    rng = np.random.default_rng(7)
    for _ in range(10):
        a, b = rng.normal(size=(3, 3)), rng.normal(size=(3, 3))
        game = RobustMatrixGame.hull(MatrixGame([a, b]), [a[None], b[None]])
        res = solve_robust_correlated(game)
        assert res.feasible and res.gap <= 1e-9
        # Every Nash equilibrium is a correlated equilibrium, so the optimum welfare is at least theirs.
        for e in solve_nash(game.nominal).equilibria:
            assert res.values.sum() >= e.values.sum() - 1e-9


def test_conflicting_sets_have_no_robust_ce() -> None:
    """Row's set holds a game where row 0 strictly dominates and one where row 1 does."""
    a0 = np.array([[2.0, 2.0], [0.0, 0.0]])
    a1 = np.array([[0.0, 0.0], [2.0, 2.0]])
    nominal = MatrixGame([0.5 * (a0 + a1), np.zeros((2, 2))])
    game = RobustMatrixGame(nominal, [HullSet([a0, a1]), HullSet([np.zeros((2, 2))])])
    res = solve_robust_correlated(game)
    assert not res.feasible
    # Whatever is recommended, disobeying gains 2 * P(recommendation) in one of the games;
    # the least largest violation recommends each row half the time: a gain of 1.
    assert res.gap == pytest.approx(1.0, abs=1e-9)
    np.testing.assert_allclose(res.distribution.sum(axis=1), [0.5, 0.5], atol=1e-9)


def test_robust_ce_bad_input() -> None:
    nominal = MatrixGame([np.eye(2), np.eye(2)])
    with pytest.raises(ValueError, match="ball"):
        solve_robust_correlated(RobustMatrixGame.ball(nominal, 0.1))
    with pytest.raises(ValueError, match="objective"):
        solve_robust_correlated(RobustMatrixGame.box(nominal, 0.1), objective="fair")
    with pytest.raises(ValueError, match="probability"):
        robust_ce_gap(RobustMatrixGame.box(nominal, 0.1), np.full((2, 2), 0.5))
    # The gap itself handles balls, by their closed form.
    # Row's payoffs are 0 give or take a ball of radius 0.1: disobeying the even diagonal can
    # gain 0.1 * ||D|| with D the gain's coefficients (+-0.5 on two cells).
    zero = MatrixGame([np.zeros((2, 2)), np.eye(2)])
    ball = RobustMatrixGame(zero, [BallSet(np.zeros((2, 2)), 0.1), BallSet(np.eye(2), 0.0)])
    assert robust_ce_gap(ball, np.diag([0.5, 0.5])) == pytest.approx(0.1 * np.sqrt(0.5))
