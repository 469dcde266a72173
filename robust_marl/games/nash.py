"""Nash equilibria of normal-form games.

Methods (``solve_nash(game, method=...)``):

* ``"enummixed"`` (two players): Gambit's enumeration of the extreme points
  of the equilibrium set, in floating point. On a nondegenerate game this is
  every equilibrium; on a degenerate one (for example the all-zero stage
  game a fresh Q-table gives) it is every extreme equilibrium.
* ``"lcp"`` (two players): Gambit's Lemke-Howson style linear
  complementarity search; much faster on larger games, may miss equilibria.
* ``"zero_sum_lp"`` (two-player zero-sum): the max-min linear programme,
  solved by SciPy's HiGHS, for each player; one equilibrium.
* ``"pure"`` (any N): every pure equilibrium, by enumeration.
* ``"logit"`` (any N): Gambit's tracing of the logit quantal-response
  correspondence, an iterative path-following method; one approximate
  equilibrium whose gap is reported.
* ``"auto"``: zero-sum LP for zero-sum two-player games, ``enummixed`` for
  two-player games up to 8 actions a side, ``lcp`` above that; for three or
  more players the pure equilibria if there are any, else ``logit``.

Every candidate is re-checked by :func:`~robust_marl.games.matrix_game.nash_gap`,
which does not look at how the candidate was found; floating-point
candidates from Gambit are first polished by re-solving the indifference
equations on their support. If the chosen method yields nothing within
``tol``, a fallback chain runs: ``lcp``, then pure enumeration, then Gambit's
LCP in exact rational arithmetic (immune to degeneracy, slower). The result
says which method produced it.

Selection rules (``selection=``): ``"first"`` (first found, in the solver's
order), ``"welfare"`` (largest sum of values; sums within ``tie_tol`` of the
largest count as tied and are then compared by player 0's value, then
player 1's, ..., with the same tolerance, then by order found), or a callable taking the list of equilibria and
returning the index to use.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np
from scipy.optimize import linprog

from robust_marl.games import gambit_api
from robust_marl.games.equilibria import SelectedReading, dedupe_equilibria
from robust_marl.games.matrix_game import (
    FloatArray,
    MatrixGame,
    Profile,
    values_and_gap,
)

__all__ = [
    "Equilibrium",
    "NashResult",
    "select_equilibrium",
    "solve_nash",
    "solve_zero_sum",
]

Selection = str | Callable[[list["Equilibrium"]], int]
_METHODS = ("auto", "enummixed", "lcp", "zero_sum_lp", "pure", "logit")


@dataclass(frozen=True)
class Equilibrium:
    """One equilibrium: mixed strategies, each player's expected payoff, and its Nash gap."""

    strategies: Profile
    values: FloatArray
    gap: float


@dataclass(frozen=True)
class NashResult(SelectedReading):
    """All equilibria found, the selected one, and how they were found."""

    equilibria: tuple[Equilibrium, ...]
    selected: Equilibrium
    method: str
    used_fallback: bool


def select_equilibrium(
    equilibria: Sequence[Equilibrium], selection: Selection, tie_tol: float = 1e-9
) -> int:
    """Index of the equilibrium picked by ``selection`` (see the module docstring)."""
    if not equilibria:
        raise ValueError("select_equilibrium: no equilibria to select from")
    if callable(selection):
        idx = int(selection(list(equilibria)))
        if not 0 <= idx < len(equilibria):
            raise ValueError(
                f"selection callable returned index {idx} for {len(equilibria)} equilibria"
            )
        return idx
    if selection == "first":
        return 0
    if selection == "welfare":
        # Lexicographic with tolerance: welfare, then player 0's value, player 1's, ...;
        # values within tie_tol of the best count as tied; remaining ties go to the first found.
        pool = list(range(len(equilibria)))
        keys = [lambda i: float(equilibria[i].values.sum())] + [
            (lambda i, j=j: float(equilibria[i].values[j]))
            for j in range(len(equilibria[0].values))
        ]
        for key in keys:
            best = max(key(i) for i in pool)
            pool = [i for i in pool if key(i) >= best - tie_tol]
        return pool[0]
    raise ValueError(f"unknown selection rule {selection!r}; use 'first', 'welfare' or a callable")


