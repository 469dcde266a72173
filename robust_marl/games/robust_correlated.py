"""Robust correlated equilibria of games with payoff-uncertainty sets: one linear programme.

A distribution ``mu`` over joint actions (a mediator's recommendation) is a
**robust correlated equilibrium** when obeying is a best reply whichever
payoffs in the sets are the true ones: for every player i, recommended
action ``a``, deviation ``b`` and every array ``R`` in ``S_i``,

    sum_{a_-i} mu(a, a_-i) * (R(a, a_-i) - R(b, a_-i)) >= 0.

For a fixed ``mu`` the left side is linear in ``R``, so the constraint for
the whole set is one for its worst element:

* hull: a linear function is least over the hull at a vertex, so the
  constraints at the K vertices imply them at every point (a convex
  combination of non-negative numbers is non-negative): checking vertices
  suffices, K linear constraints in ``mu`` per (i, a, b);
* box: the least value takes the lower bound on the cells the player obeys
  in (coefficient ``+mu``) and the upper bound on the deviation's cells
  (``-mu``): ``sum mu(a, .) (lower(a, .) - upper(b, .)) >= 0``, linear in ``mu``;
* ball: the least value is ``<C, D> - radius ||D||`` with ``D`` the
  coefficient array, a second-order cone constraint and not an LP; balls are
  refused by the solver (the gap below evaluates them exactly).

Among the robust correlated equilibria the LP maximises the players' summed
worst-case expected payoffs ``sum_i min_{R in S_i} <R, mu>`` (hull: epigraph
variables ``t_i <= <A_ik, mu>``; box: ``<lower_i, mu>``), or the nominal
welfare with ``objective="nominal"``. All of it is one LP (HiGHS).

Unlike robust Nash equilibria these need not exist: if a set holds two
games in which a player has different strictly dominant actions, no
recommendation is obeyed in both. The LP is then infeasible; the result
says so (``feasible=False``) and carries, from a second LP, the
distribution whose largest violation over the sets is least.

:func:`robust_ce_gap` is the certificate, from the definition: the largest
gain, over players, recommendations, deviations and points of the sets, of
disobeying (0 at a robust correlated equilibrium).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import linprog

from robust_marl.games.matrix_game import FloatArray
from robust_marl.games.payoff_sets import BallSet, BoxSet, HullSet
from robust_marl.games.robust_game import RobustMatrixGame

__all__ = ["RobustCorrelatedResult", "robust_ce_gap", "solve_robust_correlated"]


@dataclass(frozen=True)
class RobustCorrelatedResult:
    """A robust correlated equilibrium (or, if none exists, the least-violating distribution).

    Attributes:
        distribution: probabilities over joint actions, shape of the game.
        values: each player's worst-case expected payoff under it.
        nominal_values: each player's nominal expected payoff under it.
        gap: :func:`robust_ce_gap` of the distribution (recomputed).
        feasible: whether a robust correlated equilibrium exists (the LP's verdict).
        objective: ``"worst_case"`` or ``"nominal"`` welfare, as maximised.
    """

    distribution: FloatArray
    values: FloatArray
    nominal_values: FloatArray
    gap: float
    feasible: bool
    objective: str


def _cells(shape: tuple[int, ...], player: int) -> np.ndarray:
    """Flat joint-action indices grouped by the player's own action: ``(n_i, rest)``."""
    idx = np.arange(int(np.prod(shape))).reshape(shape)
    return np.moveaxis(idx, player, 0).reshape(shape[player], -1)


def _obedience_rows(game: RobustMatrixGame) -> np.ndarray:
    """Rows ``g`` with ``g . mu >= 0`` meaning obedience, for every (i, a, b) and set point."""
    shape = game.shape
    rows = []
    for i, s in enumerate(game.sets):
        cells = _cells(shape, i)
        if isinstance(s, HullSet):
            pairs = [(v, v) for v in s.vertices]  # (payoff when obeying, when deviating)
        elif isinstance(s, BoxSet):
            pairs = [(s.lower, s.upper)]
        else:
            raise ValueError(
                f"solve_robust_correlated: player {i} has a ball set; its worst case is a "
                "second-order cone constraint, not a linear one (use hull or box sets)"
            )
        for obey, dev in pairs:
            obey_m = np.moveaxis(obey, i, 0).reshape(shape[i], -1)
            dev_m = np.moveaxis(dev, i, 0).reshape(shape[i], -1)
            for a in range(shape[i]):
                for b in range(shape[i]):
                    if a != b:
                        g = np.zeros(int(np.prod(shape)))
                        g[cells[a]] = obey_m[a] - dev_m[b]
                        rows.append(g)
    return np.array(rows)


def _worst_case_rows(game: RobustMatrixGame) -> list[np.ndarray]:
    """Per player, the arrays whose minimum expectation is its worst case: ``(K_i, J)``."""
    out = []
    for s in game.sets:
        if isinstance(s, HullSet):
            out.append(s.vertices.reshape(s.vertices.shape[0], -1))
        else:
            assert isinstance(s, BoxSet)
            out.append(s.lower.reshape(1, -1))
    return out


def robust_ce_gap(game: RobustMatrixGame, distribution: ArrayLike) -> float:
    """Largest gain from disobeying a recommendation, over players and points of the sets.

    ``max_{i, a, b} max_{R in S_i} sum_{a_-i} mu(a, a_-i) (R(b, a_-i) - R(a, a_-i))``, clipped
    at 0. Hull: the maximum over vertices (linear in R); box: upper bound on the
    deviation's cells, lower bound on the obeyed ones; ball: ``<C, D> + radius ||D||``
    for the gain's coefficient array ``D``.
    """
    mu = np.asarray(distribution, dtype=np.float64)
    if mu.shape != game.shape:
        raise ValueError(f"distribution has shape {mu.shape}, game has {game.shape}")
    if np.any(mu < -1e-9) or abs(float(mu.sum()) - 1.0) > 1e-6:
        raise ValueError("distribution is not a probability distribution over joint actions")
    gap = 0.0
    for i, s in enumerate(game.sets):
        m = np.moveaxis(mu, i, 0).reshape(game.shape[i], -1)
        n_i = game.shape[i]
        for a in range(n_i):
            for b in range(n_i):
                if a == b:
                    continue
                if isinstance(s, HullSet):
                    v = np.moveaxis(s.vertices, i + 1, 1).reshape(s.vertices.shape[0], n_i, -1)
                    gain = float(np.max((v[:, b] - v[:, a]) @ m[a]))
                elif isinstance(s, BoxSet):
                    lo = np.moveaxis(s.lower, i, 0).reshape(n_i, -1)
                    hi = np.moveaxis(s.upper, i, 0).reshape(n_i, -1)
                    gain = float((hi[b] - lo[a]) @ m[a])
                else:
                    assert isinstance(s, BallSet)
                    c = np.moveaxis(s.center, i, 0).reshape(n_i, -1)
                    coef = np.zeros_like(c)
                    coef[b] += m[a]
                    coef[a] -= m[a]
                    gain = float(np.sum(c * coef)) + s.radius * float(np.linalg.norm(coef))
                gap = max(gap, gain)
    return gap


def solve_robust_correlated(
    game: RobustMatrixGame, objective: str = "worst_case"
) -> RobustCorrelatedResult:
    """The welfare-maximising robust correlated equilibrium, by one LP (module docstring).

    Args:
        game: any number of players, hull or box sets.
        objective: ``"worst_case"`` (sum of worst-case expected payoffs) or
            ``"nominal"`` (sum of nominal expected payoffs).
    """
    if not isinstance(game, RobustMatrixGame):
        raise ValueError(
            f"solve_robust_correlated needs a RobustMatrixGame, got {type(game).__name__}"
        )
    if objective not in ("worst_case", "nominal"):
        raise ValueError(f"objective must be 'worst_case' or 'nominal', got {objective!r}")
    obey = _obedience_rows(game)
    worst = _worst_case_rows(game)
    n_j, n_p = obey.shape[1], game.n_players
    # Variables: mu (J), t (N: worst-case values); maximise sum t or the nominal welfare.
    if objective == "worst_case":
        cost = np.r_[np.zeros(n_j), -np.ones(n_p)]
    else:
        welfare = np.sum([p.ravel() for p in game.nominal.payoffs], axis=0)
        cost = np.r_[-welfare, np.zeros(n_p)]
    epi = []
    for i, w in enumerate(worst):
        rows = np.zeros((w.shape[0], n_j + n_p))
        rows[:, :n_j] = -w
        rows[:, n_j + i] = 1.0  # t_i <= w_k . mu
        epi.append(rows)
    a_ub = np.vstack([np.c_[-obey, np.zeros((obey.shape[0], n_p))], *epi])
    a_eq = np.r_[np.ones(n_j), np.zeros(n_p)][None, :]
    bounds = [(0.0, None)] * n_j + [(None, None)] * n_p
    res = linprog(
        cost,
        A_ub=a_ub,
        b_ub=np.zeros(a_ub.shape[0]),
        A_eq=a_eq,
        b_eq=[1.0],
        bounds=bounds,
        method="highs",
    )
    feasible = res.status == 0
    if feasible:
        mu = res.x[:n_j]
    elif res.status == 2:  # infeasible: the distribution with the least largest violation
        # Variables: mu (J), eps; minimise eps s.t. -g . mu <= eps for every obedience row.
        relax = linprog(
            np.r_[np.zeros(n_j), 1.0],
            A_ub=np.c_[-obey, -np.ones(obey.shape[0])],
            b_ub=np.zeros(obey.shape[0]),
            A_eq=np.r_[np.ones(n_j), 0.0][None, :],
            b_eq=[1.0],
            bounds=[(0.0, None)] * n_j + [(None, None)],
            method="highs",
        )
        if relax.status != 0:  # pragma: no cover - bounded feasible LP
            raise RuntimeError(f"robust CE relaxation LP failed: {relax.message}")
        mu = relax.x[:n_j]
    else:  # pragma: no cover - the LP is bounded (mu in the simplex)
        raise RuntimeError(f"robust correlated equilibrium LP failed: {res.message}")
    mu = np.clip(mu, 0.0, None)
    mu = (mu / mu.sum()).reshape(game.shape)
    flat = mu.ravel()
    values = np.array([float(np.min(w @ flat)) for w in worst])
    nominal = np.array([float(p.ravel() @ flat) for p in game.nominal.payoffs])
    return RobustCorrelatedResult(
        mu, values, nominal, robust_ce_gap(game, mu), bool(feasible), objective
    )
