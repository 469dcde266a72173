"""Exact and learning solvers for small (robust) games.

Modules, bottom up (each imports only those above it):

* ``matrix_game``: normal-form games and the Nash gap;
* ``gambit_api``: the pygambit calls the solvers make, for pygambit 16 and 17;
* ``payoff_sets``: payoff-uncertainty sets (hull, box, Frobenius ball);
* ``maximin``: the maximin LP ``max_x min_k x^T v_k`` (HiGHS) and its dual;
* ``nash``: Nash equilibria of normal-form games (Gambit, HiGHS);
* ``robust_game``: robust games, worst cases, robust best responses, the
  robust Nash gap and nature's worst-case choice;
* ``robust_nash``: robust Nash equilibria of two-player robust games;
* ``robust_n_player``: robust Nash equilibria of small N-player robust games;
* ``robust_correlated``: robust correlated equilibria (one LP);
* ``markov_game``, ``grid_games``: tabular Markov games, Hu & Wellman's
  grid games and a racing grid;
* ``robust_zero_sum``: robust max-min in zero-sum matrix and Markov games;
* ``stage_games``: stage games of a Markov game and sticky selection;
* ``value_iteration``, ``nash_q``, ``phased_nash_q``: Nash / robust value
  iteration, Nash-Q / robust Nash-Q learning along trajectories, and phased
  (synchronous) Nash-Q from a generative model.

Every solver reports a gap computed from the definitions, apart from it.
"""

from robust_marl.games.grid_games import (
    GRID_ACTIONS,
    grid_game_1,
    grid_game_2,
    grid_state_index,
    racing_grid_game,
)
from robust_marl.games.markov_game import MarkovGame, with_box_rewards, with_hull_rewards
from robust_marl.games.matrix_game import MatrixGame, expected_payoffs, nash_gap
from robust_marl.games.nash import (
    Equilibrium,
    NashResult,
    select_equilibrium,
    solve_nash,
    solve_zero_sum,
)
from robust_marl.games.nash_q import nash_q, robust_nash_q
from robust_marl.games.payoff_sets import BallSet, BoxSet, HullSet
from robust_marl.games.phased_nash_q import phased_nash_q, phased_robust_nash_q
from robust_marl.games.robust_correlated import (
    RobustCorrelatedResult,
    robust_ce_gap,
    solve_robust_correlated,
)
from robust_marl.games.robust_game import (
    RobustEquilibrium,
    RobustMatrixGame,
    RobustNashResult,
    nature_choice,
    robust_best_response,
    robust_nash_gap,
    robust_values,
)
from robust_marl.games.robust_n_player import pure_robust_equilibria, solve_robust_nash_n_player
from robust_marl.games.robust_nash import solve_robust_nash
from robust_marl.games.robust_zero_sum import (
    RobustZeroSumSolution,
    ZeroSumMarkovSolution,
    robust_max_min_operator,
    robust_zero_sum_value_iteration,
    solve_robust_zero_sum,
)
from robust_marl.games.value_iteration import (
    GameSolution,
    markov_perfect_gap,
    nash_value_iteration,
    policy_values,
    robust_value_iteration,
    stage_gap,
)

__all__ = [
    "GRID_ACTIONS",
    "BallSet",
    "BoxSet",
    "Equilibrium",
    "GameSolution",
    "HullSet",
    "MarkovGame",
    "MatrixGame",
    "NashResult",
    "RobustCorrelatedResult",
    "RobustEquilibrium",
    "RobustMatrixGame",
    "RobustNashResult",
    "RobustZeroSumSolution",
    "ZeroSumMarkovSolution",
    "expected_payoffs",
    "grid_game_1",
    "grid_game_2",
    "grid_state_index",
    "markov_perfect_gap",
    "nash_gap",
    "nash_q",
    "nash_value_iteration",
    "nature_choice",
    "phased_nash_q",
    "phased_robust_nash_q",
    "policy_values",
    "pure_robust_equilibria",
    "racing_grid_game",
    "robust_best_response",
    "robust_ce_gap",
    "robust_max_min_operator",
    "robust_nash_gap",
    "robust_nash_q",
    "robust_value_iteration",
    "robust_values",
    "robust_zero_sum_value_iteration",
    "select_equilibrium",
    "solve_nash",
    "solve_robust_correlated",
    "solve_robust_nash",
    "solve_robust_nash_n_player",
    "solve_robust_zero_sum",
    "solve_zero_sum",
    "stage_gap",
    "with_box_rewards",
    "with_hull_rewards",
]
