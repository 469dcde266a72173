"""Robust games: sets, robust best responses checked by independent LPs, robust Nash, oracles."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linprog

from robust_marl.games import (
    BallSet,
    BoxSet,
    HullSet,
    MatrixGame,
    RobustMatrixGame,
    nash_gap,
    nature_choice,
    robust_best_response,
    robust_nash_gap,
    robust_values,
    solve_nash,
    solve_robust_nash,
    solve_robust_zero_sum,
)
from tests.games.checks import ball_max, hull_maxmin, same_profile


def _lp_best_response_value(
    game: RobustMatrixGame, player: int, profile: tuple[np.ndarray, ...]
) -> float:
    """Independent robust best-response value: a joint LP over (x, worst-case payoff).

    Hull: max t s.t. t <= x^T A_k y for each vertex. Box: the inner min over the
    box is written with its LP dual explicitly (min over R in [lo, hi] of <R, x y^T>,
    solved entry by entry as an LP over R), then maximised over x by enumeration of
    the LP's vertex (pure actions suffice for the linear inner value).
    """
    other = profile[1 - player]
    s = game.sets[player]
    if isinstance(s, HullSet):
        mats = s.vertices if player == 0 else np.swapaxes(s.vertices, 1, 2)
        return hull_maxmin(mats @ other)
    assert isinstance(s, BoxSet)
    lo = s.lower if player == 0 else s.lower.T
    hi = s.upper if player == 0 else s.upper.T
    best = -np.inf
    for a in range(lo.shape[0]):
        # Nature's LP for own pure action a: min_R sum_b R[a, b] y_b with lo <= R <= hi.
        res = linprog(other, bounds=list(zip(lo[a], hi[a], strict=True)), method="highs")
        best = max(best, float(res.fun))
    return best


def _ball_best_response_value(
    game: RobustMatrixGame, player: int, profile: tuple[np.ndarray, ...]
) -> float:
    """Independent check for the ball: numerical maximisation of the closed-form worst case."""
    s = game.sets[player]
    assert isinstance(s, BallSet)
    other = profile[1 - player]
    center = s.center if player == 0 else s.center.T
    # |x y^T| = |x| |y|: the worst case costs radius * |y| * |x|.
    return ball_max(center @ other, s.radius * float(np.linalg.norm(other)))


def _random_robust_games(
    set_shape: str, count: int, seed: int, most_actions: int = 4, hull_arrays: int | None = 3
) -> list[RobustMatrixGame]:
    """Random games of 2 to ``most_actions`` actions a side; each hull holds the nominal
    payoff and ``hull_arrays - 1`` perturbations of it (``None``: 3 to 6 arrays, drawn)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        m, n = (int(v) for v in rng.integers(2, most_actions + 1, size=2))
        a, b = rng.normal(size=(m, n)), rng.normal(size=(m, n))
        nominal = MatrixGame([a, b])
        if set_shape == "box":
            radii = [rng.uniform(0, 0.5, size=(m, n)) for _ in range(2)]
            out.append(RobustMatrixGame.box(nominal, radii))
        elif set_shape == "ball":
            out.append(RobustMatrixGame.ball(nominal, float(rng.uniform(0.1, 1.0))))
        else:
            k = int(rng.integers(2, 6)) if hull_arrays is None else hull_arrays - 1
            verts = [
                np.concatenate([p[None], p + 0.5 * rng.normal(size=(k, m, n))]) for p in (a, b)
            ]
            out.append(RobustMatrixGame.hull(nominal, verts))
    return out


@pytest.mark.parametrize(("set_shape", "count"), [("box", 30), ("hull", 10), ("ball", 30)])
def test_random_robust_games_gap_checked_independently(set_shape: str, count: int) -> None:
    for game in _random_robust_games(
        set_shape, count, seed={"box": 1, "hull": 2, "ball": 3}[set_shape]
    ):
        res = solve_robust_nash(game)
        assert res.converged
        prof = res.strategies
        vals = robust_values(game, prof)
        np.testing.assert_allclose(vals, res.values, atol=1e-12)
        for i in range(2):
            if set_shape == "ball":
                indep = _ball_best_response_value(game, i, prof)
            else:
                indep = _lp_best_response_value(game, i, prof)
            assert indep - vals[i] <= 1e-7, f"{set_shape}: player {i} gains {indep - vals[i]}"
        assert res.gap <= 1e-7
        # Nature's choice lies in the set and attains the worst case.
        for i, (s, r) in enumerate(zip(game.sets, res.nature, strict=True)):
            assert s.contains(r, atol=1e-7)
            assert float(prof[0] @ r @ prof[1]) == pytest.approx(vals[i], abs=1e-7)


def test_uniform_box_oracle_shifts_values_only() -> None:
    rng = np.random.default_rng(11)
    for _ in range(10):
        a, b = rng.normal(size=(4, 3)), rng.normal(size=(4, 3))
        nominal = MatrixGame([a, b])
        r = 0.3
        robust = solve_robust_nash(RobustMatrixGame.box(nominal, r))
        plain = solve_nash(nominal)
        assert len(robust.equilibria) == len(plain.equilibria)
        for e in plain.equilibria:
            match = [f for f in robust.equilibria if same_profile(e.strategies, f.strategies, 1e-9)]
            assert match, "box equilibrium set differs from the nominal one"
            np.testing.assert_allclose(match[0].values, e.values - r, atol=1e-10)


