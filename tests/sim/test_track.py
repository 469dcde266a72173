"""Track geometry against analytic values (circle) and brute force (hairpins)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from racing.sim.track import Track, get_track

R, W = 3.0, 0.8
N_CIRCLE = 4000  # chord sag R (pi / N)^2 / 2 ~ 1e-6 m, below the 1e-6 relative tolerance


def circle_array(radius: float = R, width: float = W, n: int = N_CIRCLE) -> np.ndarray:
    """Counter-clockwise circle starting at angle 0, inner border inside, last row = first."""
    theta = 2 * np.pi * np.arange(n + 1) / n
    ring = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    data = np.concatenate(
        [radius * ring, (radius - width / 2) * ring, (radius + width / 2) * ring], axis=1
    )
    data[-1] = data[0]
    return data


@pytest.fixture(scope="module")
def circle() -> Track:
    return Track.from_array(circle_array(), name="circle")


def _random_polar(rng: np.random.Generator, m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points at exact analytic positions of the polygonal circle.

    Half of them lie on the radial line through a segment's midpoint (anywhere
    across the road), where the perpendicular to the chord is radial, so the
    nearest-segment projection and the analytic circle agree exactly.  The
    other half lie on the centre circle at any angle.  (Off the centre line at
    an arbitrary angle the chord's perpendicular is up to pi / N off radial:
    an along-track error of |r - R| pi / N, which is a property of a polygonal
    centre line, checked separately below.)
    """
    half = m // 2
    k = rng.integers(1, N_CIRCLE - 1, half)
    phi_mid = (k + 0.5) * 2 * np.pi / N_CIRCLE
    r_mid = R + rng.uniform(-0.35, 0.35, half)
    phi_on = rng.uniform(0.01, 2 * np.pi - 0.01, m - half)
    phi = np.concatenate([phi_mid, phi_on])
    r = np.concatenate([r_mid, np.full(m - half, R)])
    xy = np.stack([r * np.cos(phi), r * np.sin(phi)], axis=1)
    return xy, r, phi


def test_circle_matches_analytic_values(circle: Track) -> None:
    rng = np.random.default_rng(0)
    xy, r, phi = _random_polar(rng, 500)
    p = circle.project(xy)
    assert circle.closed
    assert circle.length == pytest.approx(2 * np.pi * R, rel=1e-6)
    np.testing.assert_allclose(p.progress, 100 * phi / (2 * np.pi), rtol=0, atol=1e-6 * 100)
    np.testing.assert_allclose(p.projection_distance, R * phi, rtol=0, atol=1e-6 * R)
    np.testing.assert_allclose(p.distance_from_center, np.abs(r - R), rtol=0, atol=1e-6 * R)
    np.testing.assert_allclose(p.lateral, R - r, rtol=0, atol=1e-6 * R)  # left = inside
    np.testing.assert_array_equal(p.is_left_of_center, r < R)
    want_heading = np.degrees(phi + np.pi / 2)
    diff = (p.heading - want_heading + 180) % 360 - 180
    np.testing.assert_allclose(diff, 0, atol=1e-6 * 180)
    assert np.all((p.heading > -180) & (p.heading <= 180))
    np.testing.assert_allclose(p.track_width, W, rtol=1e-9)
    np.testing.assert_allclose(p.half_width_left, W / 2, rtol=1e-9)
    np.testing.assert_allclose(p.half_width_right, W / 2, rtol=1e-9)
    assert np.all(circle.on_track(xy) == (np.abs(r - R) <= W / 2))


def test_circle_anywhere_within_polygon_error(circle: Track) -> None:
    rng = np.random.default_rng(3)
    phi = rng.uniform(0.01, 2 * np.pi - 0.01, 500)
    r = R + rng.uniform(-0.6, 0.6, 500)
    p = circle.project(np.stack([r * np.cos(phi), r * np.sin(phi)], axis=1))
    bound = np.abs(r - R) * np.pi / N_CIRCLE + 1e-6 * R  # perpendicular vs radial, see above
    assert np.all(np.abs(p.projection_distance - R * phi) <= bound)
    np.testing.assert_allclose(p.distance_from_center, np.abs(r - R), atol=1e-6 * R)
    np.testing.assert_array_equal(p.is_left_of_center, r < R)
    assert np.all(
        circle.on_track(np.stack([r * np.cos(phi), r * np.sin(phi)], axis=1))
        == (np.abs(r - R) <= W / 2)
    )


