"""Robust Nash equilibria of two-player robust games (:func:`solve_robust_nash`).

The game, worst cases, robust best responses and the robust Nash gap are
defined in :mod:`robust_marl.games.robust_game`.

:func:`solve_robust_nash` (two players) uses the equivalence (for convex
compact sets) between a robust equilibrium and a profile ``(x, y)`` together
with nature's choices ``R_1*, R_2*`` such that ``R_i*`` minimises player i's
expected payoff at ``(x, y)`` and ``(x, y)`` is a Nash equilibrium of the
bimatrix game ``(R_1*, R_2*)`` (a saddle point of the bilinear
``x^T R y`` over strategies times the set). Method:

1. all sets boxes: exact reduction to the Nash equilibria of the game of
   lower bounds (every extreme equilibrium, via :func:`solve_nash`);
2. otherwise, every pure robust equilibrium is found by enumeration (at a
   pure profile worst cases are entry-wise); then candidates are the Nash equilibria of the bimatrix games made
   of representative points (hull vertices, box lower corners, ball centres
   and uniformly shifted centres); each candidate is refined by an
   active-set Newton method on the square system of first-order conditions
   on its supports (hull: indifference over own support against nature's
   mixture, nature's indifference over its active vertices; ball: the
   stationarity conditions of the norm-penalised payoff);
3. if no candidate refines to an equilibrium: for hull/box sets Gambit's
   logit tracing on the equivalent four-player game with a nature player per
   agent (each nature the zero-sum opponent of its agent, choosing a vertex);
   for ball sets, in turn until one succeeds: the exact enumeration of the
   equilibria with one pure player (a ball player's robust best response is
   unique), a continuation in the radius from the nominal equilibria with
   step halving, and refinement from starts uniform on every support (see
   the section on ball sets below for why these reach every equilibrium the
   tests know of).

The game is first divided by its payoff scale (the largest absolute
payoff), so every threshold is relative to it.

Every equilibrium reported has its robust Nash gap recomputed
independently by :func:`robust_nash_gap`; the result says whether it is
within ``tol``.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from itertools import combinations, product

import numpy as np
from numpy.typing import ArrayLike

from robust_marl.games import gambit_api
from robust_marl.games.matrix_game import FloatArray, MatrixGame
from robust_marl.games.nash import Selection, select_equilibrium, solve_nash
from robust_marl.games.payoff_sets import BallSet, BoxSet, HullSet, UncertaintySet
from robust_marl.games.robust_game import (
    RobustEquilibrium,
    RobustMatrixGame,
    RobustNashResult,
    ball_best_response,
    centroid_payoffs,
    equilibrium_record,
    nature_choice,
    payoff_scale,
    pure_worst_payoffs,
    rescaled,
    robust_best_response,
    robust_nash_gap,
    scaled_result,
)
from robust_marl.games.robust_n_player import solve_robust_nash_n_player
from robust_marl.games.support_system import (
    solve_support_system,
    support_start,
    unpack_supports,
)

__all__ = ["follow_robust_equilibrium", "solve_robust_nash"]


def _pure_robust_equilibria(game: RobustMatrixGame) -> list[RobustEquilibrium]:
    """Every pure robust equilibrium of a two-player robust game, by enumeration.

    At a pure profile each player's worst case is entry-wise (hull: min over
    vertices; box: lower bound; ball: centre minus radius); a pure profile is an
    equilibrium when that is at least the robust best-response value against the
    other's pure action (mixed deviations included).
    """
    m, n = game.shape
    eye_m, eye_n = np.eye(m), np.eye(n)
    worst = pure_worst_payoffs(game)
    tol = 1e-12 * payoff_scale(game)
    # The best pure deviation bounds a robust best-response value from below, so only cells
    # that are pure equilibria of the entry-wise worst-case game need the exact LP values.
    cand = (worst[0] >= worst[0].max(axis=0, keepdims=True) - tol) & (
        worst[1] >= worst[1].max(axis=1, keepdims=True) - tol
    )
    br0 = np.full(n, np.inf)
    br1 = np.full(m, np.inf)
    for b in np.flatnonzero(cand.any(axis=0)):
        br0[b] = robust_best_response(game, 0, (eye_m[0], eye_n[b]))[1]
    for a in np.flatnonzero(cand.any(axis=1)):
        br1[a] = robust_best_response(game, 1, (eye_m[a], eye_n[0]))[1]
    gap0, gap1 = br0[None, :] - worst[0], br1[:, None] - worst[1]
    ok = (gap0 <= tol) & (gap1 <= tol)
    # Values and gaps are known from the enumeration itself.
    return [
        RobustEquilibrium(
            (eye_m[a], eye_n[b]),
            np.array([worst[0][a, b], worst[1][a, b]]),
            (),
            float(max(0.0, gap0[a, b], gap1[a, b])),
        )
        for a, b in zip(*np.nonzero(ok), strict=True)
    ]


# ---------------------------------------------------------------------------
# Refinement: active-set Newton on the first-order conditions (two players)


@dataclass
class _View:
    """One player's data with its own action on axis 0 (payoff matrices ``own x other``)."""

    set_shape: str  # "hull" | "box" | "ball"
    mats: FloatArray  # (K, m_own, m_other); box: lower; ball: centre
    radius: float


