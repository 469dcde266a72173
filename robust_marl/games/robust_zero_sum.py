"""Robust zero-sum games: one agent's robust max-min, in a matrix game and in a Markov game.

In a zero-sum game whose maximising agent's payoff is only known to lie in
a set, that agent guards against the opponent and nature together: both
minimise its payoff. Its robust security value is

    max_x min_{R in S} min_y x^T R y = max_x min_{k, j} (x^T A_k)_j

for a hull with vertices ``A_k`` (a linear function over the hull is least
at a vertex, and over the opponent's simplex at a pure column): one linear
programme over the stacked columns of all vertices. A box is its lower
corner. The minimiser's side is *not* a strategy of the opponent: the
combined minimiser picks a (vertex, column) pair, and ``x^T R y`` is not
jointly convex in ``(R, y)``, so no minimax theorem pairs ``x`` with a
column strategy. The results therefore report the minimiser's pure worst
reply against ``x`` (a vertex and a column), named as such.

**Markov games.** With per-state sets (nature chooses anew in every state,
the rectangular model), the robust max-min Bellman operator of agent i is

    (T V)(s) = max_x min_{R in S_s} min_y x^T (R + gamma P_s V) y

with ``P_s V`` the matrix of expected next values. ``T`` is monotone and
``T(V + c) = T V + gamma c`` for a constant ``c``, so (Blackwell)
``||T V - T W||_inf <= gamma ||V - W||_inf``: a gamma-contraction with a
unique fixed point, agent i's robust security value (a Shapley game whose
minimiser owns the (vertex, column) pairs). Value iteration here alternates
a sweep of ``T`` with exact evaluation of the maximiser's stationary policy
against its worst case (Hoffman & Karp 1966), a finite-action minimising
MDP solved by policy iteration; ``policy_evaluation=False`` gives plain
value iteration.

The reported ``gap`` is computed apart from the sweep: the returned policy's
exact worst-case value ``V_x`` (the minimising MDP), then the largest gain
of a one-step deviation ``max_s (T V_x - V_x)(s)``, with ``T`` evaluated by
:func:`~robust_marl.games.nash.solve_zero_sum` on the stacked matrix (a
different LP than the sweep's). ``||V* - V_x|| <= gap / (1 - gamma)``.
Ball sets make ``T`` a second-order cone programme and are refused.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from robust_marl.games.markov_game import MarkovGame
from robust_marl.games.matrix_game import FloatArray
from robust_marl.games.maximin import maximin
from robust_marl.games.nash import solve_zero_sum
from robust_marl.games.payoff_sets import BoxSet, HullSet

__all__ = [
    "RobustZeroSumSolution",
    "ZeroSumMarkovSolution",
    "robust_max_min_operator",
    "robust_zero_sum_value_iteration",
    "solve_robust_zero_sum",
]


class RobustZeroSumSolution(NamedTuple):
    """The row player's robust max-min in a matrix game (unpacks as a 4-tuple).

    Attributes:
        strategy: the row player's max-min mixed strategy ``x``.
        value: its robust security value ``max_x min_{k, j} (x^T A_k)_j``.
        worst_vertex: index ``k`` of a vertex attaining the minimum against ``x``.
        worst_column: one-hot column ``j`` attaining it together with that
            vertex: the combined minimiser's pure reply to ``x``, not the
            column player's equilibrium strategy (see the module docstring).
    """

    strategy: FloatArray
    value: float
    worst_vertex: int
    worst_column: FloatArray


def _vertex_stack(vertices: ArrayLike, name: str) -> FloatArray:
    hull = HullSet(vertices)
    if hull.vertices.ndim != 3:
        raise ValueError(f"{name}: vertices must have shape (K, m, n), got {hull.vertices.shape}")
    return hull.vertices


def solve_robust_zero_sum(vertices: ArrayLike) -> RobustZeroSumSolution:
    """Robust zero-sum matrix game with the row player's payoff in the hull of ``vertices``.

    One LP over the ``K * n`` stacked columns (see the module docstring).
    """
    verts = _vertex_stack(vertices, "solve_robust_zero_sum")
    k, _, n = verts.shape
    cols = np.transpose(verts, (0, 2, 1)).reshape(k * n, -1)  # row k*n + j: column j of A_k
    x, val = maximin(cols)
    worst = int(np.argmin(cols @ x))
    return RobustZeroSumSolution(x, val, worst // n, np.eye(n)[worst % n])


@dataclass(frozen=True)
class ZeroSumMarkovSolution:
    """Robust max-min of one agent in a two-agent zero-sum Markov game.

    Attributes:
        agent: the agent whose security value this is (0 rows, 1 columns).
        values: ``(S,)`` robust security value per state.
        policy: ``(S, n_agent)`` the agent's stationary max-min strategies.
        worst_vertex: ``(S,)`` per state, the vertex of the combined
            minimiser's worst reply to ``policy`` at the fixed point (0 for boxes).
        worst_action: ``(S,)`` the opponent's action in that reply.
        residual: ``max |T V - V|`` per sweep.
        iterations: sweeps done.
        converged: whether the residual reached ``tol``.
        gap: the solver-independent certificate of the module docstring.
    """

    agent: int
    values: FloatArray
    policy: FloatArray
    worst_vertex: np.ndarray
    worst_action: np.ndarray
    residual: FloatArray
    iterations: int
    converged: bool
    gap: float


def _agent_tables(game: MarkovGame, agent: int) -> list[FloatArray]:
    """Per state: the agent's reward arrays, own action on axis 1: ``(K, n_own, n_other)``."""
    if game.n_agents != 2:
        raise ValueError(f"robust zero-sum games have two agents, game has {game.n_agents}")
    if agent not in (0, 1):
        raise ValueError(f"agent must be 0 or 1, got {agent}")
    if game.reward_sets is None:
        raise ValueError("robust zero-sum solver needs a MarkovGame with reward_sets")
    total = game.rewards[0] + game.rewards[1]
    if not np.allclose(total, 0.0, atol=1e-12):
        s = int(np.argmax(np.abs(total).reshape(game.n_states, -1).max(axis=1)))
        raise ValueError(
            f"robust zero-sum solver: nominal rewards of the two agents do not sum to zero "
            f"(state {game.state_names[s]})"
        )
    out = []
    for s, per_agent in enumerate(game.reward_sets):
        u = per_agent[agent]
        if isinstance(u, HullSet):
            arr = u.vertices
        elif isinstance(u, BoxSet):
            arr = u.lower[None]
        else:
            raise ValueError(
                f"robust zero-sum solver: reward_sets[{s}][{agent}] is a ball; "
                "only hull and box sets keep the max-min operator a linear programme"
            )
        out.append(arr if agent == 0 else np.swapaxes(arr, 1, 2))
    return out


