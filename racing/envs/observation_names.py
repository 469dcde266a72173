"""The observations an env offers, as names only (no renderer, no simulator): the
values of the env option ``observation``.

:mod:`racing.envs.observations` builds the spaces and re-exports these; the specs
and the config checks read them from here.
"""

from __future__ import annotations

from typing import Literal

ObservationName = Literal["camera", "state", "camera_state", "lidar", "camera_lidar"]
#: The observations that hold the camera / the lidar.
CAMERA_OBSERVATIONS = ("camera", "camera_state", "camera_lidar")
LIDAR_OBSERVATIONS = ("lidar", "camera_lidar")
#: Older names still read (presets, run folders' config.json): old name -> current name.
OBSERVATION_ALIASES = {"both": "camera_state"}


def observation_name(name: str) -> str:
    """``name`` with an older alias replaced by the current one ("both" -> "camera_state")."""
    return OBSERVATION_ALIASES.get(name, name)