def _views(game: RobustMatrixGame) -> list[_View]:
    out = []
    for i, s in enumerate(game.sets):
        t = (lambda a: a) if i == 0 else (lambda a: np.swapaxes(a, -1, -2))
        if isinstance(s, HullSet):
            out.append(_View("hull", t(s.vertices), 0.0))
        elif isinstance(s, BoxSet):
            out.append(_View("box", t(s.lower)[None], 0.0))
        else:
            out.append(_View("ball", t(s.center)[None], s.radius))
    return out


def _gap_bound(
    views: list[_View], prof: list[FloatArray], zs: list[FloatArray], active: list[list[int]]
) -> float:
    """An upper bound on the robust Nash gap without an LP (cheap screening).

    Hull: for any nature weights ``z``, the best-response value is at most
    ``max_a (z^T c)_a`` (weak duality), here with Newton's weights. Box and
    ball: the exact gap (a pure best response; the closed-form ball response).
    """
    bound = 0.0
    for i, v in enumerate(views):
        own, other = prof[i], prof[1 - i]
        if v.set_shape == "hull":
            devs = v.mats @ other  # (K, m_own)
            z = np.zeros(devs.shape[0])
            z[active[i]] = np.clip(zs[i], 0.0, None)
            if z.sum() <= 0:
                return np.inf
            best = float((z / z.sum() @ devs).max())
            bound = max(bound, best - float((devs @ own).min()))
        elif v.set_shape == "box":
            dev = v.mats[0] @ other
            bound = max(bound, float(dev.max() - dev @ own))
        else:
            c = v.mats[0] @ other
            lam = v.radius * float(np.linalg.norm(other))
            x = ball_best_response(c, lam)
            best = float(c @ x - lam * np.linalg.norm(x))
            bound = max(bound, best - float(c @ own - lam * np.linalg.norm(own)))
    return bound


def _pure_deviation_gap(views: list[_View], prof: Sequence[FloatArray]) -> float:
    """A lower bound on the robust Nash gap without an LP: pure deviations only (ordering)."""
    gap = 0.0
    for i, v in enumerate(views):
        own, other = prof[i], prof[1 - i]
        if v.set_shape == "ball":
            c = v.mats[0] @ other
            lam = v.radius * float(np.linalg.norm(other))
            worst = float(c @ own - lam * np.linalg.norm(own))
            gap = max(gap, float((c - lam).max()) - worst)
            continue
        devs = v.mats @ other
        gap = max(gap, float(devs.min(axis=0).max() - (devs @ own).min()))
    return gap


