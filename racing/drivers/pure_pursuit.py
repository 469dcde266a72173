"""Pure-pursuit steering: follow a point a fixed distance ahead along a track.

Used by tests and by the lane-following bots.  The car is a kinematic bicycle
whose reference point ``(x, y)`` is the car's centre; the pursuit geometry is
applied at the rear axle, ``wheelbase / 2`` behind it.  Steering is in degrees,
positive = turn left (DeepRacer convention).
"""

from __future__ import annotations

import math
from collections.abc import Callable

from racing.errors import RacingError
from racing.sim.track import Track

__all__ = ["pure_pursuit"]

Lateral = float | Callable[[float], float]


def pure_pursuit(
    track: Track,
    x: float,
    y: float,
    yaw: float,
    *,
    speed: float,
    lateral: Lateral = 0.0,
    lookahead: float = 0.5,
    wheelbase: float = 0.165,
    max_steer_deg: float = 30.0,
) -> tuple[float, float]:
    """Steering angle (degrees, + = left) and speed that chase the look-ahead point.

    The target is ``lookahead`` metres along the centre line beyond the car's
    projection, offset sideways by ``lateral`` metres (+ = left); ``lateral``
    may be a function of arc length, e.g. ``lambda d: track.lane_lateral("inner", d)``.
    ``yaw`` is in radians.  The speed is passed through unchanged.
    """
    if lookahead <= 0:
        raise RacingError(f"pure_pursuit: lookahead must be > 0, got {lookahead}")
    if wheelbase <= 0:
        raise RacingError(f"pure_pursuit: wheelbase must be > 0, got {wheelbase}")
    cos_yaw, sin_yaw = math.cos(yaw), math.sin(yaw)
    rear_x = x - 0.5 * wheelbase * cos_yaw
    rear_y = y - 0.5 * wheelbase * sin_yaw
    # Track's one-point fast paths: the same floats as project() / pose_at(), without arrays.
    along = track._along(float(x), float(y))
    target_d = along + lookahead
    offset = float(lateral(target_d)) if callable(lateral) else float(lateral)
    if math.isfinite(target_d) and math.isfinite(offset):
        tx, ty, _ = track._pose_one(target_d, offset)
    else:
        tx, ty = (float(v) for v in track.pose_at(target_d, offset)[:2])
    dx, dy = tx - rear_x, ty - rear_y
    # Target in the car frame: forward and left components.
    fwd = cos_yaw * dx + sin_yaw * dy
    left = -sin_yaw * dx + cos_yaw * dy
    dist2 = fwd * fwd + left * left
    if dist2 < 1e-12:
        return 0.0, float(speed)
    # Arc through the rear axle and the target: curvature = 2 * left / distance^2.
    curvature = 2.0 * left / dist2
    steer = math.degrees(math.atan(wheelbase * curvature))
    if fwd < 0:  # target behind: turn as hard as possible towards it
        steer = math.copysign(max_steer_deg, left if left != 0 else 1.0)
    steer = max(-max_steer_deg, min(max_steer_deg, steer))
    return steer, float(speed)