def test_progress_wraps_across_start_line(circle: Track) -> None:
    eps = 1e-3
    before = circle.project(np.array([R * math.cos(-eps), R * math.sin(-eps)]))
    after = circle.project(np.array([R * math.cos(eps), R * math.sin(eps)]))
    assert 99.9 < float(before.progress) < 100.0
    assert 0.0 <= float(after.progress) < 0.1
    start = circle.project(circle.center[0])
    assert float(start.progress) == pytest.approx(0.0, abs=1e-9)
    # The wrap-around segment (last row -> repeated first row) is used near the line.
    assert int(before.segment) == len(circle.center) - 2
    np.testing.assert_array_equal(before.closest_waypoints, [len(circle.center) - 2, 0])
    np.testing.assert_array_equal(after.closest_waypoints, [0, 1])


def test_vectorised_equals_per_point(circle: Track) -> None:
    hairpins = get_track("hairpins")
    rng = np.random.default_rng(1)
    for track in (circle, hairpins):
        lo, hi = track.center.min(axis=0) - 0.5, track.center.max(axis=0) + 0.5
        pts = rng.uniform(lo, hi, size=(40, 2))
        batch = track.project(pts)
        for i, pt in enumerate(pts):
            one = track.project(pt)
            for field, value in one._asdict().items():
                np.testing.assert_array_equal(value, getattr(batch, field)[i], err_msg=field)
        grid = track.project(pts.reshape(4, 10, 2))
        assert grid.progress.shape == (4, 10)
        assert grid.closest_waypoints.shape == (4, 10, 2)
        np.testing.assert_array_equal(track.on_track(pts), [track.on_track(p) for p in pts])


def test_single_point_gives_0d_fields(circle: Track) -> None:
    p = circle.project(np.array([R, 0.1]))
    assert p.progress.shape == ()
    assert p.closest_waypoints.shape == (2,)
    assert p.is_left_of_center.dtype == bool


def _brute_force(track: Track, pt: np.ndarray) -> tuple[float, float]:
    """Exact nearest distance and arc position, one segment at a time."""
    best = (math.inf, 0.0)
    for s in range(len(track.center) - 1):
        a, b = track.center[s], track.center[s + 1]
        seg = b - a
        L2 = float(seg @ seg)
        if L2 == 0:
            continue
        t = min(1.0, max(0.0, float((pt - a) @ seg) / L2))
        d = float(np.linalg.norm(pt - (a + t * seg)))
        if d < best[0]:
            best = (d, float(track.cumulative[s] + t * math.sqrt(L2)))
    return best


def test_projection_is_exact_on_hairpins() -> None:
    track = get_track("hairpins")
    rng = np.random.default_rng(2)
    d = rng.uniform(0, track.length, 120)
    lat = rng.uniform(-0.5, 0.5, 120)
    x, y, _ = track.pose_at(d, lat)
    pts = np.stack([x, y], axis=1)
    p = track.project(pts)
    for i, pt in enumerate(pts):
        dist, along = _brute_force(track, pt)
        assert p.distance_from_center[i] == pytest.approx(dist, abs=1e-12)
        assert p.projection_distance[i] == pytest.approx(along % track.length, abs=1e-9)
    # Points on the road project to the leg they were placed on, not a neighbouring one.
    gap = (p.projection_distance - d + track.length / 2) % track.length - track.length / 2
    # (Lateral offsets follow the smooth normal, the projection the chord's: a few cm apart.)
    assert np.abs(gap).max() < 0.1
    np.testing.assert_allclose(p.lateral, lat, atol=0.02)