def _refine(
    game: RobustMatrixGame,
    views: list[_View],
    start: Sequence[FloatArray],
    tol: float,
    max_rounds: int = 12,
) -> RobustEquilibrium | None:
    """Active-set Newton refinement of a start profile; ``None`` if it does not reach ``tol``."""
    strat = [np.asarray(s, dtype=np.float64) for s in start]
    scale = payoff_scale(game)
    eps = 1e-9
    supp = [[int(a) for a in np.flatnonzero(s > eps)] for s in strat]
    # Nature's active vertices and initial mixture.
    active: list[list[int]] = []
    zinit: list[FloatArray] = []
    for i, v in enumerate(views):
        if v.set_shape == "hull":
            vals = np.einsum("kab,a,b->k", v.mats, strat[i], strat[1 - i])
            act = [int(k) for k in np.flatnonzero(vals <= vals.min() + 1e-6 * scale)]
            active.append(act)
            zinit.append(np.full(len(act), 1.0 / len(act)))
        else:
            active.append([0])
            zinit.append(np.ones(1))
    for _ in range(max_rounds):
        sol = _newton(views, strat, supp, active, zinit)
        if sol is None:
            return None
        strat, zs, extras = sol
        clipped = [np.clip(s, 0, None) / np.clip(s, 0, None).sum() for s in strat]
        if all(np.all(s >= -1e-10) for s in strat) and (
            _gap_bound(views, clipped, zs, active) <= tol * scale
        ):
            eq = equilibrium_record(game, clipped)  # the exact gap, by the definition's LPs
            if eq.gap <= tol * scale:
                return eq
        changed = False
        for i, v in enumerate(views):
            own, other = strat[i], strat[1 - i]
            # Drop negative probabilities / nature weights.
            neg = [a for a in supp[i] if own[a] < -1e-12]
            if neg:
                supp[i] = [a for a in supp[i] if a != min(neg, key=lambda a: own[a])]
                changed = True
            if v.set_shape == "hull":
                z = zs[i]
                mix = np.tensordot(z, v.mats[active[i]], axes=1)
                dev = mix @ other
                val = extras[i]
                per_k = np.einsum("kab,a,b->k", v.mats, own, other)
                off = [k for k in range(v.mats.shape[0]) if k not in active[i]]
                low = [k for k in off if per_k[k] < per_k[active[i]].min() - 1e-12]
                negz = [j for j, k in enumerate(active[i]) if z[j] < -1e-12]
                if negz and len(active[i]) > 1:
                    drop = active[i][min(negz, key=lambda j: z[j])]
                    active[i] = [k for k in active[i] if k != drop]
                    changed = True
                if low:
                    active[i].append(min(low, key=lambda k: per_k[k]))
                    changed = True
            elif v.set_shape == "box":
                dev = v.mats[0] @ other
                val = extras[i]
            else:
                dev = v.mats[0] @ other + extras[i]  # c + mu; off-support must be <= 0
                val = 0.0
            offa = [a for a in range(own.size) if a not in supp[i]]
            viol = [a for a in offa if dev[a] > val + 1e-12]
            if viol:
                supp[i].append(max(viol, key=lambda a: dev[a]))
                changed = True
            supp[i] = sorted(supp[i])
            active[i] = sorted(active[i])
        if not changed or any(len(s) == 0 for s in supp):
            return None
        zinit = [np.full(len(a), 1.0 / len(a)) for a in active]
    return None


