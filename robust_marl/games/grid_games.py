"""Built-in small Markov games: Hu & Wellman's grid games and a two-car racing grid.

**Grid games 1 and 2** (Hu & Wellman 2003, "Nash Q-learning for
general-sum stochastic games", JMLR 4:1039-1069). A 3x3 grid, cells
numbered ``row * 3 + col`` with row 0 at the bottom. Agent 0 starts in the
bottom-left cell, agent 1 in the bottom-right cell. Actions: 0 up, 1 down,
2 left, 3 right. Choices made here where the literature leaves room:

* a move off the grid leaves the agent where it is, without penalty;
* a collision happens when both agents' intended next cells are the same
  (including one agent moving into the cell of one that stays put); both
  then stay where they were and each gets -1. Swapping cells is allowed;
* reaching one's goal pays +100 once; the agent then stays parked on its
  goal (its actions have no effect) and the game ends when both agents are
  on their goals (an absorbing terminal state, value 0). Hu & Wellman end
  the game as soon as one agent arrives; that turns off-path states into
  races with several equilibrium values, so we park instead, which keeps
  each agent's value a function of its own shortest path and collisions;
* an agent moving into the cell of a parked agent is bounced back like any
  collision (both get -1);
* grid game 1: agent 0's goal is the top-right cell, agent 1's the top-left;
* grid game 2: both share the top-centre goal, which both may enter at once
  (no collision there); a move up from either bottom corner succeeds with
  probability 0.5 and otherwise leaves the agent in place;
* discount 0.99.

With these rules both agents can reach their goals in grid game 1 in four
moves each without colliding, so the equilibrium start value is
``0.99**3 * 100``.

**Racing grid** (:func:`racing_grid_game`): two cars on a straight track of
``length`` cells with two lanes. Car 0 starts in lane 0, car 1 in lane 1, at
cell 0. Actions: 0 advance one cell, 1 change lane while advancing one cell,
2 sprint (advance two cells with probability ``sprint_success``, else stay).
Cars whose intended cells coincide collide: both stay and get
``collision`` each. A car whose position reaches ``length - 1`` finishes;
finishing strictly first pays ``win`` (the other car gets 0), finishing
together pays ``win / 2`` each, and the race ends (absorbing terminal).
"""

from __future__ import annotations

from itertools import product

import numpy as np

from robust_marl.games.markov_game import MarkovGame

__all__ = ["GRID_ACTIONS", "grid_game_1", "grid_game_2", "grid_state_index", "racing_grid_game"]

GRID_ACTIONS = ("up", "down", "left", "right")
_MOVES = ((0, 1), (0, -1), (-1, 0), (1, 0))  # (d_col, d_row)


def _move(cell: int, action: int) -> int:
    col, row = cell % 3, cell // 3
    dc, dr = _MOVES[action]
    nc, nr = col + dc, row + dr
    if not (0 <= nc < 3 and 0 <= nr < 3):
        return cell
    return nr * 3 + nc


def _grid_game(
    goals: tuple[int, int], shared_goal: bool, barrier: bool, gamma: float
) -> MarkovGame:
    states: list[tuple[int, int]] = [
        (p0, p1)
        for p0, p1 in product(range(9), range(9))
        if (p0 != p1 or (shared_goal and p0 == goals[0])) and (p0, p1) != goals
    ]
    index = {s: k for k, s in enumerate(states)}
    n = len(states) + 1  # last state: terminal (both agents on their goals)
    term = n - 1
    p = np.zeros((n, 4, 4, n))
    r = np.zeros((2, n, 4, 4))
    p[term, :, :, term] = 1.0
    starts = (0, 2)
    for k, (c0, c1) in enumerate(states):
        for a0, a1 in product(range(4), range(4)):
            # Outcomes of each agent's own move: (cell, probability); a parked agent stays.
            outs: list[tuple[tuple[int, float], ...]] = []
            for cell, a, goal in ((c0, a0, goals[0]), (c1, a1, goals[1])):
                target = _move(cell, a)
                if cell == goal:
                    outs.append(((cell, 1.0),))
                elif barrier and a == 0 and cell in starts:
                    outs.append(((target, 0.5), (cell, 0.5)))
                else:
                    outs.append(((target, 1.0),))
            for (n0, q0), (n1, q1) in product(*outs):
                prob = q0 * q1
                rew = np.zeros(2)
                if n0 == n1 and not (shared_goal and n0 == goals[0]):
                    n0, n1 = c0, c1
                    rew -= 1.0
                arrived = (n0 == goals[0] and c0 != goals[0], n1 == goals[1] and c1 != goals[1])
                rew += 100.0 * np.array(arrived, dtype=float)
                nxt = term if (n0, n1) == goals else index[(n0, n1)]
                p[k, a0, a1, nxt] += prob
                r[:, k, a0, a1] += prob * rew
    terminal = np.zeros(n, dtype=bool)
    terminal[term] = True
    names = [f"({c0},{c1})" for c0, c1 in states] + ["terminal"]
    return MarkovGame(p, list(r), gamma, index[starts], terminal, None, names)


