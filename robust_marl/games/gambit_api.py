"""The few pygambit calls the equilibrium solvers make, for pygambit 16 and 17 alike.

pygambit 17 changed four things these solvers touch: a strategic game is built by
``StrategicGame.from_arrays`` (``Game.from_arrays`` is gone), players and strategies are
plain labels, the methods that find one equilibrium (logit tracing, IPA) return a
result with one optional ``equilibrium`` where 16 returned a list ``equilibria``, and
logit tracing that stops short of its regret target returns no profile where 16
returned the point its trace ended at (see :func:`logit_equilibria`). Each difference is
told apart by the installed module's own attributes, not its version string, so a later
release that keeps either spelling keeps working. The solve functions themselves
(``gbt.nash.enummixed_solve``, ``lcp_solve``, ``logit_solve``, ``ipa_solve``) take the
same arguments in both.
"""

from __future__ import annotations

import inspect
from typing import Any

import numpy as np

from robust_marl.errors import require_extra
from robust_marl.games.matrix_game import FloatArray

__all__ = ["equilibria", "gambit", "game_from_arrays", "logit_equilibria", "profile_arrays"]


def gambit() -> Any:
    """The pygambit module (the ``games`` extra), imported on first use: a core install
    has no Gambit, and only the solvers that call it need it."""
    return require_extra("pygambit", "games", "the Gambit-based equilibrium solvers")


def game_from_arrays(*arrays: Any) -> Any:
    """A strategic game whose player ``i`` is paid ``arrays[i]`` (entries float or Fraction)."""
    gbt = gambit()
    strategic = getattr(gbt, "StrategicGame", None)
    if strategic is not None and hasattr(strategic, "from_arrays"):
        return strategic.from_arrays(*arrays)
    return gbt.Game.from_arrays(*arrays)


def profile_arrays(game: Any, profile: Any) -> list[FloatArray]:
    """Each player's mixed strategy in ``profile``, as a float64 array in strategy order.

    ``profile[player]`` is a mapping-like mixed strategy in both versions, and iterating it
    gives ``(strategy, probability)`` pairs in the game's strategy order (the strategy is
    an object in 16, a label in 17), so the probabilities are read the same way.
    """
    return [
        np.array([float(prob) for _, prob in profile[player]], dtype=np.float64)
        for player in game.players
    ]


def equilibria(result: Any) -> list[Any]:
    """The equilibrium profiles of a Nash computation's result, as a list.

    A result that carries one optional ``equilibrium`` (pygambit 17's logit and IPA) gives
    an empty list when the method did not reach its acceptance criterion.
    """
    if hasattr(result, "equilibria"):
        return list(result.equilibria)
    found = result.equilibrium
    return [] if found is None else [found]


def logit_equilibria(game: Any, maxregret: float) -> list[Any]:
    """Where Gambit's logit tracing ends on ``game`` (one profile), accepted or not.

    The callers treat the result as an approximation and measure its gap themselves,
    so a trace that ends just short of ``maxregret`` is still the answer wanted.
    pygambit 16 returns that end point. pygambit 17 returns no equilibrium when the trace
    stops short (it stops at a largest logit precision), but reports every point it traces
    to an ``event_callback``: then the trace is run again and its last point kept.
    """
    gbt = gambit()
    solve = gbt.nash.logit_solve
    found = equilibria(solve(game, maxregret=maxregret))
    path_event = getattr(gbt, "LogitPathEvent", None)
    if found or path_event is None:
        return found
    if "event_callback" not in inspect.signature(solve).parameters:
        return found
    last: list[Any] = []

    def keep_last(event: Any) -> None:
        if isinstance(event, path_event):
            last[:] = [event.qre.profile]

    solve(game, maxregret=maxregret, event_callback=keep_last)
    return last