def _newton(
    views: list[_View],
    strat: list[FloatArray],
    supp: list[list[int]],
    active: list[list[int]],
    zinit: list[FloatArray],
) -> tuple[list[FloatArray], list[FloatArray], list[float]] | None:
    """Solve the square first-order system on fixed supports with ``scipy.optimize.root``."""
    sizes = [len(s) for s in supp]
    if min(sizes) == 0:
        return None
    # Layout per player: own support probs, nature weights (hull), value(s).
    layout = []
    x0: list[float] = []
    for i, v in enumerate(views):
        own = support_start(strat[i], supp[i])
        other = strat[1 - i]
        x0 += list(own)
        if v.set_shape == "hull":
            z = zinit[i]
            mix = np.tensordot(z, v.mats[active[i]], axes=1)
            val = float(strat[i] @ mix @ other)
            x0 += [*z, val, val]
            layout.append((len(supp[i]), len(active[i]), 2))
        elif v.set_shape == "box":
            x0 += [float(strat[i] @ v.mats[0] @ other)]
            layout.append((len(supp[i]), 0, 1))
        else:
            c = v.mats[0] @ other
            val = float(strat[i] @ c - v.radius * np.linalg.norm(other) * np.linalg.norm(strat[i]))
            x0 += [-val]
            layout.append((len(supp[i]), 0, 1))

    def unpack(vec: np.ndarray) -> tuple[list[FloatArray], list[FloatArray], list[FloatArray]]:
        return unpack_supports(vec, layout, strat, supp)

    def residual(vec: np.ndarray) -> np.ndarray:
        full, zs, ex = unpack(vec)
        out: list[np.ndarray] = []
        for i, v in enumerate(views):
            own, other = full[i], full[1 - i]
            s = supp[i]
            if v.set_shape == "hull":
                mix = np.tensordot(zs[i], v.mats[active[i]], axes=1)
                out.append((mix @ other)[s] - ex[i][0])
                out.append(np.einsum("kab,a,b->k", v.mats[active[i]], own, other) - ex[i][1])
                out.append(np.array([own.sum() - 1.0, zs[i].sum() - 1.0]))
            elif v.set_shape == "box":
                out.append((v.mats[0] @ other)[s] - ex[i][0])
                out.append(np.array([own.sum() - 1.0]))
            else:
                lam = v.radius * np.linalg.norm(other)
                nrm = max(float(np.linalg.norm(own)), 1e-300)
                out.append((v.mats[0] @ other)[s] - lam * own[s] / nrm + ex[i][0])
                out.append(np.array([own.sum() - 1.0]))
        return np.concatenate(out)

    starts = np.cumsum([0] + [sum(lay) for lay in layout])

    def jacobian(vec: np.ndarray) -> np.ndarray:
        """Analytic Jacobian of ``residual`` (the system is bilinear, plus the ball's norm)."""
        full, zs, _ = unpack(vec)
        jac = np.zeros((vec.size, vec.size))
        row = 0
        for i, v in enumerate(views):
            own, other = full[i], full[1 - i]
            sa, sb = supp[i], supp[1 - i]
            ns, nz, _ = layout[i]
            p_own = starts[i]
            p_z, p_ex = p_own + ns, p_own + ns + nz
            p_other = starts[1 - i]
            cols_other = p_other + np.arange(len(sb))
            if v.set_shape == "hull":
                mats = v.mats[active[i]]  # (T, m_own, m_other)
                mix = np.tensordot(zs[i], mats, axes=1)
                r1 = row + np.arange(ns)
                jac[np.ix_(r1, p_z + np.arange(nz))] = (mats @ other)[:, sa].T
                jac[np.ix_(r1, cols_other)] = mix[np.ix_(sa, sb)]
                jac[r1, p_ex] = -1.0
                r2 = row + ns + np.arange(nz)
                jac[np.ix_(r2, p_own + np.arange(ns))] = (mats @ other)[:, sa]
                jac[np.ix_(r2, cols_other)] = np.einsum("a,kab->kb", own, mats)[:, sb]
                jac[r2, p_ex + 1] = -1.0
                jac[row + ns + nz, p_own : p_own + ns] = 1.0
                jac[row + ns + nz + 1, p_z : p_z + nz] = 1.0
                row += ns + nz + 2
                continue
            r1 = row + np.arange(ns)
            if v.set_shape == "box":
                jac[np.ix_(r1, cols_other)] = v.mats[0][np.ix_(sa, sb)]
                jac[r1, p_ex] = -1.0
            else:
                n_other = max(float(np.linalg.norm(other)), 1e-300)
                n_own = max(float(np.linalg.norm(own)), 1e-300)
                lam = v.radius * n_other
                o = own[sa]
                jac[np.ix_(r1, p_own + np.arange(ns))] = -lam * (
                    np.eye(ns) / n_own - np.outer(o, o) / n_own**3
                )
                jac[np.ix_(r1, cols_other)] = v.mats[0][np.ix_(sa, sb)] - v.radius * np.outer(
                    o / n_own, other[sb] / n_other
                )
                jac[r1, p_ex] = 1.0
            jac[row + ns, p_own : p_own + ns] = 1.0
            row += ns + 1
        return jac

    return solve_support_system(residual, x0, layout, strat, supp, jacobian)


def _start_games(game: RobustMatrixGame, limit: int = 6) -> Iterator[MatrixGame]:
    """Bimatrix games whose equilibria seed the refinement, cheapest guesses first.

    A robust equilibrium is a Nash equilibrium of the game of nature's
    choices, so games of points of the sets are natural guesses: the centroids
    (hull: mean vertex; box: lower corner; ball: centre), the nominal game,
    then every pair of representative points.
    """
    centroid = centroid_payoffs(game)
    yield MatrixGame(centroid)
    yield game.nominal
    reps = [_representatives(s, limit) for s in game.sets]
    for ra, rb in product(*reps):
        yield MatrixGame([ra, rb])


def _representatives(s: UncertaintySet, limit: int = 6) -> list[FloatArray]:
    if isinstance(s, HullSet):
        return [v for v in s.vertices[:limit]]
    if isinstance(s, BoxSet):
        return [s.lower]
    return [s.center, s.center - s.radius / np.sqrt(s.center.size)]


