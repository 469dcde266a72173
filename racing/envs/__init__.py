"""API adapters: the Gymnasium and PettingZoo envs over the race core, and the stages.

Importing this package registers the Gymnasium ids ``racing/TimeTrial-v0``,
``racing/ObjectAvoidance-v0`` and ``racing/FixedOpponent-v1`` (so
``gym.make("racing.envs:racing/TimeTrial-v0")`` works without an import).
"""

import copy
from typing import Any

from gymnasium.envs.registration import register, registry

from racing.envs.spec import MultiCarSpec, RaceSpec
from racing.envs.stages import STAGE_DEFAULTS, STAGES, make_env, make_parallel_env

GYM_IDS: dict[str, str] = {
    "racing/TimeTrial-v0": "time_trial",
    "racing/ObjectAvoidance-v0": "object_avoidance",
    "racing/FixedOpponent-v1": "fixed_opponent",
}
for _gym_id, _stage in GYM_IDS.items():
    if _gym_id not in registry:
        register(
            id=_gym_id,
            entry_point="racing.envs.race_env:RaceEnv",
            kwargs=copy.deepcopy(STAGE_DEFAULTS[_stage]),
        )

#: The env classes, imported on first use: a config check imports this package (for
#: the specs) and must not load the simulator, the renderers or PettingZoo.
_LAZY = {"MultiCarRaceEnv": "racing.envs.multicar_env", "RaceEnv": "racing.envs.race_env"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "GYM_IDS",
    "STAGES",
    "STAGE_DEFAULTS",
    "MultiCarRaceEnv",
    "MultiCarSpec",
    "RaceEnv",
    "RaceSpec",
    "make_env",
    "make_parallel_env",
]
