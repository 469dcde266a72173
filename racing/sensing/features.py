"""The privileged per-car state vector: what a centralised critic or a teacher sees.

Pose, velocity and track-relative features, including the centre line ahead
expressed in the car's frame, roughly unit-scaled.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numpy.typing import NDArray

from racing.sim.track import PointProjection, Track, TrackProjection
from racing.sim.world import CarState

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
#: The features an on-car camera can show (two stacked frames): the road relative to
#: the car and the car's own motion through it. The others place the car on the map
#: (position, yaw, world-frame velocity, progress round the lap) or read its steering
#: servo, which no frame shows.
CAMERA_VISIBLE_FEATURES: tuple[str, ...] = (
    "speed",
    "yaw_rate",
    "lateral",
    "heading_error_cos",
    "heading_error_sin",
    "half_width_left",
    "half_width_right",
    *(n for n in CAR_FEATURE_NAMES if n.startswith("ahead_")),
)
#: 1.0 where a feature is camera-visible, else 0.0 (``state_view = "camera"`` multiplies by it).
CAMERA_VIEW_MASK = np.array(
    [1.0 if n in CAMERA_VISIBLE_FEATURES else 0.0 for n in CAR_FEATURE_NAMES], dtype=np.float32
)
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
