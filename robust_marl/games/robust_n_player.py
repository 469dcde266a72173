"""Robust Nash equilibria of small N-player robust games (3 players with 2-3 actions, say).

:func:`solve_robust_nash_n_player` works for any number of players and any
mix of hull, box and ball sets; its cost grows with the number of joint
actions, so it is meant for small games. Method:

1. **Pure profiles**, by enumeration (exact). At a pure profile a player's
   worst case is entry-wise (hull: the least vertex entry; box: the lower
   bound; ball: centre minus radius, since the joint distribution has norm
   one); the profile is a robust equilibrium when that is at least the
   player's robust best-response value against the others' pure actions
   (mixed deviations included).
2. **The nature game** (hull and box sets): a finite game with 2N players,
   the N agents and one nature per agent who picks a vertex of that agent's
   set (a box has one: its lower corner) and is paid minus the agent's
   payoff. Its Nash equilibria are the robust equilibria: an agent's payoff
   is linear in nature's mixture, so the pair (agent, nature) is at a saddle
   point of ``x^T C z`` and the agent's strategy is max-min, i.e. a robust
   best response. Gambit's logit tracing finds one, approximately.
3. **Refinement**: each candidate (the nature game's, the nominal game's
   equilibria, and for ball sets the nominal equilibria followed as the
   radii grow from 0) is polished by Newton's method (``scipy.optimize.root``)
   on the first-order conditions on its supports, with an active-set update
   of supports and nature's active vertices between solves: hull, the
   player is indifferent on its support under nature's mixture, and nature
   between its active vertices; box, indifference under the lower corner;
   ball, ``c_a - lam x_a / ||x|| = v`` on the support with
   ``lam = radius * prod_{j != i} ||x_j||``. For ball sets, when no start
   refines, every profile uniform on one support per player is tried as a
   start (feasible for these sizes; the nominal path can stall at a fold).

Every equilibrium returned carries its robust Nash gap, recomputed by
:func:`~robust_marl.games.robust_game.robust_nash_gap` from the definitions;
``converged`` says whether the selected one is within ``tol``.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from itertools import combinations, product

import numpy as np

from robust_marl.games import gambit_api
from robust_marl.games.equilibria import dedupe_equilibria
from robust_marl.games.matrix_game import FloatArray, deviation_payoffs
from robust_marl.games.nash import Selection, select_equilibrium
from robust_marl.games.payoff_sets import BallSet, BoxSet, HullSet
from robust_marl.games.robust_game import (
    RobustEquilibrium,
    RobustMatrixGame,
    RobustNashResult,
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
from robust_marl.games.support_system import (
    solve_support_system,
    support_start,
    unpack_supports,
)

__all__ = ["pure_robust_equilibria", "solve_robust_nash_n_player"]

_START_REGRET = 1e-6


def pure_robust_equilibria(game: RobustMatrixGame, tol: float = 1e-12) -> list[RobustEquilibrium]:
    """Every pure robust Nash equilibrium, by enumeration (see the module docstring)."""
    shape = game.shape
    worst = pure_worst_payoffs(game)
    eyes = [np.eye(n) for n in shape]
    ok = np.ones(shape, dtype=bool)
    atol = tol * payoff_scale(game)
    for i in range(game.n_players):
        # Robust best-response value against every pure profile of the others.
        br = np.zeros(shape)
        others = [range(n) if j != i else range(1) for j, n in enumerate(shape)]
        for idx in product(*others):
            prof = [eyes[j][a] for j, a in enumerate(idx)]
            value = robust_best_response(game, i, prof)[1]
            sl = tuple(slice(None) if j == i else a for j, a in enumerate(idx))
            br[sl] = value
        ok &= worst[i] >= br - atol
    return [
        equilibrium_record(game, [eyes[j][int(a)] for j, a in enumerate(idx)])
        for idx in zip(*np.nonzero(ok), strict=True)
    ]


def _nature_arrays(game: RobustMatrixGame) -> list[FloatArray]:
    """Per player, the arrays nature picks from: hull vertices, or the box's lower corner."""
    out = []
    for s in game.sets:
        if isinstance(s, HullSet):
            out.append(s.vertices)
        elif isinstance(s, BoxSet):
            out.append(s.lower[None])
        else:  # pragma: no cover - guarded by the caller
            raise ValueError("the nature game needs hull or box sets")
    return out


