"""Loading route files: real DeepRacer tracks, shipped tracks, corrupted files, start poses."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from racing.sim.track import Track, TrackFormatError, get_track, load_track, shipped_track_names
from tests.paths import DEEPRACER_ROUTES as ROUTES

REAL = {
    "reinvent_base": True,
    "reInvent2019_track": True,
    "Oval_track": True,
    "Bowtie_track": True,
    "2022_summit_speedway": True,
    "Straight_track": False,
}
SHIPPED = ["oval", "reinvent2018", "hairpins"]


@pytest.mark.parametrize("name", sorted(REAL))
def test_real_track_loads(name: str) -> None:
    track = load_track(ROUTES / f"{name}.npy")
    assert track.name == name
    assert track.closed is REAL[name]
    np.testing.assert_array_equal(track.to_array(), np.load(ROUTES / f"{name}.npy"))
    assert np.all(track.on_track(track.center))
    p = track.project(track.center)
    np.testing.assert_allclose(p.distance_from_center, 0.0, atol=1e-12)
    # Progress increases along the waypoints (repeated rows in the files give equal values).
    body = p.progress[:-1] if track.closed else p.progress
    assert np.all(np.diff(body) >= 0)
    assert body[-1] > 95.0
    if track.closed:
        assert float(p.progress[-1]) == pytest.approx(0.0, abs=1e-9)  # back at the start
    else:
        assert float(p.progress[-1]) == pytest.approx(100.0)
    assert float(p.progress[0]) == pytest.approx(0.0, abs=1e-9)
    # Inner border on the left of the driving direction on these counter-clockwise loops.
    assert track.inner_is_left
    assert np.all(track.project(track.lane("inner")).is_left_of_center)
    assert not np.any(track.project(track.lane("outer")).is_left_of_center)


@pytest.mark.parametrize("name", sorted(REAL) + SHIPPED)
def test_points_beyond_borders_are_off_track(name: str) -> None:
    track = get_track(ROUTES / f"{name}.npy") if name in REAL else get_track(name)
    for border in (track.inner, track.outer):
        out = border - track.center
        out /= np.linalg.norm(out, axis=1, keepdims=True)
        assert not np.any(track.on_track(border + 0.05 * out))
        assert np.all(track.on_track(track.center + 0.9 * (border - track.center)))


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_track(name: str) -> None:
    assert name in shipped_track_names()
    track = get_track(name)
    assert track.closed and track.inner_is_left
    width = np.linalg.norm(track.inner - track.outer, axis=1)
    spacing = np.diff(track.cumulative)
    assert spacing.min() >= 0.15 and spacing.max() <= 0.2
    np.testing.assert_array_equal(track.to_array()[0], track.to_array()[-1])
    expected = {"oval": (18.0, 0.76), "reinvent2018": (17.5, 0.76), "hairpins": (25.0, 1.0)}
    length, w = expected[name]
    assert track.length == pytest.approx(length, abs=0.6)
    np.testing.assert_allclose(width, w, rtol=1e-9)


def _turn_radius(track: Track) -> np.ndarray:
    """Radius of the circle through each three consecutive centre points."""
    a, b, c = track.center[:-2], track.center[1:-1], track.center[2:]
    ab, bc, ca = (np.linalg.norm(u - v, axis=1) for u, v in ((a, b), (b, c), (c, a)))
    cross = np.abs((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])
    with np.errstate(divide="ignore"):
        return ab * bc * ca / (2 * cross)


def test_hairpins_are_tight_but_drivable() -> None:
    track = get_track("hairpins")
    radius = _turn_radius(track)
    assert radius.min() >= 0.5  # a 0.3 m car turns in ~0.3 m
    assert radius.min() > 0.5 * 1.0  # border offset below the radius: borders never fold
    heading = np.unwrap(np.radians(track.project(track.center[:-1]).heading))
    turning = np.diff(heading)
    # Two hairpins: stretches turning 180 degrees within a couple of metres.
    window = round(2.5 / float(np.diff(track.cumulative).mean()))
    sums = np.convolve(turning, np.ones(window), mode="valid")
    assert sums.max() > np.radians(170) and sums.min() < -np.radians(170)
    assert heading[-1] - heading[0] == pytest.approx(2 * np.pi, abs=0.2)


def test_get_track_unknown_name_lists_names() -> None:
    with pytest.raises(ValueError, match="unknown track 'nope'") as info:
        get_track("nope")
    for name in SHIPPED:
        assert name in str(info.value)


def test_get_track_by_path() -> None:
    track = get_track(ROUTES / "Oval_track.npy")
    assert track.name == "Oval_track"
    assert get_track(str(ROUTES / "Oval_track.npy")).length == track.length


# ------------------------------------------------------------------ corrupted files
def _good() -> np.ndarray:
    """A valid closed loop: a 12-gon with a 0.8 m road, counter-clockwise."""
    theta = 2 * np.pi * np.arange(13) / 12
    ring = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    data = np.concatenate([2.0 * ring, 1.6 * ring, 2.4 * ring], axis=1)
    data[-1] = data[0]
    return data


def _spike(d: np.ndarray) -> np.ndarray:
    # Inner vertex 3 pulled across the loop, beyond the far outer border: still on the
    # left of the centre line at row 3, but its segments cross the outer border.
    d[3, 2:4] = d[3, 0:2] * -1.6
    return d


def _loop_in_inner(d: np.ndarray) -> np.ndarray:
    d = np.repeat(d, 1, axis=0)
    d[4, 2:4], d[5, 2:4] = d[5, 2:4].copy(), d[4, 2:4].copy()  # inner zig-zags back
    return d


CORRUPT: dict[str, tuple[Callable[[np.ndarray], np.ndarray], str]] = {
    "one_dim": (lambda d: d.ravel(), r"shape \(N, 6\)"),
    "five_columns": (lambda d: d[:, :5], r"shape \(N, 6\)"),
    "three_dim": (lambda d: d[None], r"shape \(N, 6\)"),
    "nan": (lambda d: np.where(np.arange(6) == 3, np.nan, d), "non-finite"),
    "inf": (lambda d: np.where(np.arange(6) == 0, np.inf, d), "non-finite"),
    "too_few": (lambda d: d[:3], "at least 4"),
    "zero_width": (lambda d: np.concatenate([d[:, :4], d[:, 2:4]], axis=1), "zero track width"),
    "centre_outside": (
        lambda d: np.concatenate([d[:, :2], d[:, 4:6], 1.2 * d[:, 4:6]], axis=1),
        "not between the borders",
    ),
    "swapped": (
        lambda d: np.concatenate([d[:, :2], d[:, 4:6], d[:, 2:4]], axis=1),
        "swapped",
    ),
    "clockwise_swapped": (
        lambda d: np.concatenate([d[::-1, :2], d[::-1, 4:6], d[::-1, 2:4]], axis=1),
        "swapped",
    ),
    "inner_changes_side": (
        lambda d: np.concatenate([d[:6], d[6:9, [0, 1, 4, 5, 2, 3]], d[9:]]),
        "changes side",
    ),
    "borders_cross": (_spike, "borders cross"),
    "inner_crosses_itself": (_loop_in_inner, "inner border crosses itself"),
    "duplicate_point": (
        lambda d: np.insert(d, 5, d[5] + [0, 0, 0.01, 0, 0, 0], axis=0),
        "duplicate consecutive centre points",
    ),
    "open_end_mismatch": (
        lambda d: np.where(
            (np.arange(len(d))[:, None] == len(d) - 1) & (np.arange(6) == 2), 9.9, d
        ),
        "repeats the first centre point but not its borders",
    ),
    "all_same": (lambda d: np.zeros_like(d), "all points coincide"),
    "text_dtype": (lambda d: d.astype(str), "numeric"),
}


def test_good_array_is_valid() -> None:
    Track.from_array(_good(), name="good")
    # An exact repeated row, as found in the real DeepRacer files, is tolerated.
    track = Track.from_array(np.insert(_good(), 5, _good()[5], axis=0), name="repeat")
    assert len(track.center) == 14
    assert float(track.project(track.center[5]).progress) == pytest.approx(5 / 12 * 100)
    # A clockwise loop with the inner border inside is valid: inner is then on the right.
    cw = Track.from_array(_good()[::-1], name="cw")
    assert not cw.inner_is_left
    assert float(cw.project(np.array([1.8, 0.1])).lateral) < 0  # inside = right


@pytest.mark.parametrize("case", sorted(CORRUPT))
def test_corrupted_file_raises_one_line(case: str, tmp_path: Path) -> None:
    make, problem = CORRUPT[case]
    path = tmp_path / f"{case}.npy"
    np.save(path, make(_good().copy()))
    with pytest.raises(TrackFormatError, match=problem) as info:
        load_track(path)
    message = str(info.value)
    assert isinstance(info.value, ValueError)
    assert "\n" not in message
    assert str(path) in message
    # From an array, the message names the track instead of a file.
    if case != "text_dtype":
        with pytest.raises(TrackFormatError, match=f"^{case}: .*{problem}"):
            Track.from_array(np.load(path), name=case)


@pytest.mark.parametrize(
    ("filename", "content", "problem"),
    [
        ("track.txt", b"1 2 3 4 5 6\n", r"not a \.npy route file"),
        ("garbage.npy", b"this is not numpy", "unreadable"),
        ("empty.npy", b"", "unreadable"),
        ("missing.npy", None, "file not found"),
    ],
)
def test_unreadable_files(
    tmp_path: Path, filename: str, content: bytes | None, problem: str
) -> None:
    path = tmp_path / filename
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(TrackFormatError, match=problem) as info:
        load_track(path)
    assert "\n" not in str(info.value) and str(path) in str(info.value)


def test_pickled_object_array_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "objects.npy"
    np.save(path, np.array([{"a": 1}], dtype=object), allow_pickle=True)
    with pytest.raises(TrackFormatError, match="unreadable") as info:
        load_track(path)
    assert str(path) in str(info.value)


# ---------------------------------------------------------------------- start poses
@pytest.mark.parametrize("name", SHIPPED)
def test_start_poses(name: str) -> None:
    track = get_track(name)
    a = track.sample_start_poses(np.random.default_rng(7), 6)
    b = track.sample_start_poses(np.random.default_rng(7), 6)
    c = track.sample_start_poses(np.random.default_rng(8), 6)
    assert a.shape == (6, 3)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    many = track.sample_start_poses(np.random.default_rng(9), 200, spacing=0.0)
    for poses in (a, c, many):
        for x, y, yaw in poses:
            assert track.all_wheels_on_track(x, y, yaw)
    p = track.project(many[:, :2])
    assert np.all(
        np.abs(p.lateral) <= 0.3 * np.maximum(p.half_width_left, p.half_width_right) + 1e-9
    )
    # Uniform over the lap: every quarter gets cars.
    counts = np.histogram(p.progress, bins=4, range=(0, 100))[0]
    assert counts.min() > 25
    # Spread apart by at least `spacing` along the track.
    d = np.sort(track.project(a[:, :2]).projection_distance)
    gaps = np.diff(np.append(d, d[0] + track.length))
    assert gaps.min() >= 0.6 - 0.05


def test_starting_grid() -> None:
    track = get_track("oval")
    rng = np.random.default_rng(0)
    one = track.sample_start_poses(rng, 1, randomize=False)
    x0, y0, yaw0 = track.pose_at(0.0)
    np.testing.assert_allclose(one, [[float(x0), float(y0), float(yaw0)]])
    grid = track.sample_start_poses(rng, 4, randomize=False, spacing=0.6)
    p = track.project(grid[:, :2])
    behind = (-p.projection_distance) % track.length
    np.testing.assert_allclose(np.sort(behind), [0.0, 0.6, 1.2, 1.8], atol=1e-3)
    np.testing.assert_array_equal(p.is_left_of_center, [True, False, True, False])
    np.testing.assert_allclose(np.abs(p.lateral), 0.19, atol=1e-6)
    for x, y, yaw in grid:
        assert track.all_wheels_on_track(x, y, yaw)
    with pytest.raises(ValueError, match="do not fit"):
        track.sample_start_poses(rng, 100, spacing=0.6)


def test_start_poses_crowded_and_open_track() -> None:
    oval = get_track("oval")
    rng = np.random.default_rng(3)
    crowded = oval.sample_start_poses(rng, 25, spacing=0.6)  # 15 m of an 18 m loop
    d = np.sort(oval.project(crowded[:, :2]).projection_distance)
    gaps = np.diff(np.append(d, d[0] + oval.length))
    assert gaps.min() >= 0.6 - 0.05
    with pytest.raises(ValueError, match="do not fit"):
        oval.sample_start_poses(rng, 31, spacing=0.6)
    straight = load_track(ROUTES / "Straight_track.npy")
    for randomize in (True, False):
        poses = straight.sample_start_poses(rng, 5, spacing=0.6, randomize=randomize)
        progress = straight.project(poses[:, :2]).progress
        assert np.all((progress >= 0) & (progress <= 100))
        assert len(np.unique(np.round(progress, 6))) == 5
    for x, y, yaw in straight.sample_start_poses(rng, 50, spacing=0.0):
        assert straight.all_wheels_on_track(x, y, yaw)