def test_robust_zero_sum_single_lp() -> None:
    rng = np.random.default_rng(12)
    for _ in range(10):
        verts = rng.normal(size=(3, 4, 5))
        res = solve_robust_zero_sum(verts)
        x, value, k, y = res  # unpacks as (strategy, value, worst_vertex, worst_column)
        assert res.strategy is x and res.worst_vertex == k and res.worst_column is y
        # Independent: the column player and nature jointly pick a (vertex, column) pair,
        # so the value is that of the stacked zero-sum game, solved as an ordinary LP.
        stacked = np.concatenate(list(verts), axis=1)
        ref = solve_nash(MatrixGame.zero_sum(stacked))
        assert value == pytest.approx(ref.values[0], abs=1e-9)
        assert float(x @ verts[k] @ y) == pytest.approx(value, abs=1e-9)
        assert min(float(np.min(x @ v)) for v in verts) == pytest.approx(value, abs=1e-9)


def test_shrinking_sets_give_nominal_equilibrium() -> None:
    rng = np.random.default_rng(13)
    for _ in range(8):
        a, b = rng.normal(size=(3, 3)), rng.normal(size=(3, 3))
        nominal = MatrixGame([a, b])
        plain = solve_nash(nominal)
        games = [
            RobustMatrixGame.box(nominal, 0.0),
            RobustMatrixGame.ball(nominal, 0.0),
            RobustMatrixGame.hull(nominal, [a[None], b[None]]),
        ]
        for g in games:
            res = solve_robust_nash(g)
            assert res.converged
            match = [
                e for e in plain.equilibria if same_profile(res.strategies, e.strategies, 1e-8)
            ]
            assert match, "robust equilibrium of a singleton set is not a nominal equilibrium"
            np.testing.assert_allclose(res.values, match[0].values, atol=1e-9)


def test_hull_with_mixed_nature_is_nontrivial() -> None:
    # Matching-pennies-like uncertainty: nature mixes two vertices at the equilibrium.
    a1 = np.array([[1.0, 0.0], [0.0, 0.0]])
    a2 = np.array([[0.0, 0.0], [0.0, 1.0]])
    nominal = MatrixGame([0.5 * (a1 + a2), np.zeros((2, 2))])
    game = RobustMatrixGame(nominal, [HullSet([a1, a2]), BoxSet.around(np.zeros((2, 2)), 0.0)])
    x, v = robust_best_response(game, 0, ([0.5, 0.5], [1.0, 0.0]))
    # Against column 0 only vertex 1 pays; the worst case picks vertex 2: best is row 0 anyway.
    assert v == pytest.approx(0.0)
    x, v = robust_best_response(game, 0, ([0.5, 0.5], [0.5, 0.5]))
    np.testing.assert_allclose(x, [0.5, 0.5], atol=1e-9)
    assert v == pytest.approx(0.25)
    y = np.array([0.5, 0.5])
    # (x, y) is a robust equilibrium: the row player's worst case 0.25 equals its best response.
    assert robust_nash_gap(game, (x, y)) == pytest.approx(0.0, abs=1e-12)
    # Against y, the pure row 0 is worst off under a2 (value 0): a deviation gap of 0.25.
    assert robust_nash_gap(game, ([1.0, 0.0], y)) == pytest.approx(0.25, abs=1e-12)
    # Only the even mix of the vertices keeps the row player indifferent, hence at a best response.
    nat = nature_choice(game, (x, y))
    np.testing.assert_allclose(nat[0], 0.5 * (a1 + a2), atol=1e-9)
    assert nash_gap(MatrixGame(list(nat)), (x, y)) <= 1e-12


def test_robust_bad_input() -> None:
    nominal = MatrixGame([np.zeros((2, 2)), np.zeros((2, 2))])
    with pytest.raises(ValueError, match="empty"):
        HullSet([])
    with pytest.raises(ValueError, match="NaN"):
        HullSet([[[np.nan, 0.0], [0.0, 0.0]]])
    with pytest.raises(ValueError, match="does not contain"):
        RobustMatrixGame(nominal, [HullSet([np.ones((2, 2))]), HullSet([np.zeros((2, 2))])])
    with pytest.raises(ValueError, match="shape"):
        RobustMatrixGame(nominal, [HullSet([np.zeros((3, 2))]), HullSet([np.zeros((2, 2))])])
    with pytest.raises(ValueError, match="2 players"):
        RobustMatrixGame(nominal, [HullSet([np.zeros((2, 2))])])
    with pytest.raises(ValueError, match="empty set"):
        BoxSet(np.ones((2, 2)), np.zeros((2, 2)))
    with pytest.raises(ValueError, match="radius"):
        BallSet(np.zeros((2, 2)), -1.0)


@pytest.mark.parametrize("set_shape", ["hull", "box", "ball"])
def test_nature_choice_makes_the_profile_a_nash_equilibrium(set_shape: str) -> None:
    """At a robust equilibrium, nature's arrays lie in the sets, attain the worst case, and the
    profile is a Nash equilibrium of the game made of them (the saddle-point characterisation).

    Before the tolerance-based active-vertex filter, 5 of these 20 hull games failed (Nash gap
    up to 0.25 in nature's game): a 1e-9 filter dropped vertices the LP had weighted.
    """
    for game in _random_robust_games(set_shape, 20, seed=7, most_actions=5, hull_arrays=None):
        res = solve_robust_nash(game, with_nature=False)
        assert res.converged
        nat = nature_choice(game, res.strategies)
        prof = res.strategies
        assert nash_gap(MatrixGame(list(nat)), prof) <= 1e-7
        joint = np.multiply.outer(*prof)
        for s, r, v in zip(game.sets, nat, res.values, strict=True):
            assert s.contains(r, atol=1e-7)
            assert float(np.sum(r * joint)) == pytest.approx(v, abs=1e-7)
