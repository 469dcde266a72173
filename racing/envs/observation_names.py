"""The observation kinds an env offers, as names only (no renderer, no simulator).

:mod:`racing.envs.observations` builds the spaces and re-exports these; the specs
and the config checks read them from here.
"""

from __future__ import annotations

from typing import Literal

ObservationKind = Literal["camera", "state", "camera_state", "lidar", "camera_lidar"]
#: The kinds that show the camera / the lidar.
CAMERA_KINDS = ("camera", "camera_state", "camera_lidar")
LIDAR_KINDS = ("lidar", "camera_lidar")
#: Older names still read (presets, run folders' config.json): old name -> kind.
OBSERVATION_ALIASES = {"both": "camera_state"}


def observation_kind(name: str) -> str:
    """``name`` with an older alias replaced by the kind's name ("both" -> "camera_state")."""
    return OBSERVATION_ALIASES.get(name, name)
