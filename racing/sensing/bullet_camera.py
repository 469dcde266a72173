"""The reference camera on PyBullet's own renderers (TinyRenderer on the CPU, or EGL)."""

from __future__ import annotations

import math
import pkgutil
import warnings

import cv2
import numpy as np
from numpy.typing import NDArray

from racing.errors import RacingError
from racing.sensing.camera_config import CameraConfig
from racing.sim.bullet import pybullet
from racing.sim.world import World


def _load_egl(client: object) -> bool:
    """Load PyBullet's EGL plugin into a client; False when it is not available."""
    loader = pkgutil.get_loader("eglRenderer")
    if loader is None:
        return False
    filename = loader.get_filename()  # type: ignore[attr-defined]
    plugin = client.loadPlugin(filename, "_eglRendererPlugin")  # type: ignore[attr-defined]
    return bool(plugin >= 0)


class BulletCamera:
    """The reference camera: PyBullet's TinyRenderer (CPU) or its EGL renderer."""

    def __init__(self, config: CameraConfig, world: World) -> None:
        self.config = config
        self._renderer = pybullet.ER_TINY_RENDERER
        if config.renderer in ("egl", "auto"):
            if _load_egl(world.client):
                self._renderer = pybullet.ER_BULLET_HARDWARE_OPENGL
            elif config.renderer == "egl":
                raise RacingError(
                    "camera renderer 'egl': PyBullet's EGL plugin did not load (no GPU or EGL "
                    "driver); use renderer 'fast' (the default), or 'auto' to fall back to "
                    "TinyRenderer with a warning"
                )
            else:
                warnings.warn(
                    "EGL renderer unavailable; using TinyRenderer", RuntimeWarning, stacklevel=2
                )
        self._projection = pybullet.computeProjectionMatrixFOV(
            fov=math.degrees(config.fov_v),
            aspect=config.width / config.height,
            nearVal=config.near,
            farVal=config.far,
        )

    def capture(
        self,
        world: World,
        eye: NDArray[np.float64],
        forward: NDArray[np.float64],
        segmentation: bool = False,
    ) -> tuple[NDArray[np.uint8], NDArray[np.int64] | None]:
        """PyBullet's RGBA image (H, W, 4) from an eye and view direction, and with
        ``segmentation`` its segmentation buffer (H, W): which body each pixel shows, the
        ground truth a renderer's classes are checked against."""
        cfg = self.config
        view = pybullet.computeViewMatrix(
            cameraEyePosition=eye.tolist(),
            cameraTargetPosition=(eye + forward).tolist(),
            cameraUpVector=[0.0, 0.0, 1.0],
        )
        _, _, rgba, _, seg = world.client.getCameraImage(
            cfg.width,
            cfg.height,
            viewMatrix=view,
            projectionMatrix=self._projection,
            renderer=self._renderer,
            shadow=0,
            lightDirection=[0.3, 0.2, 1.0],
            flags=0 if segmentation else pybullet.ER_NO_SEGMENTATION_MASK,
        )
        img = np.asarray(rgba, dtype=np.uint8).reshape(cfg.height, cfg.width, 4)
        if not segmentation:
            return img, None
        return img, np.asarray(seg, dtype=np.int64).reshape(cfg.height, cfg.width)

    def render_rgb(
        self, world: World, eye: NDArray[np.float64], forward: NDArray[np.float64]
    ) -> NDArray[np.uint8]:
        """RGB image (H, W, 3) from an arbitrary eye and view direction."""
        img, _ = self.capture(world, eye, forward)
        return np.ascontiguousarray(img[:, :, :3])

    def render(self, world: World, car_index: int) -> NDArray[np.uint8]:
        """The car's on-board view, uint8 (H, W, C); stereo lenses stack on the channel axis."""
        cfg = self.config
        frames = []
        for eye, forward in cfg.lens_poses(world.car_state(car_index)):
            rgb = self.render_rgb(world, eye, forward)
            if cfg.grayscale:
                frames.append(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)[:, :, None])
            else:
                frames.append(rgb)
        return np.concatenate(frames, axis=2)