def _nature_game_candidates(game: RobustMatrixGame) -> list[list[FloatArray]]:
    """Gambit logit tracing on the four-player game: agents 1, 2 and a vertex-choosing nature each."""
    verts = []
    for s in game.sets:
        verts.append(s.vertices if isinstance(s, HullSet) else s.lower[None])  # type: ignore[union-attr]
    a, b = verts
    ka, kb = a.shape[0], b.shape[0]
    p1 = np.broadcast_to(np.transpose(a, (1, 2, 0))[:, :, :, None], (*game.shape, ka, kb))
    p2 = np.broadcast_to(np.transpose(b, (1, 2, 0))[:, :, None, :], (*game.shape, ka, kb))
    g = gambit_api.game_from_arrays(np.array(p1), np.array(p2), -np.array(p1), -np.array(p2))
    return [
        gambit_api.profile_arrays(g, eq)[:2]
        for eq in gambit_api.logit_equilibria(g, maxregret=1e-10)
    ]


def solve_robust_nash(
    game: RobustMatrixGame,
    selection: Selection = "first",
    tol: float = 1e-9,
    tie_tol: float = 1e-9,
    find_all: bool = False,
    with_nature: bool = True,
) -> RobustNashResult:
    """Robust Nash equilibria of a robust game (method in the module docstring).

    Two players use the method above; three or more go to
    :func:`~robust_marl.games.robust_n_player.solve_robust_nash_n_player`.
    The game is solved as its copy divided by
    :func:`~robust_marl.games.robust_game.payoff_scale`, so every threshold
    inside is relative and a game and any positive multiple of it get the same
    verdict and the same strategies (up to rounding); values, gaps and
    nature's arrays are reported in the game's own units.

    Args:
        game: the robust game (any mix of hull, box and ball sets).
        selection: ``"first"``, ``"welfare"`` (on worst-case values) or a callable.
        tol: accept an equilibrium when its robust Nash gap is at most
            ``tol * payoff_scale(game)`` (the largest absolute payoff of the
            nominal game and the sets): a relative tolerance.
        tie_tol: tolerance for ties in the welfare selection, in payoff units.
        find_all: refine every candidate instead of stopping at the first
            robust equilibrium (box-only games always return all extreme
            equilibria of the lower-bound game). Without it, when pure robust
            equilibria exist (found exactly by enumeration) the selection is
            among them.
        with_nature: compute nature's worst-case payoff arrays for the
            selected equilibrium (an LP for hull sets); other equilibria in
            the result carry an empty ``nature`` tuple.

    Returns:
        A :class:`RobustNashResult`; ``converged`` is false if no profile met
        ``tol``, in which case the profile with the smallest gap is returned.
    """
    if not isinstance(game, RobustMatrixGame):
        raise ValueError(f"solve_robust_nash needs a RobustMatrixGame, got {type(game).__name__}")
    if game.n_players != 2:
        return solve_robust_nash_n_player(game, selection, tol, tie_tol, find_all, with_nature)
    scale = payoff_scale(game)
    unit = game if scale == 1.0 else rescaled(game, 1.0 / scale)
    res = _solve_unit(unit, selection, tol, tie_tol / scale, find_all, with_nature)
    return res if scale == 1.0 else scaled_result(res, scale)


def follow_robust_equilibrium(
    game: RobustMatrixGame, start: Sequence[ArrayLike], tol: float = 1e-9
) -> RobustEquilibrium | None:
    """The robust equilibrium that Newton refinement reaches from ``start``, or ``None``.

    For a sequence of nearby games (the stage games of successive value
    iteration sweeps) this follows one equilibrium as it moves, where a fresh
    :func:`solve_robust_nash` may pick another one each time and make the
    iteration cycle. Two players; ``tol`` is relative, as in
    :func:`solve_robust_nash`. The returned record has no nature arrays.
    """
    if game.n_players != 2:
        return None
    scale = payoff_scale(game)
    unit = game if scale == 1.0 else rescaled(game, 1.0 / scale)
    prof = [np.asarray(p, dtype=np.float64) for p in start]
    ref = _refine(unit, _views(unit), prof, tol)
    if ref is None:
        return None
    return RobustEquilibrium(ref.strategies, ref.values * scale, (), ref.gap * scale)