def _make(game: MatrixGame, strategies: Sequence[np.ndarray]) -> Equilibrium:
    prof = tuple(np.asarray(s, dtype=np.float64) for s in strategies)
    vals, gap = values_and_gap(game, prof)
    return Equilibrium(prof, vals, gap)


def _polish_bimatrix(
    game: MatrixGame, x: FloatArray, y: FloatArray, thresh: float = 1e-9
) -> tuple[FloatArray, FloatArray]:
    """Re-solve the support indifference equations of a near-equilibrium in float64.

    Returns the better (smaller gap) of the polished and the original profile.
    """
    a, b = game.payoffs
    if values_and_gap(game, (x, y))[1] == 0.0:
        return x, y
    sx, sy = np.flatnonzero(x > thresh), np.flatnonzero(y > thresh)

    def solve(mat: FloatArray) -> FloatArray | None:
        # Unknowns: probabilities on the support and the common value v.
        k = mat.shape[1]
        lhs = np.zeros((mat.shape[0] + 1, k + 1))
        lhs[:-1, :k] = mat
        lhs[:-1, k] = -1.0
        lhs[-1, :k] = 1.0
        rhs = np.zeros(mat.shape[0] + 1)
        rhs[-1] = 1.0
        sol, *_ = np.linalg.lstsq(lhs, rhs, rcond=None)
        p = sol[:k]
        if np.any(p < -1e-9):
            return None
        p = np.clip(p, 0.0, None)
        return p / p.sum()

    py = solve(a[np.ix_(sx, sy)])
    px = solve(b[np.ix_(sx, sy)].T)
    if px is None or py is None:
        return x, y
    nx, ny = np.zeros_like(x), np.zeros_like(y)
    nx[sx], ny[sy] = px, py
    if values_and_gap(game, (nx, ny))[1] <= values_and_gap(game, (x, y))[1]:
        return nx, ny
    return x, y


def _gambit_game(game: MatrixGame, rational: bool = False) -> Any:
    if rational:
        return gambit_api.game_from_arrays(
            *[np.vectorize(Fraction, otypes=[object])(p) for p in game.payoffs]
        )
    return gambit_api.game_from_arrays(*game.payoffs)


def _gambit_candidates(
    game: MatrixGame, method: str, rational: bool = False
) -> list[list[FloatArray]]:
    gbt = gambit_api.gambit()
    g = _gambit_game(game, rational)
    if method == "enummixed":
        found = gambit_api.equilibria(gbt.nash.enummixed_solve(g, rational=rational))
    elif method == "lcp":
        found = gambit_api.equilibria(gbt.nash.lcp_solve(g, rational=rational))
    elif method == "logit":
        found = gambit_api.logit_equilibria(g, maxregret=1e-12)
    else:  # pragma: no cover - internal misuse
        raise ValueError(f"not a Gambit method: {method}")
    cands = [gambit_api.profile_arrays(g, eq) for eq in found]
    if game.n_players == 2 and method != "logit":
        cands = [list(_polish_bimatrix(game, c[0], c[1])) for c in cands]
    return cands


def _pure_candidates(game: MatrixGame) -> list[list[FloatArray]]:
    best = np.ones(game.shape, dtype=bool)
    for i, p in enumerate(game.payoffs):
        best &= p >= p.max(axis=i, keepdims=True) - 1e-12 * max(1.0, float(np.abs(p).max()))
    out = []
    for idx in zip(*np.nonzero(best), strict=True):
        out.append([np.eye(n)[int(k)] for k, n in zip(idx, game.shape, strict=True)])
    return out


