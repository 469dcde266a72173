"""The few pygambit calls the equilibrium solvers make, for pygambit 16 and 17 alike.

pygambit 17 changed three things these solvers touch: a strategic game is built by
``StrategicGame.from_arrays`` (``Game.from_arrays`` is gone), players and strategies are
plain labels, and the methods that find one equilibrium (logit tracing, IPA) return a
result with one optional ``equilibrium`` where 16 returned a list ``equilibria``. Each
difference is told apart by the installed module's own attributes, not its version
string, so a later release that keeps either spelling keeps working. The solve functions
themselves (``gbt.nash.enummixed_solve``, ``lcp_solve``, ``logit_solve``, ``ipa_solve``)
take the same arguments in both.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from robust_marl.errors import require_extra
from robust_marl.games.matrix_game import FloatArray

__all__ = ["equilibria", "gambit", "game_from_arrays", "profile_arrays"]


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