def _solve_unit(
    game: RobustMatrixGame,
    selection: Selection,
    tol: float,
    tie_tol: float,
    find_all: bool,
    with_nature: bool,
) -> RobustNashResult:
    """:func:`solve_robust_nash` on a game whose payoff scale is 1 (absolute thresholds)."""
    if all(isinstance(s, BoxSet) for s in game.sets):
        lower = MatrixGame([s.lower for s in game.sets])  # type: ignore[union-attr]
        nres = solve_nash(lower, method="enummixed" if min(game.shape) <= 8 else "lcp")
        eqs = [equilibrium_record(game, e.strategies) for e in nres.equilibria]
        return _finish(eqs, "box_lower_bound", selection, tie_tol, tol, game, with_nature)

    views = _views(game)
    found = _pure_robust_equilibria(game)
    if found and not find_all:
        return _finish(found, "pure_enumeration", selection, tie_tol, tol, game, with_nature)
    method = "vertex_games+newton"
    tried: list[tuple[float, list[FloatArray]]] = []

    def consider(st: list[FloatArray]) -> None:
        gap = robust_nash_gap(game, st)
        if gap <= tol:
            found.append(equilibrium_record(game, st))
            return
        tried.append((gap, st))
        ref = _refine(game, views, st, tol)
        if ref is not None:
            found.append(ref)

    # Start games in order, solved only while no equilibrium is found: the centroid of
    # each set, the nominal game, then pairs of representative points. Within a game,
    # the candidates closest to equilibrium (pure deviations only, no LP) go first.
    for sub in _start_games(game):
        nash_eqs = solve_nash(sub, method="enummixed" if min(game.shape) <= 6 else "lcp").equilibria
        starts = sorted(
            (list(e.strategies) for e in nash_eqs), key=lambda st: _pure_deviation_gap(views, st)
        )
        for st in starts:
            if max(int(np.count_nonzero(p > 1e-12)) for p in st) == 1 and found:
                continue  # pure candidates are already covered by the enumeration
            consider(st)
            if found and not find_all:
                break
        if found and not find_all:
            break
    if not found and all(isinstance(s, HullSet | BoxSet) for s in game.sets):
        method = "nature_game_logit+newton"
        for st in _nature_game_candidates(game):
            consider(st)
    elif not found:
        for name, search in (
            ("one_pure_side", _one_pure_side),
            ("radius_continuation+newton", _continuation),
            ("response_starts+newton", _response_starts),
            ("support_enumeration+newton", _support_pairs),
        ):
            method = name
            found = search(game, views, tol, tried)
            if found:
                break
    if not found:
        best = equilibrium_record(game, min(tried, key=lambda t: t[0])[1])
        if with_nature:
            best = RobustEquilibrium(
                best.strategies, best.values, nature_choice(game, best.strategies), best.gap
            )
        return RobustNashResult((best,), best, method, False)
    return _finish(found, method, selection, tie_tol, tol, game, with_nature)


# ---------------------------------------------------------------------------
# Ball sets: searches for when no start game's equilibrium refines
#
# A ball player's robust best response is unique whenever its radius and the other's
# strategy are non-zero (``c^T x - lam ||x||`` is strictly concave on the simplex: no
# direction inside it is parallel to ``x``), and continuous in the other's strategy.
# So the searches below are (1) an exact enumeration of the equilibria in which one
# player is pure, and then Newton refinement from starts that reach every support:
# (2) the nominal equilibria followed as the radii grow, with step halving, (3) one
# player uniform on each support, the other its best response, (4) both players
# uniform on each pair of supports. Each candidate is accepted only on its robust
# Nash gap from the definitions, so a returned profile is certified whichever search
# found it; a second-order-cone formulation was not used because the equilibrium
# problem is not convex (only each best response is), so it would still need starts.

_Tried = list[tuple[float, list[FloatArray]]]


def _one_pure_side(
    game: RobustMatrixGame, views: list[_View], tol: float, tried: _Tried
) -> list[RobustEquilibrium]:
    """Every equilibrium where one player is pure, when the other's response is unique.

    With player p on pure action a, the other player's only candidate is its
    robust best response to a (unique for a ball, see above); the pair is an
    equilibrium exactly when a is in turn a robust best response to it. For
    hull and box responders this still yields candidates, not all of them.
    """
    out: list[RobustEquilibrium] = []
    for p in (0, 1):
        for a in range(game.shape[p]):
            prof = [np.full(k, 1.0 / k) for k in game.shape]
            prof[p] = np.eye(game.shape[p])[a]
            prof[1 - p] = robust_best_response(game, 1 - p, prof)[0]
            gap = robust_nash_gap(game, prof)
            if gap <= tol:
                out.append(equilibrium_record(game, prof))
            else:
                tried.append((gap, prof))
    return out