def solve_zero_sum(a: FloatArray) -> tuple[FloatArray, FloatArray, float]:
    """Max-min strategies and value of the zero-sum game in which the row player gets ``a``.

    Two HiGHS linear programmes: max v s.t. x^T a >= v, x in the simplex, and
    min w s.t. a y <= w, y in the simplex.
    """
    m, n = a.shape
    # Row player: variables (x, v); minimise -v.
    res_x = linprog(
        c=np.r_[np.zeros(m), -1.0],
        A_ub=np.c_[-a.T, np.ones(n)],
        b_ub=np.zeros(n),
        A_eq=np.r_[np.ones(m), 0.0][None, :],
        b_eq=[1.0],
        bounds=[(0, None)] * m + [(None, None)],
        method="highs",
    )
    res_y = linprog(
        c=np.r_[np.zeros(n), 1.0],
        A_ub=np.c_[a, -np.ones(m)],
        b_ub=np.zeros(m),
        A_eq=np.r_[np.ones(n), 0.0][None, :],
        b_eq=[1.0],
        bounds=[(0, None)] * n + [(None, None)],
        method="highs",
    )
    if res_x.status != 0 or res_y.status != 0:  # pragma: no cover - bounded feasible LPs
        raise RuntimeError(f"zero-sum LP failed: {res_x.message} / {res_y.message}")
    x = np.clip(res_x.x[:m], 0.0, None)
    y = np.clip(res_y.x[:n], 0.0, None)
    return x / x.sum(), y / y.sum(), float(-res_x.fun)


def _candidates(game: MatrixGame, method: str) -> list[list[FloatArray]]:
    if method in ("enummixed", "lcp"):
        return _gambit_candidates(game, method)
    if method == "logit":
        return _gambit_candidates(game, "logit")
    if method == "pure":
        return _pure_candidates(game)
    if method == "zero_sum_lp":
        x, y, _ = solve_zero_sum(game.payoffs[0])
        return [[x, y]]
    raise ValueError(f"unknown method {method!r}")


def solve_nash(
    game: MatrixGame,
    method: str = "auto",
    selection: Selection = "first",
    tol: float = 1e-8,
    tie_tol: float = 1e-9,
) -> NashResult:
    """Nash equilibria of ``game`` (see the module docstring for methods and selection).

    Args:
        game: the normal-form game.
        method: one of ``auto, enummixed, lcp, zero_sum_lp, pure, logit``.
        selection: ``"first"``, ``"welfare"`` or a callable choosing an index.
        tol: an equilibrium is accepted when its Nash gap, relative to
            ``max(1, largest absolute payoff)``, is at most ``tol``; for the
            ``logit`` method the best candidate is returned with its gap
            regardless.
        tie_tol: tolerance for ties in the welfare selection.
    """
    if not isinstance(game, MatrixGame):
        raise ValueError(f"solve_nash needs a MatrixGame, got {type(game).__name__}")
    if method not in _METHODS:
        raise ValueError(f"unknown method {method!r}; choose one of {', '.join(_METHODS)}")
    two = game.n_players == 2
    if method in ("enummixed", "lcp", "zero_sum_lp") and not two:
        raise ValueError(f"method {method!r} needs two players, game has {game.n_players}")
    if method == "zero_sum_lp" and not game.is_zero_sum():
        raise ValueError("method 'zero_sum_lp' needs a zero-sum game (payoffs summing to zero)")
    if method == "auto":
        if two and game.is_zero_sum():
            method = "zero_sum_lp"
        elif two:
            method = "enummixed" if min(game.shape) <= 8 else "lcp"
        else:
            method = "pure" if _pure_candidates(game) else "logit"

    scale = max(1.0, max(float(np.abs(p).max()) for p in game.payoffs))
    chain = [method]
    if two:
        chain += [m for m in ("lcp", "pure", "rational_lcp") if m != method]
    elif method == "pure":
        chain += ["logit"]
    used = method
    found: list[Equilibrium] = []
    for m in chain:
        if m == "rational_lcp":
            cands = _gambit_candidates(game, "lcp", rational=True)
        else:
            cands = _candidates(game, m)
        eqs = [_make(game, c) for c in cands]
        if m == "logit":
            found = sorted(eqs, key=lambda e: e.gap)[:1]
        else:
            found = [e for e in eqs if e.gap <= tol * scale]
        if found:
            used = m
            break
    if not found:  # pragma: no cover - the rational LCP always finds one
        raise RuntimeError("solve_nash: no equilibrium found by any method")
    found = dedupe_equilibria(found)
    idx = select_equilibrium(found, selection, tie_tol)
    return NashResult(tuple(found), found[idx], used, used != method)
