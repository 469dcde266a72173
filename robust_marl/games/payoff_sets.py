"""Payoff-uncertainty sets for one player of a normal-form game.

Each set describes the possible payoff arrays of one player (the shape of
the game). Three shapes of set:

* :class:`HullSet`: the convex hull of finitely many payoff arrays.
* :class:`BoxSet`: per-entry intervals ``lower <= R <= upper``.
* :class:`BallSet`: a Frobenius ball ``||R - center||_F <= radius``.

Each set answers two questions for a mixed profile: the worst-case expected
payoff (``worst_value``) and a payoff array attaining it (``worst_case``),
and gives the robust best response of its player
(:func:`robust_best_response` in :mod:`robust_marl.games.robust_nash`).

Worst cases, with ``P = s_1 ⊗ ... ⊗ s_N`` the joint distribution:

* hull: ``min_k <A_k, P>``, attained at a vertex;
* box: ``<lower, P>``, since every entry of ``P`` is non-negative;
* ball: ``<center, P> - radius * ||P||_F``, attained at
  ``center - radius * P / ||P||_F``, and ``||P||_F = prod_j ||s_j||_2``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import linprog

from robust_marl.games.matrix_game import FloatArray, check_payoff_array

__all__ = ["BallSet", "BoxSet", "HullSet", "UncertaintySet", "joint_distribution", "shift_set"]


def joint_distribution(profile: tuple[FloatArray, ...]) -> FloatArray:
    """Outer product of the strategies: the probability of every joint action."""
    out = np.array(1.0)
    for s in profile:
        out = np.multiply.outer(out, s)
    return np.asarray(out, dtype=np.float64)


@dataclass(frozen=True)
class HullSet:
    """Convex hull of payoff arrays ``vertices[k]`` (shape ``(K, *game_shape)``)."""

    vertices: FloatArray

    def __init__(self, vertices: ArrayLike) -> None:
        try:
            raw = np.asarray(vertices, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ValueError(
                f"HullSet: vertices must be numeric arrays of one shape ({exc})"
            ) from None
        if raw.size == 0 or raw.ndim < 2:
            raise ValueError("HullSet: the set is empty; give at least one payoff array")
        arr = check_payoff_array(raw, "HullSet vertices")
        object.__setattr__(self, "vertices", arr)

    @property
    def shape(self) -> tuple[int, ...]:
        """Shape of the payoff arrays in the set."""
        return tuple(self.vertices.shape[1:])

    def worst_value(self, joint: FloatArray) -> float:
        """Least expected payoff over the set under the joint distribution ``joint``."""
        flat = self.vertices.reshape(self.vertices.shape[0], -1)
        return float(np.min(flat @ joint.ravel()))

    def worst_case(self, joint: FloatArray) -> FloatArray:
        """A payoff array of the set attaining :meth:`worst_value` at ``joint``."""
        k = int(np.argmin(np.tensordot(self.vertices, joint, axes=joint.ndim)))
        return self.vertices[k].copy()

    def contains(self, payoff: FloatArray, atol: float = 1e-9) -> bool:
        """Whether ``payoff`` is a convex combination of the vertices (an LP feasibility check)."""
        k = self.vertices.shape[0]
        flat = self.vertices.reshape(k, -1).T
        res = linprog(
            c=np.zeros(k),
            A_eq=np.vstack([flat, np.ones((1, k))]),
            b_eq=np.r_[payoff.ravel(), 1.0],
            bounds=[(0, None)] * k,
            method="highs",
        )
        if res.status != 0:
            return False
        return bool(np.allclose(flat @ res.x, payoff.ravel(), atol=atol, rtol=0.0))


@dataclass(frozen=True)
class BoxSet:
    """Entry-wise intervals ``lower <= R <= upper``."""

    lower: FloatArray
    upper: FloatArray

    def __init__(self, lower: ArrayLike, upper: ArrayLike) -> None:
        lo = check_payoff_array(lower, "BoxSet lower")
        hi = check_payoff_array(upper, "BoxSet upper", lo.shape)
        if np.any(lo > hi):
            raise ValueError("BoxSet: lower bound exceeds upper bound at some entry (empty set)")
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)

    @classmethod
    def around(cls, center: ArrayLike, radius: ArrayLike) -> BoxSet:
        """Box ``center - radius <= R <= center + radius``; radius a scalar or per entry."""
        c = check_payoff_array(center, "BoxSet center")
        r = np.broadcast_to(np.asarray(radius, dtype=np.float64), c.shape)
        if not np.all(np.isfinite(r)) or np.any(r < 0):
            raise ValueError("BoxSet.around: radius must be finite and non-negative")
        return cls(c - r, c + r)

    @property
    def shape(self) -> tuple[int, ...]:
        """Shape of the payoff arrays in the set."""
        return tuple(self.lower.shape)

    def worst_value(self, joint: FloatArray) -> float:
        """Least expected payoff over the set under the joint distribution ``joint``."""
        return float(np.sum(self.lower * joint))

    def worst_case(self, joint: FloatArray) -> FloatArray:
        """A payoff array of the set attaining :meth:`worst_value` at ``joint``."""
        return self.lower.copy()

    def contains(self, payoff: FloatArray, atol: float = 1e-9) -> bool:
        """Whether ``payoff`` lies in the set, within ``atol``."""
        return bool(np.all(payoff >= self.lower - atol) and np.all(payoff <= self.upper + atol))


@dataclass(frozen=True)
class BallSet:
    """Frobenius ball ``||R - center||_F <= radius``."""

    center: FloatArray
    radius: float

    def __init__(self, center: ArrayLike, radius: float) -> None:
        c = check_payoff_array(center, "BallSet center")
        r = float(radius)
        if not np.isfinite(r) or r < 0:
            raise ValueError(f"BallSet: radius must be finite and non-negative, got {radius}")
        object.__setattr__(self, "center", c)
        object.__setattr__(self, "radius", r)

    @property
    def shape(self) -> tuple[int, ...]:
        """Shape of the payoff arrays in the set."""
        return tuple(self.center.shape)

    def worst_value(self, joint: FloatArray) -> float:
        """Least expected payoff over the set under the joint distribution ``joint``."""
        return float(np.sum(self.center * joint) - self.radius * np.linalg.norm(joint))

    def worst_case(self, joint: FloatArray) -> FloatArray:
        """A payoff array of the set attaining :meth:`worst_value` at ``joint``."""
        norm = float(np.linalg.norm(joint))
        return self.center - self.radius * joint / norm

    def contains(self, payoff: FloatArray, atol: float = 1e-9) -> bool:
        """Whether ``payoff`` lies in the set, within ``atol``."""
        return bool(np.linalg.norm(payoff - self.center) <= self.radius + atol)


UncertaintySet = HullSet | BoxSet | BallSet


def shift_set(s: UncertaintySet, offset: FloatArray) -> UncertaintySet:
    """The set ``{R + offset : R in s}`` (used to add continuation values to reward sets)."""
    if isinstance(s, HullSet):
        return HullSet(s.vertices + offset[None])
    if isinstance(s, BoxSet):
        return BoxSet(s.lower + offset, s.upper + offset)
    return BallSet(s.center + offset, s.radius)
