"""Normal-form (matrix) games and the solver-independent Nash gap.

A game with N players is stored as one payoff array per player, each of
shape ``(n_1, ..., n_N)`` and indexed by the joint pure action. A mixed
profile is a tuple of probability vectors, one per player.

The Nash gap of a profile is the most any single player gains by switching
to a best response while the others keep their strategies. Expected payoff
is linear in the deviating player's own strategy, so a best response is
always attained at a pure action; the gap is therefore computed here by
enumerating pure deviations, with no reference to how the profile was found.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
Profile = tuple[FloatArray, ...]

__all__ = [
    "FloatArray",
    "MatrixGame",
    "Profile",
    "as_profile",
    "check_payoff_array",
    "deviation_payoffs",
    "expected_payoffs",
    "nash_gap",
    "values_and_gap",
]


def check_payoff_array(
    values: ArrayLike, name: str, shape: tuple[int, ...] | None = None
) -> FloatArray:
    """Return ``values`` as a finite float array, or raise a one-line ``ValueError``."""
    try:
        arr = np.array(values, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: payoffs must be numeric arrays ({exc})") from None
    if arr.ndim == 0:
        raise ValueError(f"{name}: payoffs must be an array indexed by joint action, got a scalar")
    if arr.size == 0:
        raise ValueError(f"{name}: payoff array is empty (shape {arr.shape})")
    if shape is not None and arr.shape != shape:
        raise ValueError(f"{name}: payoff shape {arr.shape} does not match expected {shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: payoffs contain NaN or infinite entries")
    return arr


@dataclass(frozen=True)
class MatrixGame:
    """An N-player normal-form game.

    Attributes:
        payoffs: tuple of N arrays, all of shape ``(n_1, ..., n_N)``;
            ``payoffs[i][a_1, ..., a_N]`` is player i's payoff.
    """

    payoffs: tuple[FloatArray, ...]

    def __init__(self, payoffs: Sequence[ArrayLike]) -> None:
        if isinstance(payoffs, np.ndarray):
            payoffs = list(payoffs)
        if len(payoffs) < 1:
            raise ValueError("MatrixGame: need at least one payoff array")
        first = check_payoff_array(payoffs[0], "MatrixGame player 0")
        n_players = len(payoffs)
        if first.ndim != n_players:
            raise ValueError(
                f"MatrixGame: {n_players} payoff arrays need {n_players} axes each, "
                f"got shape {first.shape}"
            )
        arrays = [first] + [
            check_payoff_array(p, f"MatrixGame player {i}", first.shape)
            for i, p in enumerate(payoffs[1:], start=1)
        ]
        object.__setattr__(self, "payoffs", tuple(arrays))

    @classmethod
    def bimatrix(cls, a: ArrayLike, b: ArrayLike) -> MatrixGame:
        """Two-player game: row player's payoffs ``a``, column player's ``b``."""
        return cls([a, b])

    @classmethod
    def zero_sum(cls, a: ArrayLike) -> MatrixGame:
        """Two-player zero-sum game in which the row player receives ``a``."""
        arr = check_payoff_array(a, "MatrixGame.zero_sum")
        return cls([arr, -arr])

    @property
    def n_players(self) -> int:
        """Number of players N."""
        return len(self.payoffs)

    @property
    def shape(self) -> tuple[int, ...]:
        """Actions per player: the shape of every payoff array."""
        return self.payoffs[0].shape

    def is_zero_sum(self, atol: float = 1e-12) -> bool:
        """True when the payoffs sum to zero at every joint action (two players)."""
        return self.n_players == 2 and bool(
            np.allclose(self.payoffs[0] + self.payoffs[1], 0.0, atol=atol, rtol=0.0)
        )


def as_profile(
    game_shape: tuple[int, ...], strategies: Sequence[ArrayLike], atol: float = 1e-9
) -> Profile:
    """Validate a mixed profile against a game shape and return it as float arrays."""
    if len(strategies) != len(game_shape):
        raise ValueError(f"profile has {len(strategies)} strategies for {len(game_shape)} players")
    out = []
    for i, (s, n) in enumerate(zip(strategies, game_shape, strict=True)):
        v = np.asarray(s, dtype=np.float64)
        if v.shape != (n,):
            raise ValueError(f"strategy of player {i} has shape {v.shape}, expected ({n},)")
        if not np.all(np.isfinite(v)) or np.any(v < -atol) or abs(v.sum() - 1.0) > 1e-6:
            raise ValueError(f"strategy of player {i} is not a probability vector: {v}")
        out.append(v)
    return tuple(out)


def deviation_payoffs(payoff: FloatArray, profile: Profile, player: int) -> FloatArray:
    """Player ``player``'s expected payoff of each own pure action against the others' mix."""
    arr = np.moveaxis(payoff, player, 0)
    others = [s for j, s in enumerate(profile) if j != player]
    for s in reversed(others):
        arr = arr @ s
    return np.asarray(arr, dtype=np.float64)


def expected_payoffs(game: MatrixGame, profile: Sequence[ArrayLike]) -> FloatArray:
    """Expected payoff of every player under a mixed profile."""
    prof = as_profile(game.shape, profile)
    return np.array(
        [float(deviation_payoffs(p, prof, i) @ prof[i]) for i, p in enumerate(game.payoffs)]
    )


def nash_gap(game: MatrixGame, profile: Sequence[ArrayLike]) -> float:
    """Largest gain any player gets from a unilateral deviation (0 at a Nash equilibrium)."""
    return values_and_gap(game, as_profile(game.shape, profile))[1]


def values_and_gap(game: MatrixGame, prof: Profile) -> tuple[FloatArray, float]:
    """Expected payoffs and Nash gap of an already validated profile (no input checks)."""
    if game.n_players == 2:
        a, b = game.payoffs
        x, y = prof
        ay, xb = a @ y, x @ b
        vals = np.array([float(x @ ay), float(xb @ y)])
        return vals, max(0.0, float(ay.max() - vals[0]), float(xb.max() - vals[1]))
    gap = 0.0
    vals = np.zeros(game.n_players)
    for i, p in enumerate(game.payoffs):
        dev = deviation_payoffs(p, prof, i)
        vals[i] = float(dev @ prof[i])
        gap = max(gap, float(dev.max() - vals[i]))
    return vals, gap
