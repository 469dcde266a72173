"""The maximin linear programme ``max_x min_k x^T v_k`` over the simplex, and its dual.

This one small LP is the inner loop of every robust solver here: a robust
best response against a hull (rows ``v_k``: the player's deviation payoffs
under each vertex), the row value of a zero-sum game (rows: the columns),
and robust zero-sum backups. It is solved with HiGHS through ``highspy``
(one reused solver object, the model passed as arrays), which costs about
a quarter of going through ``scipy.optimize.linprog``'s input checks;
one or two rows have closed forms.

:func:`minimax_mixture` is the dual side, ``min_z max_a (z^T V)_a`` over
the simplex of row weights, solved as its own primal LP so the weights are
a primal solution to HiGHS's accuracy. By LP duality both have one value.
"""

from __future__ import annotations

import highspy
import numpy as np

from robust_marl.games.matrix_game import FloatArray

__all__ = ["maximin", "minimax_mixture"]

_INF = highspy.kHighsInf
_SOLVER: highspy.Highs | None = None


def _solver() -> highspy.Highs:
    global _SOLVER
    if _SOLVER is None:
        _SOLVER = highspy.Highs()
        _SOLVER.setOptionValue("output_flag", False)
    return _SOLVER


def _simplex_lp(rows: FloatArray, sign: float) -> tuple[FloatArray, float]:
    """``max_x min_k sign * (rows x)_k`` ... written as: optimise t over (x in simplex, t).

    ``sign=+1``: maximise t s.t. ``t <= rows_k . x``; ``sign=-1``: minimise t
    s.t. ``t >= rows_k . x``. Returns ``(x, t)``.
    """
    k, m = rows.shape
    lp = highspy.HighsLp()
    lp.num_col_ = m + 1
    lp.num_row_ = k + 1
    lp.col_cost_ = np.r_[np.zeros(m), -sign]
    lp.col_lower_ = np.r_[np.zeros(m), -_INF]
    lp.col_upper_ = np.full(m + 1, _INF)
    # Rows: sign * (t - rows_k . x) <= 0, then sum x = 1.
    lp.row_lower_ = np.r_[np.full(k, -_INF), 1.0]
    lp.row_upper_ = np.r_[np.zeros(k), 1.0]
    a = np.zeros((k + 1, m + 1))
    a[:k, :m] = -sign * rows
    a[:k, m] = sign
    a[k, :m] = 1.0
    lp.a_matrix_.format_ = highspy.MatrixFormat.kRowwise
    lp.a_matrix_.start_ = np.arange(0, a.size + 1, m + 1, dtype=np.int32)
    lp.a_matrix_.index_ = np.tile(np.arange(m + 1, dtype=np.int32), k + 1)
    lp.a_matrix_.value_ = a.ravel()
    h = _solver()
    h.passModel(lp)
    h.run()
    if h.getModelStatus() != highspy.HighsModelStatus.kOptimal:  # pragma: no cover
        raise RuntimeError(f"maximin LP failed: {h.modelStatusToString(h.getModelStatus())}")
    sol = np.array(h.getSolution().col_value)
    x = np.clip(sol[:m], 0.0, None)
    return x / x.sum(), float(sol[m])


def _two_rows(vectors: FloatArray) -> tuple[FloatArray, float]:
    """Closed form for two rows: a pure action, or a two-action mix on which both rows are equal."""
    c1, c2 = vectors
    m = c1.size
    pure = np.minimum(c1, c2)
    a = int(np.argmax(pure))
    best_x, best_v = np.eye(m)[a], float(pure[a])
    d = c1 - c2
    pos, neg = np.flatnonzero(d > 0), np.flatnonzero(d < 0)
    if pos.size and neg.size:
        da, db = d[pos][:, None], d[neg][None, :]
        p = -db / (da - db)
        vals = p * c1[pos][:, None] + (1 - p) * c1[neg][None, :]
        i, j = np.unravel_index(int(np.argmax(vals)), vals.shape)
        if vals[i, j] > best_v:
            best_v = float(vals[i, j])
            best_x = np.zeros(m)
            best_x[pos[i]], best_x[neg[j]] = p[i, j], 1 - p[i, j]
    return best_x, best_v


def maximin(vectors: FloatArray) -> tuple[FloatArray, float]:
    """``max_x min_k x^T vectors[k]`` over the simplex: a maximin strategy and the value.

    ``vectors`` has shape ``(K, m)``. Closed forms for one or two rows, else
    the LP; the value returned is recomputed from the (clipped, renormalised)
    strategy, so it is attained by it.
    """
    if vectors.shape[0] == 1:
        a = int(np.argmax(vectors[0]))
        return np.eye(vectors.shape[1])[a], float(vectors[0, a])
    if vectors.shape[0] == 2:
        return _two_rows(vectors)
    x, _ = _simplex_lp(vectors, 1.0)
    return x, float(np.min(vectors @ x))


def minimax_mixture(vectors: FloatArray) -> tuple[FloatArray, float]:
    """``min_z max_a (z^T vectors)_a`` over the simplex of row weights: the weights and value.

    The value returned is recomputed from the weights, so it bounds the
    maximin value from above for any weights (weak duality) and equals it at
    the optimum.
    """
    if vectors.shape[0] == 1:
        return np.ones(1), float(vectors[0].max())
    if vectors.shape[0] == 2:
        return _two_row_mixture(vectors)
    z, _ = _simplex_lp(vectors.T, -1.0)
    return z, float(np.max(z @ vectors))


def _two_row_mixture(vectors: FloatArray) -> tuple[FloatArray, float]:
    """Closed form for two rows: ``f(t) = max_a (t v_1 + (1 - t) v_2)_a`` is convex and
    piecewise linear in ``t``, so its minimum over [0, 1] is at an end or where two lines cross."""
    v1, v2 = vectors
    slope = v1 - v2
    da = slope[:, None] - slope[None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        cross = (v2[None, :] - v2[:, None]) / da
    ts = np.r_[0.0, 1.0, cross[np.isfinite(cross) & (cross > 0.0) & (cross < 1.0)]]
    vals = np.max(ts[:, None] * v1[None, :] + (1.0 - ts[:, None]) * v2[None, :], axis=1)
    t = float(ts[int(np.argmin(vals))])
    z = np.array([t, 1.0 - t])
    return z, float(np.max(z @ vectors))
