"""The small-input fast paths of Track give the batch (vectorised) paths' results.

``project`` of one point, ``on_track`` of up to 8 points, ``pose_at`` of up to
8 distances, ``lane_lateral`` of one distance and ``wheel_positions`` of
scalars run in pure Python on look-up tables; each is compared here with the
numpy batch path on thousands of points per track: every shipped track, every
real DeepRacer track (the open Straight included) and a dense circle, with
points on and off the road, far outside the look-up grid, on and a hair off
the borders, on waypoints, on grid-cell corners and around a loop's wrap-around.
Results that need no trigonometry must be bit-identical; the others agree to
1e-12 (numpy's and libm's sin / cos may differ in the last bit).

Every track gets every kind of query point. The shipped tracks, the dense
circle and the real tracks of a kind of their own (open, clockwise, border
points off their centre point, a bowtie, widths that vary, repeated rows) get
the full sets; the other real tracks (mostly the _cw / _ccw variants of the
same layouts) a sixth as many points each, which keeps this file to about a
fifth of its former time.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from racing.drivers.pure_pursuit import pure_pursuit
from racing.sim.track import Track, get_track
from tests.paths import DEEPRACER_ROUTES as ROUTES
from tests.sim.test_track import circle_array

REAL = sorted(p.stem for p in ROUTES.glob("*.npy"))
SHIPPED = ["oval", "reinvent2018", "hairpins"]
TRIG_ATOL = 1e-12
#: Real tracks queried with the full point sets (each a kind of its own).
FULL = {
    "Straight_track",  # open
    "2022_reinvent_champ_cw",  # clockwise: inner on the right
    "Tokyo_Training_track",  # border points along the track from their centre point
    "Bowtie_track",
    "AWS_track",  # width 0.61-1.98 m
    "Austin",
    "reInvent2019_track",  # a repeated row
    "Canada_Training",
}
SAMPLED = 1 / 6


def _n(track: Track, m: int) -> int:
    """How many points of a kind ``track`` gets: all ``m``, or a sixth for a sampled track."""
    full = track.name in FULL or track.name not in REAL
    return m if full else max(16, int(m * SAMPLED))


def _load(name: str) -> Track:
    if name == "dense_circle":
        return Track.from_array(circle_array(n=1200), name="circle")
    return get_track(name)  # DeepRacer names are shipped track names


@pytest.fixture(scope="module", params=SHIPPED + REAL + ["dense_circle"])
def track(request: pytest.FixtureRequest) -> Track:
    return _load(request.param)


def test_all_real_routes_are_covered() -> None:
    assert len(REAL) == 127 and set(REAL) >= FULL


def _query_points(track: Track, rng: np.random.Generator, m: int) -> np.ndarray:
    """Points of every kind the fast paths must handle, shape (k, 2), k about 2.5 m.

    A dense track (thousands of segments) gets a quarter as many: the batch
    reference is an (M, segments) computation.
    """
    if len(track.center) > 1000:
        m //= 4
    border = np.concatenate([track.inner, track.outer])
    lo, hi = border.min(axis=0), border.max(axis=0)
    size = float(np.max(hi - lo))
    margin = max(1.0, 0.25 * size)

    def some(points: np.ndarray) -> np.ndarray:  # at most m // 8 of them (dense tracks)
        return points[np.sort(rng.permutation(len(points))[: m // 8])]

    parts = [
        # Uniform over and well beyond the look-up grid (which ends `margin` out).
        rng.uniform(lo - 1.5 * margin, hi + 1.5 * margin, (m // 4, 2)),
        # On the waypoints and segment midpoints of all three polylines.
        some(track.center),
        some(border),
        some(0.5 * (border[1:] + border[:-1])),
        some(0.5 * (track.center[1:] + track.center[:-1])),
    ]
    # Across the road and up to 60 % beyond a border, anywhere along it.
    dist = rng.uniform(0, track.length, m // 4)
    side = rng.uniform(-1.6, 1.6, m // 4)
    hw_left = 2 * np.abs(track.lane_lateral("inner" if track.inner_is_left else "outer", dist))
    hw_right = 2 * np.abs(track.lane_lateral("outer" if track.inner_is_left else "inner", dist))
    x, y, _ = track.pose_at(dist, np.where(side >= 0, side * hw_left, side * hw_right))
    parts.append(np.stack([x, y], axis=1))
    # Around the wrap-around (or the ends of an open track).
    ends = np.concatenate(
        [rng.uniform(-0.4, 0.4, m // 8), track.length + rng.uniform(-0.4, 0.4, m // 8)]
    )
    x, y, _ = track.pose_at(ends, rng.uniform(-0.5, 0.5, len(ends)))
    parts.append(np.stack([x, y], axis=1))
    # A hair inside and outside the borders: the on-border tolerance is 1e-9 * length.
    k = rng.integers(0, len(border) - 1, m // 8)
    a, b = border[k], border[k + 1]  # (the inner-to-outer jump is a harmless extra segment)
    u = rng.uniform(0, 1, (len(k), 1))
    on_edge = a + u * (b - a)
    normal = np.stack([-(b - a)[:, 1], (b - a)[:, 0]], axis=1)
    norm = np.linalg.norm(normal, axis=1, keepdims=True)
    normal = np.divide(normal, norm, out=np.zeros_like(normal), where=norm > 0)
    eps = 1e-9 * max(track.length, 1.0)
    for scale in (0.0, 0.5, 0.999, 1.001, 2.0, -0.5, -1.001, 1e3):
        parts.append(on_edge + scale * eps * normal)
    # Corners and edges of the nearest-segment grid cells.
    gx = track._grid_x0 + track._cell * rng.integers(0, track._grid_nx, m // 8)
    gy = track._grid_y0 + track._cell * rng.integers(0, track._grid_ny, m // 8)
    parts.append(np.stack([gx, gy], axis=1))
    parts.append(np.stack([gx + 0.5 * track._cell, gy], axis=1))
    return np.concatenate(parts)


def test_project_one_point_matches_batch(track: Track) -> None:
    pts = _query_points(track, np.random.default_rng(1), _n(track, 900))
    batch = track.project(pts)
    fast = [track.project(p) for p in pts]
    for field in batch._fields:
        got = np.stack([getattr(f, field) for f in fast])
        want = getattr(batch, field)
        assert got.dtype == want.dtype, field
        assert np.array_equal(got, want), (
            field,
            np.flatnonzero((got != want).reshape(len(pts), -1).any(axis=1))[:5],
        )
    one = fast[0]
    assert all(
        np.asarray(getattr(one, f)).shape == getattr(batch, f).shape[1:] for f in batch._fields
    )
    assert isinstance(one.progress, np.ndarray) and one.progress.ndim == 0
    # The scalar form the envs use step by step: the same values as Python scalars.
    for p, f in zip(pts[::7], fast[::7], strict=True):
        scalar = track.project_point(float(p[0]), float(p[1]))
        for field in batch._fields:
            got, want = getattr(scalar, field), getattr(f, field)
            assert np.array_equal(np.asarray(got), want), field
            assert not isinstance(got, np.ndarray), field
    # The pure-pursuit helper is the same projection distance.
    along = np.array([track._along(float(x), float(y)) for x, y in pts])
    assert np.array_equal(along, batch.projection_distance)


def test_on_track_few_points_match_batch(track: Track) -> None:
    pts = _query_points(track, np.random.default_rng(2), _n(track, 900))
    want = track._on_track_batch(pts)
    assert want.any() and not want.all()
    one = np.array([bool(track.on_track(p)) for p in pts])
    assert np.array_equal(one, want)
    n4 = len(pts) // 4 * 4
    four = np.concatenate([track.on_track(pts[i : i + 4]) for i in range(0, n4, 4)])
    assert np.array_equal(four, want[:n4])
    assert np.array_equal(track.on_track(pts), want)  # more than 8 points: the batch path
    assert track.on_track(pts[0]).shape == () and track.on_track(pts[:4]).shape == (4,)
    assert track.on_track(pts[:6].reshape(3, 2, 2)).shape == (3, 2)


def test_wheels_and_all_wheels_on_track_match_batch(track: Track) -> None:
    rng = np.random.default_rng(3)
    pts = _query_points(track, rng, _n(track, 320))
    yaws = rng.uniform(-4, 4, len(pts))
    for (x, y), yaw in zip(pts, yaws, strict=True):
        fast = Track.wheel_positions(x, y, yaw, 0.3, 0.2)
        yaw_1 = np.array([yaw])  # an array yaw takes the numpy path
        batch = Track.wheel_positions(x, y, yaw_1, 0.3, 0.2)  # type: ignore[arg-type]
        assert fast.shape == (4, 2) and fast.dtype == np.float64
        np.testing.assert_allclose(fast, batch, rtol=0, atol=TRIG_ATOL)
        assert np.array_equal(track.on_track(fast), track._on_track_batch(fast))
        assert track.all_wheels_on_track(x, y, yaw) == bool(track._on_track_batch(fast).all())
        four = track.wheels_on_track(float(x), float(y), float(yaw), 0.3, 0.2)
        assert four == tuple(bool(v) for v in track._on_track_batch(fast))
        assert all(type(v) is bool for v in four)


def test_pose_at_few_distances_matches_batch(track: Track) -> None:
    rng = np.random.default_rng(4)
    length = track.length
    d = np.concatenate(
        [
            rng.uniform(-0.5 * length, 1.5 * length, _n(track, 2000)),
            track.cumulative,
            [0.0, -0.0, length, -1e-300, -1e-12, length + 1e-12, length - 1e-12, 2 * length],
        ]
    )
    lat = rng.uniform(-0.5, 0.5, len(d))
    bx, by, byaw = track.pose_at(d, lat)
    b0x, b0y, b0yaw = track.pose_at(d)
    fast = np.array(
        [[float(v) for v in track.pose_at(di, li)] for di, li in zip(d, lat, strict=True)]
    )
    np.testing.assert_allclose(fast, np.stack([bx, by, byaw], axis=1), rtol=0, atol=TRIG_ATOL)
    fast0 = np.array([[float(v) for v in track.pose_at(float(di))] for di in d])
    np.testing.assert_allclose(fast0, np.stack([b0x, b0y, b0yaw], axis=1), rtol=0, atol=TRIG_ATOL)
    helper = np.array(
        [track._pose_one(float(di), float(li)) for di, li in zip(d, lat, strict=True)]
    )
    np.testing.assert_allclose(helper, fast, rtol=0, atol=0)
    scalar = [track.pose_point(float(di), float(li)) for di, li in zip(d, lat, strict=True)]
    assert all(type(v) is float for row in scalar[:20] for v in row)
    np.testing.assert_allclose(np.array(scalar), fast, rtol=0, atol=0)
    # Five distances, with a scalar and with a per-distance lateral offset.
    for i in range(0, 200, 5):
        five = d[i : i + 5]
        for la in (0.1, lat[i : i + 5]):
            got = np.stack(track.pose_at(five, la))
            assert got.shape == (3, 5)
            # Ten values (the five twice) are beyond the fast path's size.
            want = np.stack(
                track.pose_at(np.tile(five, 2), la if np.ndim(la) == 0 else np.tile(la, 2))
            )[:, :5]
            np.testing.assert_allclose(got, want, rtol=0, atol=TRIG_ATOL)
    x, _, _ = track.pose_at(1.0)
    assert x.shape == () and isinstance(x, np.ndarray) and x.dtype == np.float64


def test_lane_lateral_one_distance_matches_batch(track: Track) -> None:
    rng = np.random.default_rng(5)
    d = np.concatenate(
        [rng.uniform(-0.5 * track.length, 1.5 * track.length, _n(track, 1500)), track.cumulative]
    )
    for lane in ("inner", "outer", "center"):
        batch = track.lane_lateral(lane, d)
        fast = np.array([track.lane_lateral(lane, float(di)) for di in d])
        assert np.array_equal(fast, batch), lane
        one = track.lane_lateral(lane, 1.0)
        assert isinstance(one, np.ndarray) and one.shape == () and one.dtype == np.float64


def test_non_finite_and_odd_inputs_take_the_batch_path() -> None:
    track = get_track("oval")
    p = track.project(np.array([np.nan, 0.0]))
    assert np.isnan(p.distance_from_center)
    with np.errstate(invalid="ignore"):
        assert not track.on_track(np.array([np.inf, 0.0]))
        assert not track.on_track(np.array([0.0, np.nan]))
    x, _, _ = track.pose_at(np.nan)
    assert np.isnan(x)
    assert np.isnan(track.pose_point(math.nan)[0])
    assert np.isnan(track.project_point(math.nan, 0.0).distance_from_center)
    with np.errstate(invalid="ignore"):
        assert track.wheels_on_track(math.inf, 0.0, 0.0) == (False,) * 4
    x32, _, _ = track.pose_at(np.float32(1.3))
    x64, _, _ = track.pose_at(np.array([np.float32(1.3)] * 9, dtype=np.float32))
    assert float(x32) == float(x64[0])
    with pytest.raises(ValueError, match="unknown lane"):
        track.lane_lateral("middle", 1.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="shape"):
        track.on_track(np.zeros(3))


def test_pure_pursuit_uses_the_same_geometry() -> None:
    track = get_track("reinvent2018")
    rng = np.random.default_rng(6)
    for _ in range(50):
        x, y, yaw = (
            float(v) for v in track.pose_at(rng.uniform(0, track.length), rng.uniform(-0.3, 0.3))
        )
        steer, speed = pure_pursuit(track, x, y, yaw, speed=1.2, lookahead=0.6)
        assert speed == 1.2 and abs(steer) <= 30.0
        # Aiming at the look-ahead point from the car's own pose turns towards the lane.
        steer_l, _ = pure_pursuit(track, x, y, yaw, speed=1.0, lateral=0.2)
        steer_r, _ = pure_pursuit(track, x, y, yaw, speed=1.0, lateral=-0.2)
        assert steer_l >= steer_r