def grid_game_1(gamma: float = 0.99) -> MarkovGame:
    """Hu & Wellman's grid game 1: goals in the opposite top corners (see module docstring)."""
    return _grid_game((8, 6), shared_goal=False, barrier=False, gamma=gamma)


def grid_game_2(gamma: float = 0.99) -> MarkovGame:
    """Hu & Wellman's grid game 2: shared top-centre goal, stochastic first move up."""
    return _grid_game((7, 7), shared_goal=True, barrier=True, gamma=gamma)


def grid_state_index(game: MarkovGame, cell0: int, cell1: int) -> int:
    """Index of the grid-game state with agent 0 on ``cell0`` and agent 1 on ``cell1``."""
    name = f"({cell0},{cell1})"
    if name not in game.state_names:
        raise ValueError(f"no grid state with agents on cells {cell0} and {cell1}")
    return game.state_names.index(name)


def racing_grid_game(
    length: int = 5,
    win: float = 10.0,
    collision: float = -1.0,
    sprint_success: float = 0.5,
    gamma: float = 0.95,
) -> MarkovGame:
    """Two cars, two lanes, ``length`` cells (see the module docstring)."""
    if length < 2:
        raise ValueError(f"racing_grid_game: length must be at least 2, got {length}")
    if not 0.0 <= sprint_success <= 1.0:
        raise ValueError(
            f"racing_grid_game: sprint_success must be a probability, got {sprint_success}"
        )
    finish = length - 1
    cells = [(pos, lane) for pos in range(finish) for lane in (0, 1)]
    states = [(c0, c1) for c0, c1 in product(cells, cells) if c0 != c1]
    index = {s: k for k, s in enumerate(states)}
    n = len(states) + 1
    term = n - 1
    p = np.zeros((n, 3, 3, n))
    r = np.zeros((2, n, 3, 3))
    p[term, :, :, term] = 1.0

    def outcomes(cell: tuple[int, int], a: int) -> list[tuple[tuple[int, int], float]]:
        pos, lane = cell
        if a == 0:
            return [((pos + 1, lane), 1.0)]
        if a == 1:
            return [((pos + 1, 1 - lane), 1.0)]
        outs = [((pos + 2, lane), sprint_success), (cell, 1.0 - sprint_success)]
        return [o for o in outs if o[1] > 0]

    for k, (c0, c1) in enumerate(states):
        for a0, a1 in product(range(3), range(3)):
            for (n0, q0), (n1, q1) in product(outcomes(c0, a0), outcomes(c1, a1)):
                prob = q0 * q1
                rew = np.zeros(2)
                f0, f1 = n0[0] >= finish, n1[0] >= finish
                # Cells past the line do not collide: both cars have finished there.
                if n0 == n1 and not (f0 and f1):
                    n0, n1, f0, f1 = c0, c1, False, False
                    rew += collision
                if f0 and f1:
                    rew += win / 2.0
                elif f0:
                    rew[0] += win
                elif f1:
                    rew[1] += win
                nxt = term if (f0 or f1) else index[(n0, n1)]
                p[k, a0, a1, nxt] += prob
                r[:, k, a0, a1] += prob * rew
    terminal = np.zeros(n, dtype=bool)
    terminal[term] = True
    names = [f"{c0}|{c1}" for c0, c1 in states] + ["terminal"]
    return MarkovGame(p, list(r), gamma, index[((0, 0), (0, 1))], terminal, None, names)
