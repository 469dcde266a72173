"""A PyBullet multi-car racing simulator with DeepRacer's tracks, cars and reward interface.

The package is layered (see the README's architecture section): ``racing.sim``
(tracks, dynamics, PyBullet world), ``racing.sensing`` (cameras, features),
``racing.rewards``, ``racing.race`` (the race core and its read-only view),
``racing.drivers`` (pure pursuit, bots), ``racing.envs`` (Gymnasium and
PettingZoo), ``racing.render`` (video) and ``racing.experiment`` (the ``race``
command). Importing ``racing`` itself loads none of them: the names below are
resolved on first use, so ``import racing.sim.track`` stays a pure-numpy import.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from racing.envs import STAGES, MultiCarRaceEnv, RaceEnv, make_env

__all__ = ["STAGES", "MultiCarRaceEnv", "RaceEnv", "make_env"]


def __getattr__(name: str) -> Any:
    """The env entry points, imported from :mod:`racing.envs` when first asked for."""
    if name in __all__:
        import racing.envs

        return getattr(racing.envs, name)
    raise AttributeError(f"module 'racing' has no attribute {name!r}")