def test_pose_at_round_trip_and_wrap() -> None:
    track = get_track("reinvent2018")
    d = np.linspace(0, track.length, 97, endpoint=False)
    x, y, yaw = track.pose_at(d, 0.1)
    p = track.project(np.stack([x, y], axis=1))
    np.testing.assert_allclose(p.projection_distance, d, atol=0.02)
    np.testing.assert_allclose(p.lateral, 0.1, atol=0.005)
    x_c, y_c, yaw_c = track.pose_at(d)
    on_centre = track.project(np.stack([x_c, y_c], axis=1))
    np.testing.assert_allclose(np.degrees(yaw_c), on_centre.heading, atol=1e-6)
    np.testing.assert_allclose(on_centre.projection_distance, d, atol=1e-9)
    np.testing.assert_allclose(yaw, yaw_c)
    x2, y2, yaw2 = track.pose_at(d + track.length, 0.1)
    np.testing.assert_allclose(x2, x, atol=1e-9)
    np.testing.assert_allclose(y2, y, atol=1e-9)
    np.testing.assert_allclose(yaw2, yaw, atol=1e-9)
    x0, y0, _ = track.pose_at(0.0)
    np.testing.assert_allclose([float(x0), float(y0)], track.center[0])
    assert float(x0) == pytest.approx(float(track.pose_at(track.length)[0]))


def test_pose_at_clips_on_open_track() -> None:
    data = circle_array(n=40)[:21]  # half a circle: open
    track = Track.from_array(data, name="half")
    assert not track.closed
    x, y, _ = track.pose_at(np.array([-1.0, track.length + 1.0]))
    np.testing.assert_allclose(np.stack([x, y], axis=1), track.center[[0, -1]], atol=1e-12)
    assert float(track.project(track.center[-1]).progress) == pytest.approx(100.0)
    # Beyond either end of an open track is off the road.
    assert not track.on_track(track.center[0] - np.array([0.0, 0.05]))
    assert not track.on_track(track.center[-1] - np.array([0.0, 0.05]))
    assert track.on_track(track.center[-1])


def test_on_track_borders_inclusive(circle: Track) -> None:
    assert np.all(circle.on_track(circle.inner[::50]))
    assert np.all(circle.on_track(circle.outer[::50]))
    assert not np.any(circle.on_track(circle.inner[::50] * 0.99))
    assert not np.any(circle.on_track(circle.outer[::50] * 1.01))


def test_wheels(circle: Track) -> None:
    wheels = Track.wheel_positions(1.0, 2.0, math.pi / 2, length=0.3, width=0.2)
    np.testing.assert_allclose(
        wheels, [[0.9, 2.15], [1.1, 2.15], [0.9, 1.85], [1.1, 1.85]], atol=1e-12
    )
    assert circle.all_wheels_on_track(R, 0.0, math.pi / 2)
    # Centre on the road but the outer wheels over the border.
    assert circle.on_track(np.array([R + W / 2 - 0.05, 0.0]))
    assert not circle.all_wheels_on_track(R + W / 2 - 0.05, 0.0, math.pi / 2)


def test_lanes() -> None:
    track = get_track("oval")
    np.testing.assert_allclose(track.lane("inner"), (track.center + track.inner) / 2)
    np.testing.assert_allclose(track.lane("outer"), (track.center + track.outer) / 2)
    np.testing.assert_allclose(track.lane("center"), track.center)
    d = track.cumulative
    for which in ("inner", "outer"):
        lat = track.lane_lateral(which, d)
        x, y, _ = track.pose_at(d, lat)
        np.testing.assert_allclose(np.stack([x, y], axis=1), track.lane(which), atol=5e-3)
    np.testing.assert_allclose(track.lane_lateral("inner", d), 0.19, atol=1e-3)
    np.testing.assert_allclose(track.lane_lateral("outer", d), -0.19, atol=1e-3)
    np.testing.assert_allclose(track.lane_lateral("center", d), 0.0)
    with pytest.raises(ValueError, match="unknown lane"):
        track.lane("middle")  # type: ignore[arg-type]


def test_to_array_round_trip() -> None:
    track = get_track("hairpins")
    again = Track.from_array(track.to_array(), name="again")
    np.testing.assert_array_equal(again.to_array(), track.to_array())
    assert again.length == track.length
    assert track.waypoints is track.center
    assert track.cumulative.shape == (len(track.center),)
    assert track.cumulative[-1] == track.length
