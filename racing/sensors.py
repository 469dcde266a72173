"""What a car senses: its on-car front camera and a privileged state vector.

The camera sits behind one small interface, :class:`CameraRenderer`: given the
world and a car it returns a uint8 image (H, W, C). :class:`BulletCamera` is
the reference implementation on PyBullet's own renderers (TinyRenderer, or EGL
when its plugin loads); faster renderers plug in behind the same interface.

The privileged state (:func:`car_features`) is what a centralised critic or a
fast state-based experiment sees: pose, velocity and track-relative features,
including the centre line ahead expressed in the car's frame.
"""

from __future__ import annotations

import functools
import math
import pkgutil
import warnings
from dataclasses import dataclass
from typing import Literal, Protocol

import cv2
import numpy as np
import pybullet
from numpy.typing import NDArray

from racing.track import PointProjection, Track, TrackProjection
from racing.world import CarState, World

RendererName = Literal["fast", "tiny", "egl", "auto"]


@dataclass(frozen=True)
class CameraConfig:
    """On-car camera. Defaults follow DeepRacer: 160x120 grayscale, ~1.13 rad horizontal FOV."""

    width: int = 160
    height: int = 120
    fov_h: float = 1.13  # radians, horizontal
    grayscale: bool = True
    stereo: bool = False
    stereo_baseline: float = 0.06  # metres between the two lenses
    mount_forward: float = 0.14  # metres ahead of the car centre
    mount_height: float = 0.14  # metres above the road (the car body is 0.12 m tall)
    pitch_deg: float = -18.0  # negative looks down at the road
    near: float = 0.03
    far: float = 12.0
    # "fast": racing.fast_camera (homographies + ray-cast boxes, agrees with "tiny");
    # "tiny"/"egl"/"auto": PyBullet's own renderers, the reference.
    renderer: RendererName = "fast"

    def __post_init__(self) -> None:
        if self.width < 8 or self.height < 8:
            raise ValueError(
                f"camera resolution must be at least 8x8, got {self.width}x{self.height}"
            )
        if not 0.1 < self.fov_h < math.pi:
            raise ValueError(f"camera fov_h must be in (0.1, pi) radians, got {self.fov_h}")
        if self.renderer not in ("fast", "tiny", "egl", "auto"):
            raise ValueError(
                f"camera renderer must be 'fast', 'tiny', 'egl' or 'auto', got {self.renderer!r}"
            )

    @property
    def channels(self) -> int:
        per_lens = 1 if self.grayscale else 3
        return per_lens * (2 if self.stereo else 1)

    @property
    def fov_v(self) -> float:
        return 2.0 * math.atan(math.tan(self.fov_h / 2.0) * self.height / self.width)

    def lens_poses(self, state: CarState) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:
        """World-frame (eye, forward direction) of each lens for a car state."""
        c, s = math.cos(state.yaw), math.sin(state.yaw)
        pitch = math.radians(self.pitch_deg)
        forward = np.array([math.cos(pitch) * c, math.cos(pitch) * s, math.sin(pitch)])
        base = np.array(
            [state.x + self.mount_forward * c, state.y + self.mount_forward * s, self.mount_height]
        )
        if not self.stereo:
            return [(base, forward)]
        left = np.array([-s, c, 0.0]) * (self.stereo_baseline / 2)
        return [(base + left, forward), (base - left, forward)]


class CameraRenderer(Protocol):
    """Renders the on-car view of one car as uint8 (H, W, C)."""

    config: CameraConfig

    def render(self, world: World, car_index: int) -> NDArray[np.uint8]: ...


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
                raise RuntimeError(
                    "camera renderer 'egl' requested but PyBullet's EGL plugin did not load"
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

    def render_rgb(
        self, world: World, eye: NDArray[np.float64], forward: NDArray[np.float64]
    ) -> NDArray[np.uint8]:
        """RGB image (H, W, 3) from an arbitrary eye and view direction."""
        cfg = self.config
        view = pybullet.computeViewMatrix(
            cameraEyePosition=eye.tolist(),
            cameraTargetPosition=(eye + forward).tolist(),
            cameraUpVector=[0.0, 0.0, 1.0],
        )
        _, _, rgba, _, _ = world.client.getCameraImage(
            cfg.width,
            cfg.height,
            viewMatrix=view,
            projectionMatrix=self._projection,
            renderer=self._renderer,
            shadow=0,
            lightDirection=[0.3, 0.2, 1.0],
            flags=pybullet.ER_NO_SEGMENTATION_MASK,
        )
        img = np.asarray(rgba, dtype=np.uint8).reshape(cfg.height, cfg.width, 4)
        return np.ascontiguousarray(img[:, :, :3])

    def render(self, world: World, car_index: int) -> NDArray[np.uint8]:
        cfg = self.config
        frames = []
        for eye, forward in cfg.lens_poses(world.car_state(car_index)):
            rgb = self.render_rgb(world, eye, forward)
            if cfg.grayscale:
                frames.append(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)[:, :, None])
            else:
                frames.append(rgb)
        return np.concatenate(frames, axis=2)