def _nature_game_starts(
    game: RobustMatrixGame,
) -> Iterator[tuple[str, list[FloatArray], list[FloatArray]]]:
    """Equilibria of the 2N-player nature game: (method, agents' strategies, natures').

    Gambit's iterated polymatrix approximation first (fast on these games),
    then logit tracing.
    """
    n = game.n_players
    arrays = _nature_arrays(game)
    sizes = [a.shape[0] for a in arrays]
    full = (*game.shape, *sizes)
    payoffs = []
    for i, verts in enumerate(arrays):
        # Agent i's payoff depends on the joint action and on its own nature's vertex only.
        moved = np.moveaxis(verts, 0, -1)  # (*shape, K_i)
        idx: list[slice | None] = [None] * n
        idx[i] = slice(None)
        payoffs.append(np.broadcast_to(moved[(..., *idx)], full))
    gbt = gambit_api.gambit()
    g = gambit_api.game_from_arrays(
        *[np.array(p) for p in payoffs], *[-np.array(p) for p in payoffs]
    )
    for name, solve in (
        ("nature_game_ipa", lambda gg: gambit_api.equilibria(gbt.nash.ipa_solve(gg))),
        ("nature_game_logit", lambda gg: gambit_api.logit_equilibria(gg, _START_REGRET)),
    ):
        for eq in solve(g)[:1]:
            strat = gambit_api.profile_arrays(g, eq)
            yield name, strat[:n], strat[n:]


def _logit_starts(
    name: str, payoffs: Sequence[FloatArray]
) -> Iterator[tuple[str, list[FloatArray], None]]:
    """One approximate Nash equilibrium by Gambit's logit tracing, to a loose regret.

    A start only: the refinement polishes it, and tracing to a tight regret
    costs far more (minutes on some 3-player games at 1e-12).
    """
    g = gambit_api.game_from_arrays(*payoffs)
    for eq in gambit_api.logit_equilibria(g, _START_REGRET)[:1]:
        yield name, gambit_api.profile_arrays(g, eq), None


def _refine(
    game: RobustMatrixGame,
    start: Sequence[FloatArray],
    tol: float,
    nature_start: Sequence[FloatArray] | None = None,
    max_rounds: int = 15,
) -> RobustEquilibrium | None:
    """Active-set Newton polish of a start profile; ``None`` if it does not reach ``tol``."""
    n = game.n_players
    scale = payoff_scale(game)
    strat = [np.asarray(s, dtype=np.float64) for s in start]
    # Starts from logit tracing put small weight on every action: a loose support threshold,
    # the active-set steps below add any action that the equilibrium needs.
    supp = [[int(a) for a in np.flatnonzero(s > 1e-3)] for s in strat]
    set_shapes = [
        "hull" if isinstance(s, HullSet) else "box" if isinstance(s, BoxSet) else "ball"
        for s in game.sets
    ]
    mats = [
        s.vertices
        if isinstance(s, HullSet)
        else s.lower[None]
        if isinstance(s, BoxSet)
        else s.center[None]
        for s in game.sets
    ]
    active: list[list[int]] = []
    zstart: list[FloatArray] = []
    for i in range(n):
        if set_shapes[i] != "hull":
            active.append([0])
            zstart.append(np.ones(1))
            continue
        vals = np.array([deviation_payoffs(v, tuple(strat), i) @ strat[i] for v in mats[i]])
        if nature_start is not None:
            act = [int(k) for k in np.flatnonzero(nature_start[i] > 1e-6)]
        else:
            act = [int(k) for k in np.flatnonzero(vals <= vals.min() + 1e-6 * scale)]
        active.append(act)
        zstart.append(
            nature_start[i][act] / nature_start[i][act].sum()
            if nature_start is not None
            else np.full(len(act), 1.0 / len(act))
        )
    for _ in range(max_rounds):
        if any(len(s) == 0 for s in supp):
            return None
        sol = _newton(game, set_shapes, mats, strat, supp, active, zstart)
        if sol is None:
            return None
        strat, zs, vs = sol
        clipped = [np.clip(s, 0.0, None) / np.clip(s, 0.0, None).sum() for s in strat]
        if (
            all(np.all(s >= -1e-10) for s in strat)
            and robust_nash_gap(game, clipped) <= tol * scale
        ):
            return equilibrium_record(game, clipped)
        changed = False
        for i in range(n):
            own = strat[i]
            neg = [a for a in supp[i] if own[a] < -1e-12]
            if neg:
                supp[i].remove(min(neg, key=lambda a: own[a]))
                changed = True
            devs = np.stack([deviation_payoffs(v, tuple(strat), i) for v in mats[i]])
            if set_shapes[i] == "hull":
                grad = zs[i] @ devs[active[i]]
                per_k = devs @ own
                off = [k for k in range(devs.shape[0]) if k not in active[i]]
                low = [k for k in off if per_k[k] < per_k[active[i]].min() - 1e-12]
                negz = [j for j, k in enumerate(active[i]) if zs[i][j] < -1e-12]
                if negz and len(active[i]) > 1:
                    active[i].pop(min(negz, key=lambda j: zs[i][j]))
                    changed = True
                if low:
                    active[i].append(min(low, key=lambda k: per_k[k]))
                    changed = True
            else:
                grad = devs[0]  # off the support the norm term's gradient is 0
            viol = [a for a in range(own.size) if a not in supp[i] and grad[a] > vs[i] + 1e-12]
            if viol:
                supp[i].append(max(viol, key=lambda a: grad[a]))
                changed = True
            supp[i].sort()
            active[i].sort()
        if not changed:
            return None
        zstart = [np.full(len(a), 1.0 / len(a)) for a in active]
    return None


