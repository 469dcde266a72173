"""The pygambit calls of robust_marl.games.gambit_api, on whichever pygambit is installed
(16 or 17), against a game solved by hand; and the choice between the two spellings."""

from __future__ import annotations

from fractions import Fraction
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from robust_marl.games import MatrixGame, gambit_api, nash_gap

# Row player 2x3, column player's third column strictly dominated. The one equilibrium:
# the column player mixes (1/3, 2/3, 0) so that 2 y1 = y2 (row indifferent); the row
# player mixes (3/4, 1/4) so that 3 x2 = x1 (columns one and two indifferent).
ROW = np.array([[2.0, 0.0, 1.0], [0.0, 1.0, 1.0]])
COL = np.array([[0.0, 1.0, -5.0], [3.0, 0.0, -5.0]])
X, Y = np.array([0.75, 0.25]), np.array([1 / 3, 2 / 3, 0.0])


def _as_fractions(a: np.ndarray) -> np.ndarray:
    return np.vectorize(Fraction, otypes=[object])(a)


def test_game_from_arrays_keeps_every_payoff() -> None:
    g = gambit_api.game_from_arrays(ROW, COL)
    assert [len(a) for a in gambit_api.profile_arrays(g, g.mixed_strategy_profile())] == [2, 3]
    back = g.to_arrays(dtype=float)
    np.testing.assert_array_equal(back[0], ROW)
    np.testing.assert_array_equal(back[1], COL)


def test_exact_equilibrium_read_back_in_player_and_strategy_order() -> None:
    gbt = gambit_api.gambit()
    g = gambit_api.game_from_arrays(_as_fractions(ROW), _as_fractions(COL))
    found = gambit_api.equilibria(gbt.nash.enummixed_solve(g, rational=True))
    assert len(found) == 1
    x, y = gambit_api.profile_arrays(g, found[0])
    assert x.dtype == np.float64 and y.dtype == np.float64
    np.testing.assert_allclose(x, X, atol=1e-15)
    np.testing.assert_allclose(y, Y, atol=1e-15)


def test_float_lcp_finds_the_same_equilibrium() -> None:
    gbt = gambit_api.gambit()
    g = gambit_api.game_from_arrays(ROW, COL)
    found = gambit_api.equilibria(gbt.nash.lcp_solve(g, rational=False))
    assert len(found) == 1
    x, y = gambit_api.profile_arrays(g, found[0])
    np.testing.assert_allclose(x, X, atol=1e-9)
    np.testing.assert_allclose(y, Y, atol=1e-9)


def test_logit_ends_near_the_equilibrium() -> None:
    g = gambit_api.game_from_arrays(ROW, COL)
    found = gambit_api.logit_equilibria(g, maxregret=1e-10)
    assert len(found) == 1
    profile = gambit_api.profile_arrays(g, found[0])
    assert nash_gap(MatrixGame([ROW, COL]), profile) < 1e-8
    np.testing.assert_allclose(profile[0], X, atol=1e-6)


def test_logit_stopped_short_still_gives_its_end_point() -> None:
    # A three-player game on which pygambit 17's tracing stops short of a regret of
    # 1e-12 (pygambit 16 traces on and returns its end point): one profile either way,
    # within 1e-10 of a Nash equilibrium.
    rng = np.random.default_rng(28)
    payoffs = [rng.normal(size=(3, 3, 2)) for _ in range(3)]
    g = gambit_api.game_from_arrays(*payoffs)
    found = gambit_api.logit_equilibria(g, maxregret=1e-12)
    assert len(found) == 1
    assert nash_gap(MatrixGame(payoffs), gambit_api.profile_arrays(g, found[0])) < 1e-10


def test_equilibria_reads_both_result_shapes() -> None:
    assert gambit_api.equilibria(SimpleNamespace(equilibria=("a", "b"))) == ["a", "b"]
    assert gambit_api.equilibria(SimpleNamespace(equilibrium="a")) == ["a"]
    assert gambit_api.equilibria(SimpleNamespace(equilibrium=None)) == []


@pytest.mark.parametrize("has_strategic_game", [True, False])
def test_game_from_arrays_uses_the_spelling_the_module_has(
    monkeypatch: pytest.MonkeyPatch, has_strategic_game: bool
) -> None:
    calls: list[str] = []

    def maker(name: str) -> Any:
        return SimpleNamespace(from_arrays=lambda *arrays: calls.append(name) or len(arrays))

    module = SimpleNamespace(Game=maker("Game") if not has_strategic_game else SimpleNamespace())
    if has_strategic_game:
        module.StrategicGame = maker("StrategicGame")
    monkeypatch.setattr(gambit_api, "gambit", lambda: module)
    assert gambit_api.game_from_arrays(ROW, COL) == 2
    assert calls == ["StrategicGame" if has_strategic_game else "Game"]
