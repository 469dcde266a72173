"""One place to choose a camera implementation from its config."""

from __future__ import annotations

from racing.sensing.bullet_camera import BulletCamera
from racing.sensing.camera_config import CameraConfig, CameraRenderer
from racing.sensing.fast_camera import FastCamera
from racing.sim.world import World


def make_camera(config: CameraConfig, world: World) -> CameraRenderer:
    """The camera renderer for a config (one place to switch implementations)."""
    if config.renderer == "fast":
        return FastCamera(config, world)
    return BulletCamera(config, world)