def _continuation(game: MarkovGame, agent: int, values: FloatArray) -> FloatArray:
    """``gamma * P V`` per state with the agent's own action on axis 1: ``(S, n_own, n_other)``."""
    cont = game.gamma * (game.transitions @ values)
    return cont if agent == 0 else np.swapaxes(cont, 1, 2)


def _stacked(tables: FloatArray, cont: FloatArray) -> FloatArray:
    """Rows: every (vertex, opponent action) pair; columns: own actions."""
    k, m, n = tables.shape
    return np.transpose(tables + cont[None], (0, 2, 1)).reshape(k * n, m)


def robust_max_min_operator(
    game: MarkovGame, values: ArrayLike, agent: int = 0
) -> tuple[FloatArray, FloatArray]:
    """One application of the robust max-min Bellman operator ``T`` (module docstring).

    Returns ``(T V, policy)``: the backed-up values ``(S,)`` and the agent's
    maximising strategies ``(S, n_agent)``.
    """
    tables = _agent_tables(game, agent)
    v = np.asarray(values, dtype=np.float64)
    if v.shape != (game.n_states,):
        raise ValueError(f"values have shape {v.shape}, expected ({game.n_states},)")
    return _apply(tables, _continuation(game, agent, v))


def _apply(tables: list[FloatArray], cont: FloatArray) -> tuple[FloatArray, FloatArray]:
    out = np.zeros(len(tables))
    policy = np.zeros((len(tables), tables[0].shape[1]))
    for s, t in enumerate(tables):
        policy[s], out[s] = maximin(_stacked(t, cont[s]))
    return out, policy