def make_camera(config: CameraConfig, world: World) -> CameraRenderer:
    """The camera renderer for a config (one place to switch implementations)."""
    if config.renderer == "fast":
        from racing.fast_camera import FastCamera  # local: fast_camera imports this module

        return FastCamera(config, world)
    return BulletCamera(config, world)


# ---------------------------------------------------------------------- state
LOOKAHEAD_DISTANCES = (0.5, 1.0, 1.5, 2.0, 3.0)
CAR_FEATURE_NAMES: tuple[str, ...] = (
    "x",
    "y",
    "cos_yaw",
    "sin_yaw",
    "vx",
    "vy",
    "speed",
    "yaw_rate",
    "steering",
    "progress_cos",
    "progress_sin",
    "lateral",
    "heading_error_cos",
    "heading_error_sin",
    "half_width_left",
    "half_width_right",
    *(f"ahead_{d:g}m_{axis}" for d in LOOKAHEAD_DISTANCES for axis in ("fwd", "left")),
)
CAR_FEATURE_DIM = len(CAR_FEATURE_NAMES)
FEATURE_BOUND = 50.0  # features are clipped to +-this (they are about unit-scaled on the track)


@functools.lru_cache(maxsize=32)
def _track_frame(track: Track) -> tuple[NDArray[np.float64], float]:
    """Centre and half-extent of a track, to scale positions to about [-1, 1]."""
    scale = max(float(np.ptp(track.center[:, 0])), float(np.ptp(track.center[:, 1])), 1.0) / 2
    return (track.center.max(0) + track.center.min(0)) / 2, scale


def car_features(
    track: Track,
    state: CarState,
    max_speed: float = 4.0,
    proj: TrackProjection | PointProjection | None = None,
) -> NDArray[np.float32]:
    """Privileged per-car state vector (see CAR_FEATURE_NAMES), roughly unit-scaled.
    ``proj``: the car's track projection, when the caller already has it."""
    if proj is None:
        proj = track.project_point(state.x, state.y)
    mid, scale = _track_frame(track)
    dist = float(proj.projection_distance)
    phase = 2.0 * math.pi * dist / track.length
    heading_err = state.yaw - math.radians(float(proj.heading))
    c, s = math.cos(state.yaw), math.sin(state.yaw)
    feats = [
        (state.x - float(mid[0])) / scale,
        (state.y - float(mid[1])) / scale,
        c,
        s,
        state.vx / max_speed,
        state.vy / max_speed,
        state.speed / max_speed,
        state.yaw_rate / 10.0,
        state.steering_deg / 30.0,
        math.cos(phase),
        math.sin(phase),
        float(proj.lateral) / max(float(proj.track_width) / 2, 1e-6),
        math.cos(heading_err),
        math.sin(heading_err),
        float(proj.half_width_left),
        float(proj.half_width_right),
    ]
    for ahead in LOOKAHEAD_DISTANCES:
        ax, ay, _ = track.pose_point(dist + ahead)
        dx, dy = ax - state.x, ay - state.y
        feats.append((c * dx + s * dy) / 3.0)
        feats.append((-s * dx + c * dy) / 3.0)
    out = np.array(feats, dtype=np.float32)
    if max(feats) > FEATURE_BOUND or min(feats) < -FEATURE_BOUND:  # rare: far off the track
        np.clip(out, -FEATURE_BOUND, FEATURE_BOUND, out=out)
    return out