def _newton(
    game: RobustMatrixGame,
    set_shapes: list[str],
    mats: list[FloatArray],
    strat: list[FloatArray],
    supp: list[list[int]],
    active: list[list[int]],
    zstart: list[FloatArray],
) -> tuple[list[FloatArray], list[FloatArray], list[float]] | None:
    """Solve the square first-order system on fixed supports (module docstring, step 3)."""
    n = game.n_players
    layout: list[tuple[int, int, int]] = []  # (own support, nature weights, values) sizes
    x0: list[float] = []
    for i in range(n):
        own = support_start(strat[i], supp[i])
        val = float(deviation_payoffs(mats[i][0], tuple(strat), i) @ strat[i])
        x0 += list(own)
        if set_shapes[i] == "hull":
            x0 += [*zstart[i], val, val]
            layout.append((len(supp[i]), len(active[i]), 2))
        else:
            x0 += [val]
            layout.append((len(supp[i]), 0, 1))

    def unpack(vec: np.ndarray) -> tuple[list[FloatArray], list[FloatArray], list[FloatArray]]:
        return unpack_supports(vec, layout, strat, supp)

    def residual(vec: np.ndarray) -> np.ndarray:
        full, zs, ex = unpack(vec)
        prof = tuple(full)
        out: list[np.ndarray] = []
        for i in range(n):
            s = supp[i]
            if set_shapes[i] == "hull":
                devs = np.stack([deviation_payoffs(mats[i][k], prof, i) for k in active[i]])
                out.append((zs[i] @ devs)[s] - ex[i][0])
                out.append(devs @ full[i] - ex[i][1])
                out.append(np.array([full[i].sum() - 1.0, zs[i].sum() - 1.0]))
                continue
            dev = deviation_payoffs(mats[i][0], prof, i)
            if set_shapes[i] == "ball":
                ball = game.sets[i]
                assert isinstance(ball, BallSet)
                lam = ball.radius * math.prod(
                    float(np.linalg.norm(full[j])) for j in range(n) if j != i
                )
                dev = dev - lam * full[i] / max(float(np.linalg.norm(full[i])), 1e-300)
            out.append(dev[s] - ex[i][0])
            out.append(np.array([full[i].sum() - 1.0]))
        return np.concatenate(out)

    return solve_support_system(residual, x0, layout, strat, supp)


def _radius_continuation(
    game: RobustMatrixGame, start: Sequence[FloatArray], tol: float
) -> RobustEquilibrium | None:
    """Follow a start while every ball radius grows from 0 to its value (adaptive steps).

    Each step refines the last equilibrium in the game with radii scaled by
    ``theta``; a failed step is retried from the last good ``theta`` at half
    the step, down to 1/512; a good one lengthens the next step by half.
    """
    strat = list(start)
    good, step = 0.0, 0.1
    first = True
    while step >= 1.0 / 512:
        theta = 0.0 if first else min(1.0, good + step)
        sets = [
            BallSet(s.center, theta * s.radius) if isinstance(s, BallSet) else s for s in game.sets
        ]
        ref = _refine(RobustMatrixGame(game.nominal, sets, require_nominal=False), strat, tol)
        if ref is None:
            if first:
                return None
            step /= 2.0
            continue
        strat, good, first = list(ref.strategies), theta, False
        if good >= 1.0:
            return equilibrium_record(game, strat)
        if theta > 0.0:
            step *= 1.5
    return None