def _worst_case_values(
    game: MarkovGame, agent: int, tables: list[FloatArray], policy: FloatArray
) -> tuple[FloatArray, np.ndarray]:
    """Exact value of a stationary max-min policy against its worst case (policy iteration).

    The minimiser picks one (vertex, opponent action) pair per state: a finite
    MDP. Returns the values and the chosen pair's flat index per state.
    """
    n = game.n_states
    p = game.transitions if agent == 0 else np.swapaxes(game.transitions, 1, 2)
    # Expected reward and next-state distribution of each minimiser choice against x.
    rew = [(_stacked(t, np.zeros(t.shape[1:])) @ policy[s]) for s, t in enumerate(tables)]
    nxt = [np.einsum("a,abt->bt", policy[s], p[s]) for s in range(n)]  # (n_other, S)
    choice = np.array([int(np.argmin(r)) for r in rew])
    values = np.zeros(n)
    for _ in range(10 * n + 100):
        n_other = [x.shape[0] for x in nxt]
        trans = np.stack([nxt[s][choice[s] % n_other[s]] for s in range(n)])
        r_pi = np.array([rew[s][choice[s]] for s in range(n)])
        values = np.linalg.solve(np.eye(n) - game.gamma * trans, r_pi)
        q = [
            rew[s] + game.gamma * np.tile(nxt[s] @ values, rew[s].size // n_other[s])
            for s in range(n)
        ]
        new = np.array(
            [
                choice[s] if q[s][choice[s]] <= q[s].min() + 1e-12 else int(np.argmin(q[s]))
                for s in range(n)
            ]
        )
        if np.array_equal(new, choice):
            break
        choice = new
    return values, choice


def _certificate(
    game: MarkovGame, agent: int, tables: list[FloatArray], policy: FloatArray
) -> tuple[float, np.ndarray]:
    """One-step deviation gain against the policy's exact worst-case value, by another LP."""
    v_x, choice = _worst_case_values(game, agent, tables, policy)
    cont = _continuation(game, agent, v_x)
    gain = 0.0
    for s, t in enumerate(tables):
        # Stacked zero-sum game: own actions as rows, (vertex, opponent action) as columns.
        _, _, best = solve_zero_sum(_stacked(t, cont[s]).T)
        gain = max(gain, best - float(v_x[s]))
    return gain, choice


def robust_zero_sum_value_iteration(
    game: MarkovGame,
    agent: int = 0,
    tol: float = 1e-10,
    max_iter: int = 10_000,
    policy_evaluation: bool = True,
) -> ZeroSumMarkovSolution:
    """Agent ``agent``'s robust security value in a two-agent zero-sum Markov game.

    Iterates the robust max-min operator (a gamma-contraction, see the
    module docstring) from ``V = 0`` until ``max |T V - V| <= tol``.
    The returned values are ``T V`` of the last sweep and the policy is the
    one that attains them, so the result is consistent even when it did not
    converge; ``converged`` says whether it did and ``gap`` bounds how far the
    policy is from max-min.
    """
    tables = _agent_tables(game, agent)
    values = np.zeros(game.n_states)
    residuals: list[float] = []
    policy = np.zeros((game.n_states, tables[0].shape[1]))
    backed = values
    for _ in range(max_iter):
        backed, policy = _apply(tables, _continuation(game, agent, values))
        residuals.append(float(np.max(np.abs(backed - values))))
        if residuals[-1] <= tol:
            break
        values = _worst_case_values(game, agent, tables, policy)[0] if policy_evaluation else backed
    gap, choice = _certificate(game, agent, tables, policy)
    n_other = game.n_actions[1 - agent]
    return ZeroSumMarkovSolution(
        agent=agent,
        values=backed,
        policy=policy,
        worst_vertex=choice // n_other,
        worst_action=choice % n_other,
        residual=np.array(residuals),
        iterations=len(residuals),
        converged=residuals[-1] <= tol,
        gap=gap,
    )
