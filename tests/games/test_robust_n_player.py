"""Robust Nash equilibria of 3-player games, every gain re-checked by independent optimisers."""

from __future__ import annotations

from itertools import product

import numpy as np
import pytest

from robust_marl.games import (
    BallSet,
    BoxSet,
    HullSet,
    MatrixGame,
    RobustMatrixGame,
    nash_gap,
    nature_choice,
    pure_robust_equilibria,
    solve_robust_nash,
    solve_robust_nash_n_player,
)
from tests.games.checks import ball_max, hull_maxmin


def _deviation(arr: np.ndarray, prof: tuple[np.ndarray, ...], player: int) -> np.ndarray:
    """Payoff of each own pure action against the others' mix, by an explicit einsum."""
    letters = "abc"
    others = [letters[j] for j in range(3) if j != player]
    spec = f"abc,{others[0]},{others[1]}->{letters[player]}"
    return np.einsum(spec, arr, *[prof[j] for j in range(3) if j != player])


def _independent_gain(game: RobustMatrixGame, player: int, prof: tuple[np.ndarray, ...]) -> float:
    """Best worst-case gain of a unilateral deviation, by optimisers the library does not use."""
    s = game.sets[player]
    joint = np.einsum("a,b,c->abc", *prof)
    if isinstance(s, HullSet):
        vecs = np.stack([_deviation(v, prof, player) for v in s.vertices])
        return hull_maxmin(vecs) - float(np.min(np.tensordot(s.vertices, joint, axes=3)))
    if isinstance(s, BoxSet):
        dev = _deviation(s.lower, prof, player)
        return float(dev.max()) - float(np.sum(s.lower * joint))
    assert isinstance(s, BallSet)
    c = _deviation(s.center, prof, player)
    lam = s.radius * np.prod([np.linalg.norm(prof[j]) for j in range(3) if j != player])
    best = ball_max(c, lam)
    worst = float(np.sum(s.center * joint)) - s.radius * float(np.linalg.norm(joint))
    return best - worst


def _games(set_shape: str, count: int, seed: int) -> list[RobustMatrixGame]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        shape = tuple(int(v) for v in rng.integers(2, 4, size=3))
        pay = [rng.normal(size=shape) for _ in range(3)]
        if set_shape == "hull":
            sets = [
                HullSet(np.concatenate([p[None], p + 0.5 * rng.normal(size=(2, *shape))]))
                for p in pay
            ]
        elif set_shape == "box":
            sets = [BoxSet.around(p, rng.uniform(0.0, 0.5, size=shape)) for p in pay]
        else:
            sets = [BallSet(p, float(rng.uniform(0.1, 0.8))) for p in pay]
        out.append(RobustMatrixGame(MatrixGame(pay), sets))
    return out


@pytest.mark.parametrize("set_shape", ["hull", "box", "ball"])
def test_three_player_robust_equilibria_have_independently_small_gaps(set_shape: str) -> None:
    methods = set()
    for game in _games(set_shape, 5, seed={"hull": 21, "box": 22, "ball": 23}[set_shape]):
        res = solve_robust_nash(game)  # three players: the N-player method
        assert res.converged, f"{set_shape} {game.shape}: gap {res.gap}"
        methods.add(res.method.split("+")[0])
        for i in range(3):
            assert _independent_gain(game, i, res.strategies) <= 1e-7
        # Nature's arrays make the profile a Nash equilibrium of them, as for two players.
        nat = nature_choice(game, res.strategies)
        assert nash_gap(MatrixGame(list(nat)), res.strategies) <= 1e-7
    assert methods - {"pure_enumeration"}, "no game needed a mixed equilibrium"


def test_pure_robust_equilibria_match_brute_force() -> None:
    for game in _games("hull", 6, seed=24) + _games("ball", 2, seed=25):
        found = {
            tuple(int(np.argmax(s)) for s in e.strategies) for e in pure_robust_equilibria(game)
        }
        brute = set()
        for idx in product(*[range(n) for n in game.shape]):
            prof = tuple(np.eye(n)[a] for a, n in zip(idx, game.shape, strict=True))
            if all(_independent_gain(game, i, prof) <= 1e-9 for i in range(3)):
                brute.add(idx)
        assert found == brute


def test_singleton_sets_give_nominal_nash_and_two_players_agree() -> None:
    rng = np.random.default_rng(26)
    for _ in range(4):
        pay = [rng.normal(size=(2, 3, 2)) for _ in range(3)]
        game = RobustMatrixGame(MatrixGame(pay), [HullSet(p[None]) for p in pay])
        res = solve_robust_nash_n_player(game)
        assert res.converged
        assert nash_gap(game.nominal, res.strategies) <= 1e-8
    # The N-player method on a two-player game finds an equilibrium the two-player check accepts.
    a, b = rng.normal(size=(3, 3)), rng.normal(size=(3, 3))
    two = RobustMatrixGame.ball(MatrixGame([a, b]), 0.5)
    res = solve_robust_nash_n_player(two)
    assert res.converged and res.gap <= 1e-8