def _support_starts(game: RobustMatrixGame) -> Iterator[list[FloatArray]]:
    """Every profile uniform on a support per player, smallest total support first.

    For ball sets, where following the nominal equilibria can stall: with the
    right supports the first-order system is smooth and Newton's method
    converges from the supports' centre on the games tried.
    """
    per_player = [
        [c for k in range(1, n + 1) for c in combinations(range(n), k)] for n in game.shape
    ]
    for supports in sorted(product(*per_player), key=lambda ss: sum(len(s) for s in ss)):
        prof = []
        for n, sup in zip(game.shape, supports, strict=True):
            x = np.zeros(n)
            x[list(sup)] = 1.0 / len(sup)
            prof.append(x)
        yield prof


def _start_profiles(
    game: RobustMatrixGame, finite: bool
) -> Iterator[tuple[str, list[FloatArray], list[FloatArray] | None]]:
    """Starts for the refinement, cheapest first: (name, agents' strategies, natures' or None)."""
    yield from _logit_starts("nominal_logit", game.nominal.payoffs)
    yield from _logit_starts("centroid_logit", centroid_payoffs(game))
    if finite:
        yield from _nature_game_starts(game)


def solve_robust_nash_n_player(
    game: RobustMatrixGame,
    selection: Selection = "first",
    tol: float = 1e-9,
    tie_tol: float = 1e-9,
    find_all: bool = False,
    with_nature: bool = True,
) -> RobustNashResult:
    """Robust Nash equilibria of a small robust game with any number of players.

    Args:
        game: the robust game (any N; hull, box and ball sets).
        selection: ``"first"``, ``"welfare"`` (on worst-case values) or a callable.
        tol: accept a profile when its robust Nash gap is at most
            ``tol * payoff_scale(game)`` (the largest absolute payoff of the
            nominal game and the sets): relative, and the game is solved as
            its copy divided by that scale, so a game and any positive multiple
            of it get the same verdict and strategies.
        tie_tol: tolerance for ties in the welfare selection, in payoff units.
        find_all: refine every candidate, and report the pure equilibria
            together with the mixed ones found, instead of stopping at the
            pure equilibria (if any) or the first refined candidate.
        with_nature: attach nature's worst-case arrays to the selected equilibrium.

    Returns:
        A :class:`~robust_marl.games.robust_game.RobustNashResult`;
        ``converged`` is false if no profile met ``tol``, and the profile with
        the smallest gap is returned.
    """
    if not isinstance(game, RobustMatrixGame):
        raise ValueError(
            f"solve_robust_nash_n_player needs a RobustMatrixGame, got {type(game).__name__}"
        )
    scale = payoff_scale(game)
    if scale == 1.0:
        return _solve_unit(game, selection, tol, tie_tol, find_all, with_nature)
    unit = rescaled(game, 1.0 / scale)
    return scaled_result(
        _solve_unit(unit, selection, tol, tie_tol / scale, find_all, with_nature), scale
    )


def _solve_unit(
    game: RobustMatrixGame,
    selection: Selection,
    tol: float,
    tie_tol: float,
    find_all: bool,
    with_nature: bool,
) -> RobustNashResult:
    """:func:`solve_robust_nash_n_player` on a game whose payoff scale is 1."""
    atol = tol
    found = pure_robust_equilibria(game)
    method = "pure_enumeration"
    tried: list[RobustEquilibrium] = []
    if not found or find_all:
        finite = all(isinstance(s, HullSet | BoxSet) for s in game.sets)
        suffix = "+newton" if finite else "+radius_continuation+newton"
        for name, st, z in _start_profiles(game, finite):
            cand = _refine(game, st, tol, z) if finite else _radius_continuation(game, st, tol)
            tried.append(equilibrium_record(game, st) if cand is None else cand)
            if cand is not None and cand.gap <= atol:
                if not found or (method == "pure_enumeration" and find_all):
                    method = name + suffix
                found.append(cand)
                if not find_all:
                    break
        if not finite and not any(e.gap <= atol for e in found):
            for st in _support_starts(game):
                cand = _refine(game, st, tol)
                if cand is not None:
                    method = "support_enumeration+newton"
                    found.append(cand)
                    break
    pool = dedupe_equilibria([e for e in found if e.gap <= atol])
    converged = bool(pool)
    if not pool:
        pool = sorted(tried, key=lambda e: e.gap)[:1]
    idx = select_equilibrium(pool, selection, tie_tol)  # type: ignore[arg-type]
    if with_nature:
        sel = pool[idx]
        pool[idx] = RobustEquilibrium(
            sel.strategies, sel.values, nature_choice(game, sel.strategies), sel.gap
        )
    return RobustNashResult(tuple(pool), pool[idx], method, converged)
