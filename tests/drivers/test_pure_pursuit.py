"""Pure pursuit drives a kinematic bicycle model round every track without leaving it."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from racing.drivers.pure_pursuit import pure_pursuit
from racing.sim.track import Track, get_track, load_track, shipped_track_names
from tests.paths import CLOSED_REAL_TRACKS as CLOSED_REAL
from tests.paths import DEEPRACER_ROUTES as ROUTES

WHEELBASE = 0.165
DT = 1.0 / 15.0  # DeepRacer's control rate
SUBSTEPS = 8


def _track(name: str) -> Track:
    if name in shipped_track_names():
        return get_track(name)
    return load_track(ROUTES / f"{name}.npy")


def _drive_lap(
    track: Track, speed: float, lateral: float | Callable[[float], float] = 0.0
) -> dict[str, float]:
    """Drive one lap from waypoint 0; return the distance covered and lateral statistics."""
    x, y, yaw = (
        float(v) for v in track.pose_at(0.0, 0.0 if not callable(lateral) else lateral(0.0))
    )
    # The model integrates the rear axle; (x, y) is the car's centre.
    rx, ry = x - 0.5 * WHEELBASE * math.cos(yaw), y - 0.5 * WHEELBASE * math.sin(yaw)
    covered, last = 0.0, float(track.project(np.array([x, y])).projection_distance)
    max_steps = int(2 * track.length / (speed * DT)) + 10
    errors = []
    for _ in range(max_steps):
        steer_deg, v = pure_pursuit(track, x, y, yaw, speed=speed, lateral=lateral)
        assert -30.0 <= steer_deg <= 30.0
        h = DT / SUBSTEPS
        for _ in range(SUBSTEPS):
            rx += v * math.cos(yaw) * h
            ry += v * math.sin(yaw) * h
            yaw += v / WHEELBASE * math.tan(math.radians(steer_deg)) * h
        x, y = rx + 0.5 * WHEELBASE * math.cos(yaw), ry + 0.5 * WHEELBASE * math.sin(yaw)
        assert track.all_wheels_on_track(x, y, yaw), (
            f"{track.name}: left the track at ({x:.2f}, {y:.2f}) after {covered:.2f} m"
        )
        proj = track.project(np.array([x, y]))
        d = float(proj.projection_distance)
        step = (d - last + 0.5 * track.length) % track.length - 0.5 * track.length
        assert step > 0, f"{track.name}: car went backwards"
        covered += step
        last = d
        want = lateral(d) if callable(lateral) else lateral
        errors.append(float(proj.lateral) - want)
        if covered >= track.length:
            break
    err = np.abs(np.asarray(errors))
    return {"covered": covered, "mean_err": float(err.mean()), "max_err": float(err.max())}


@pytest.mark.parametrize("speed", [1.0, 2.0])
@pytest.mark.parametrize("name", ["oval", "reinvent2018", "hairpins", *CLOSED_REAL])
def test_full_lap_on_centre_line(name: str, speed: float) -> None:
    track = _track(name)
    result = _drive_lap(track, speed)
    assert result["covered"] >= track.length
    # Pure pursuit cuts corners a little, but stays near the centre line.
    assert result["mean_err"] < 0.05, result
    assert result["max_err"] < 0.2, result


def test_shipped_tracks_are_all_covered() -> None:
    assert {"oval", "reinvent2018", "hairpins"} <= set(shipped_track_names())


@pytest.mark.parametrize("lane", ["inner", "outer"])
@pytest.mark.parametrize("name", ["oval", "reinvent2018", "hairpins", "reinvent_base"])
def test_follows_lane(name: str, lane: str) -> None:
    track = _track(name)

    def lateral(d: float) -> float:
        return float(track.lane_lateral(lane, d))  # type: ignore[arg-type]

    result = _drive_lap(track, 1.0, lateral)
    assert result["covered"] >= track.length
    assert result["mean_err"] < 0.05, result
    # On average the car is on the requested side: inner is left on these CCW loops.
    side = 1.0 if lane == "inner" else -1.0
    d = np.linspace(0.0, track.length, 200, endpoint=False)
    assert np.all(side * track.lane_lateral(lane, d) > 0.1)  # type: ignore[arg-type]


def test_steers_towards_target_side() -> None:
    track = get_track("oval")
    x, y, yaw = (float(v) for v in track.pose_at(1.0))
    left, _ = pure_pursuit(track, x, y, yaw, speed=1.0, lateral=0.2)
    right, _ = pure_pursuit(track, x, y, yaw, speed=1.0, lateral=-0.2)
    straight, v = pure_pursuit(track, x, y, yaw, speed=1.5, lateral=0.0)
    assert left > 0 > right
    assert v == 1.5
    assert abs(straight) < abs(left)


def test_steering_is_clipped() -> None:
    track = get_track("oval")
    x, y, yaw = (float(v) for v in track.pose_at(1.0))
    steer, _ = pure_pursuit(track, x, y, yaw + math.pi / 2, speed=1.0, max_steer_deg=20.0)
    assert steer == pytest.approx(-20.0)


def test_rejects_bad_lookahead() -> None:
    track = get_track("oval")
    with pytest.raises(ValueError, match="lookahead"):
        pure_pursuit(track, 0.0, 0.0, 0.0, speed=1.0, lookahead=0.0)
