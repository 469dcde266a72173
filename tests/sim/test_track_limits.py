"""Route files at the edges: many rows, lying headers, unclosed loops, figure 8s, typos."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from benchmarks.bench_track_load import figure_eight, wavy_loop
from racing.sim import track as track_module
from racing.sim.track import (
    MAX_ROWS,
    Track,
    TrackFormatError,
    TrackWarning,
    get_track,
    load_track,
    unknown_track_message,
)
from tests.paths import DEEPRACER_ROUTES as ROUTES


def _ray_distance_all_pairs(
    origin: np.ndarray, tangent: np.ndarray, border: np.ndarray, side: float, own: np.ndarray
) -> np.ndarray:
    """The half-width along the normal by brute force over every (row, segment) pair."""
    nx, ny = -side * tangent[:, 1], side * tangent[:, 0]
    a, seg = border[:-1], np.diff(border, axis=0)
    ox = a[None, :, 0] - origin[:, 0:1]
    oy = a[None, :, 1] - origin[:, 1:2]
    denom = nx[:, None] * seg[None, :, 1] - ny[:, None] * seg[None, :, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = (ox * seg[None, :, 1] - oy * seg[None, :, 0]) / denom
        u = (ox * ny[:, None] - oy * nx[:, None]) / denom
    ok = (denom != 0) & (lam >= 0) & (u >= -1e-9) & (u <= 1 + 1e-9)
    best = np.min(np.where(ok, lam, np.inf), axis=1)
    return np.where(np.isfinite(best), best, np.linalg.norm(own - origin, axis=1))


@pytest.mark.parametrize("name", ["Tokyo_Training_track", "reInvent2019_track", "Straight_track"])
def test_half_widths_equal_the_all_pairs_search(name: str) -> None:
    # Tokyo's border points sit up to 0.7 m along the road from their centre point.
    track = load_track(ROUTES / f"{name}.npy", warn=False)  # warns once per process otherwise
    for border, side, got in (
        (track.left, 1.0, track._hw_left),
        (track.right, -1.0, track._hw_right),
    ):
        want = _ray_distance_all_pairs(track.center, track._tangent, border, side, border)
        np.testing.assert_array_equal(got, want)


@pytest.mark.slow
def test_a_200k_row_track_loads(tmp_path: Path) -> None:
    rows = 200_000
    path = tmp_path / "dense.npy"
    np.save(path, wavy_loop(rows))
    track = load_track(path)
    assert track.closed and len(track.center) == rows
    # The borders are 0.535 m either side along the generator's normal.
    np.testing.assert_allclose(track._hw_left, 0.535, atol=1e-4)
    np.testing.assert_allclose(track._hw_right, 0.535, atol=1e-4)
    # Exactly the all-pairs answer on a spread of rows.
    sample = np.linspace(0, rows - 1, 300).astype(int)
    want = _ray_distance_all_pairs(
        track.center[sample], track._tangent[sample], track.left, 1.0, track.left[sample]
    )
    np.testing.assert_array_equal(track._hw_left[sample], want)
    assert track.on_track(track.center[sample]).all()


def test_a_header_claiming_more_than_the_file_holds_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "huge.npy"
    np.save(path, wavy_loop(100))
    data = path.read_bytes()
    header_end = data.index(b"\n") + 1
    header = data[: header_end - 1].replace(b"(100, 6)", b"(10000000000, 6)").rstrip(b" ")
    # Keep the header's length (numpy pads it with spaces to a multiple of 64 bytes).
    header = header.ljust(header_end - 1) + b"\n"
    path.write_bytes(header + data[header_end:])
    with pytest.raises(
        TrackFormatError, match=f"10,000,000,000 rows; a route has at most {MAX_ROWS:,}"
    ):
        load_track(path)
    np.save(path, wavy_loop(100))
    path.write_bytes(path.read_bytes()[:-480])  # ten rows short
    with pytest.raises(
        TrackFormatError, match=r"needs 4,800 bytes of data, the file has 4,320"
    ) as info:
        load_track(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_a_loop_saved_without_its_closing_row_is_closed_with_a_warning(tmp_path: Path) -> None:
    loop = wavy_loop(600)
    path = tmp_path / "unclosed.npy"
    np.save(path, loop[:-1])
    with pytest.warns(TrackWarning, match=r"first and last rows are [\d.]+ cm apart.*closed loop"):
        track = load_track(path)
    assert track.closed and len(track.center) == 600
    np.testing.assert_array_equal(track.to_array()[-1], loop[0])
    # The seam is road: the car does not leave the track between the last row and row 0.
    assert track.on_track(0.5 * (loop[0, :2] + loop[-2, :2])).all()
    # A genuine open track (DeepRacer's straight) stays open, silently.
    with warnings.catch_warnings():
        warnings.simplefilter("error", TrackWarning)
        assert not load_track(ROUTES / "Straight_track.npy").closed


@pytest.mark.parametrize("rows", [201, 204])  # crossing on a waypoint (row 0), or between
def test_a_figure_eight_names_the_crossing_row(rows: int) -> None:
    data = figure_eight(rows)
    with pytest.raises(
        TrackFormatError, match=r"^eight: the centre line crosses itself at row \d+"
    ):
        Track.from_array(data, name="eight")


def test_unknown_tracks_get_a_short_line() -> None:
    assert unknown_track_message("my_tracks/loop.npy") == "track 'my_tracks/loop.npy': no such file"
    message = unknown_track_message("reinvent")
    assert message.startswith("unknown track 'reinvent'; did you mean ")
    suggested = message.split("did you mean ")[1].split("?")[0].split(", ")
    assert 1 <= len(suggested) <= 5 and all("reinvent" in s.lower() for s in suggested)
    assert len(message) < 400 and "\n" not in message
    with pytest.raises(TrackFormatError, match="file not found"):
        get_track("nowhere/missing.npy")


def test_the_row_limit_is_documented() -> None:
    assert track_module.MAX_ROWS == MAX_ROWS >= 200_000
