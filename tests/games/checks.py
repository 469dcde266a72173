"""Independent optimisers the robust-game tests check the library against (scipy's LP
and SLSQP, none of the library's own solvers)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.optimize import linprog, minimize


def hull_maxmin(vecs: np.ndarray) -> float:
    """``max_x min_k vecs[k] @ x`` over the simplex, as one LP over ``(x, t)``:
    max t subject to t <= vecs[k] @ x for every row k."""
    k, m = vecs.shape
    res = linprog(
        np.r_[np.zeros(m), -1.0],
        A_ub=np.c_[-vecs, np.ones(k)],
        b_ub=np.zeros(k),
        A_eq=np.r_[np.ones(m), 0.0][None],
        b_eq=[1.0],
        bounds=[(0, None)] * m + [(None, None)],
        method="highs",
    )
    return float(-res.fun)


def ball_max(c: np.ndarray, lam: float) -> float:
    """``max_x c @ x - lam * |x|`` over the simplex, by SLSQP from the centre and every
    vertex (the objective is concave, the starts guard against a poor stop)."""
    m = c.size
    best = -np.inf
    for start in [np.full(m, 1.0 / m), *np.eye(m)]:
        res = minimize(
            lambda x: -(float(c @ x) - lam * float(np.linalg.norm(x))),
            start,
            method="SLSQP",
            bounds=[(0, 1)] * m,
            constraints=[{"type": "eq", "fun": lambda x: x.sum() - 1.0}],
            options={"ftol": 1e-14, "maxiter": 500},
        )
        best = max(best, -float(res.fun))
    return best


def same_profile(a: Sequence[np.ndarray], b: Sequence[np.ndarray], atol: float) -> bool:
    """Whether two strategy profiles agree, player by player, within ``atol``."""
    return all(np.allclose(s, t, atol=atol) for s, t in zip(a, b, strict=True))