def _continuation(
    game: RobustMatrixGame, views: list[_View], tol: float, tried: _Tried
) -> list[RobustEquilibrium]:
    """Follow each nominal equilibrium while every ball radius grows from 0 to its value.

    Each step refines the last equilibrium in the game with the radii times
    ``theta``; a failed step is retried from the last good ``theta`` at half
    the step (down to 1/512), a good one lengthens the next step by half.
    """
    out: list[RobustEquilibrium] = []
    for e in solve_nash(game.nominal).equilibria:
        strat = list(e.strategies)
        good, step = 0.0, 0.1
        while good < 1.0 and step >= 1.0 / 512:
            theta = min(1.0, good + step)
            sets = [
                BallSet(s.center, theta * s.radius) if isinstance(s, BallSet) else s
                for s in game.sets
            ]
            sub = RobustMatrixGame(game.nominal, sets, require_nominal=False)
            ref = _refine(sub, _views(sub), strat, tol)
            if ref is None:
                step /= 2.0
                continue
            strat, good, step = list(ref.strategies), theta, step * 1.5
        gap = robust_nash_gap(game, strat)
        if good >= 1.0 and gap <= tol:
            out.append(equilibrium_record(game, strat))
            break
        tried.append((gap, strat))
    return out


def _supports(n: int) -> list[tuple[int, ...]]:
    """Every non-empty subset of ``range(n)``, smallest first."""
    return [c for k in range(1, n + 1) for c in combinations(range(n), k)]


def _uniform(n: int, support: tuple[int, ...]) -> FloatArray:
    x = np.zeros(n)
    x[list(support)] = 1.0 / len(support)
    return x


def _response_starts(
    game: RobustMatrixGame, views: list[_View], tol: float, tried: _Tried
) -> list[RobustEquilibrium]:
    """Refine from one player uniform on each of its supports and the other's best response."""
    for p in (0, 1):
        for supp in _supports(game.shape[p]):
            prof = [np.full(k, 1.0 / k) for k in game.shape]
            prof[p] = _uniform(game.shape[p], supp)
            prof[1 - p] = robust_best_response(game, 1 - p, prof)[0]
            ref = _refine(game, views, prof, tol)
            if ref is not None:
                return [ref]
    return []


def _support_pairs(
    game: RobustMatrixGame, views: list[_View], tol: float, tried: _Tried
) -> list[RobustEquilibrium]:
    """Refine from both players uniform on every pair of supports (smallest total first)."""
    pairs = sorted(
        product(_supports(game.shape[0]), _supports(game.shape[1])),
        key=lambda st: (len(st[0]) + len(st[1]), abs(len(st[0]) - len(st[1]))),
    )
    for sa, sb in pairs:
        prof = [_uniform(game.shape[0], sa), _uniform(game.shape[1], sb)]
        ref = _refine(game, views, prof, tol)
        if ref is not None:
            return [ref]
    return []


def _finish(
    eqs: list[RobustEquilibrium],
    method: str,
    selection: Selection,
    tie_tol: float,
    atol: float,
    game: RobustMatrixGame,
    with_nature: bool,
) -> RobustNashResult:
    uniq: list[RobustEquilibrium] = []
    flats: list[np.ndarray] = []
    for e in eqs:
        f = np.concatenate(e.strategies)
        if not flats or np.min(np.max(np.abs(np.stack(flats) - f), axis=1)) > 1e-7:
            uniq.append(e)
            flats.append(f)
    ok = [e for e in uniq if e.gap <= atol]
    pool = ok if ok else sorted(uniq, key=lambda e: e.gap)[:1]
    idx = select_equilibrium(pool, selection, tie_tol)  # type: ignore[arg-type]
    if with_nature:
        sel = pool[idx]
        pool[idx] = RobustEquilibrium(
            sel.strategies, sel.values, nature_choice(game, sel.strategies), sel.gap
        )
    return RobustNashResult(tuple(pool), pool[idx], method, bool(ok))
