"""Track geometry in the AWS DeepRacer route format (pure numpy, no PyBullet).

A route file is a float array of shape (N, 6), metres:
``[center_x, center_y, inner_x, inner_y, outer_x, outer_y]``.  A closed loop's
last row repeats its first; an open track (a straight, a drag strip) does not.
Cars drive in increasing waypoint order.

Conventions (checked against the real DeepRacer files):

* A closed loop may run either way round; the *inner* border is the one inside
  the loop, so it lies on the left of the driving direction on a
  counter-clockwise loop and on the right on a clockwise one.  On an open track
  "inner" is just a name; whichever side it is on is used consistently.
* ``lateral`` is the signed offset from the centre line, positive to the left
  of the driving direction.
* ``heading`` is the track direction in degrees, ``atan2(dy, dx)``, in
  (-180, 180]; it is interpolated between waypoint tangents so that it is
  continuous along the track.
* The real files contain exact repeated rows (the same waypoint twice in a
  row).  Those are tolerated and kept (so waypoint indices match the file);
  their zero-length segments are simply never the nearest segment.  A repeated
  centre point whose borders differ is contradictory and rejected.
"""

from __future__ import annotations

import bisect
import difflib
import math
import warnings
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Literal, NamedTuple

import numpy as np
from numpy.lib import format as npformat
from numpy.typing import ArrayLike, NDArray

from racing.errors import RacingError

__all__ = [
    "PointProjection",
    "RouteSummary",
    "Track",
    "TrackFormatError",
    "TrackProjection",
    "TrackWarning",
    "deepracer_track_names",
    "get_track",
    "load_track",
    "project_track_names",
    "route_summary",
    "shipped_track_names",
    "shipped_track_path",
    "track_summary",
    "unknown_track_message",
]

LaneName = Literal["center", "inner", "outer"]

_TRACKS_DIR = Path(__file__).resolve().parents[2] / "tracks"
# DeepRacer's route files, byte for byte (Apache-2.0; LICENSE and NOTICE beside them).
_DEEPRACER_DIR = _TRACKS_DIR / "deepracer"
# Free road kept at each end of an open track for random start poses (a car length).
_END_MARGIN = 0.3
# Relative tolerance (times the track's bounding-box size) for "same point".
_REL_TOL = 1e-6
# Inputs of at most this many values take the pure-Python fast paths (numpy's
# per-call overhead dominates below that); larger ones take the batch paths.
_FAST_MAX = 8
# Slack (times the track's coordinate scale) by which the fast paths' look-up
# tables over-approximate their candidate sets, far above float rounding.
_FAST_SLACK = 1e-9


class TrackFormatError(RacingError):
    """A route file or array is not a valid track; the message is one line."""


class TrackWarning(UserWarning):
    """A route file is accepted with a oddity worth knowing (said once per file)."""


# Files already warned about (a warning says it once per file per process).
_WARNED_MISALIGNED: set[str] = set()


class TrackProjection(NamedTuple):
    """Where points lie relative to a track; every field has the points' leading shape."""

    progress: NDArray[np.float64]
    """Percent (0..100) of the centre line from waypoint 0; loops wrap to [0, 100)."""
    projection_distance: NDArray[np.float64]
    """Metres along the centre line from waypoint 0."""
    distance_from_center: NDArray[np.float64]
    """Euclidean distance to the nearest centre-line point, >= 0."""
    lateral: NDArray[np.float64]
    """Signed offset from the centre line, positive to the left of the driving direction."""
    is_left_of_center: NDArray[np.bool_]
    closest_waypoints: NDArray[np.int64]
    """(..., 2): [previous, next] waypoint indices around the projection.

    On a loop, "next" after the second-to-last row is 0 (the last row repeats row 0)."""
    segment: NDArray[np.int64]
    """Index s of the centre-line segment (waypoint s -> s + 1) holding the projection."""
    track_width: NDArray[np.float64]
    """Local inner-outer distance, interpolated at the projection."""
    heading: NDArray[np.float64]
    """Track direction at the projection, degrees in (-180, 180]."""
    half_width_left: NDArray[np.float64]
    """Distance from the centre line to the left border, along the normal, at the projection."""
    half_width_right: NDArray[np.float64]
    """Distance from the centre line to the right border, along the normal, at the projection."""


class PointProjection(NamedTuple):
    """:class:`TrackProjection` of one point as Python scalars (the envs' per-step form).

    Field for field the same values as ``project((x, y))``, without the cost of
    wrapping each in a 0-d array.
    """

    progress: float
    projection_distance: float
    distance_from_center: float
    lateral: float
    is_left_of_center: bool
    closest_waypoints: tuple[int, int]
    segment: int
    track_width: float
    heading: float
    half_width_left: float
    half_width_right: float


# A nearest-segment candidate: (segment, ax, ay, dx, dy, 1 / length^2).
_Candidate = tuple[int, float, float, float, float, float]
#: One horizontal band of the road outline (see ``Track._edge_bands``).
_Band = tuple[tuple[tuple[float, ...], ...], tuple[_Candidate, ...]]


def _real(v: object) -> float | None:
    """``v`` as a Python float if it is one real float64-or-integer scalar, else None.

    Accepts Python numbers, numpy float64 / integer scalars and 0-d arrays of
    those dtypes: exactly the inputs whose float64 arithmetic the fast paths
    reproduce (a float32 input would make numpy compute in float32).
    """
    if isinstance(v, (float, int)):  # includes np.float64 and bool (a tuple: faster)
        return float(v)
    if (
        isinstance(v, (np.generic, np.ndarray))
        and v.ndim == 0
        and (v.dtype.char == "d" or v.dtype.kind in "iub")
    ):
        return float(v)
    return None


def _small_reals(v: object) -> list[float] | None:
    """The values of a 1-d float64 / integer array of 1 to _FAST_MAX entries, else None."""
    if isinstance(v, np.ndarray) and v.ndim == 1 and 0 < v.size <= _FAST_MAX:
        char = v.dtype.char
        if char == "d":
            values: list[float] = v.tolist()
            return values
        if v.dtype.kind in "iub":
            return [float(a) for a in v.tolist()]
    return None


def _wrap_deg(angle: NDArray[np.float64]) -> NDArray[np.float64]:
    """Wrap degrees into (-180, 180]."""
    return 180.0 - np.mod(180.0 - angle, 360.0)


def _signed_area(points: NDArray[np.float64]) -> float:
    """Shoelace area of a closed polyline (positive = counter-clockwise)."""
    x, y = points[:, 0], points[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


#: Sizes a DeepRacer car can drive: the physics runs in float32 (1 mm resolution at
#: 10 km from the origin), the camera's textures and the centre-line dashes grow with
#: the track's extent, and real tracks are 0.6 - 2 m wide within about 25 m.
MAX_COORDINATE_M = 10_000.0
MAX_EXTENT_M = 2_000.0
MIN_WIDTH_M = 0.1
MAX_WIDTH_M = 20.0


def _size_problem(data: NDArray[np.float64]) -> str | None:
    """Why a finite (N, 6) route is outside what the simulator drives, or None."""
    pts = data.reshape(-1, 2)
    far = np.abs(pts).max(axis=1)
    if far.max() > MAX_COORDINATE_M:
        row = int(np.argmax(far)) // 3
        return (
            f"row {row} lies {far.max():.3g} m from the origin; coordinates must be within "
            f"{MAX_COORDINATE_M:g} m (units are metres)"
        )
    extent = np.ptp(pts, axis=0)
    if extent.max() > MAX_EXTENT_M:
        off = np.abs(pts - np.median(pts, axis=0)).max(axis=1)
        row = int(np.argmax(off)) // 3
        return (
            f"the track spans {extent[0]:.4g} x {extent[1]:.4g} m (at most {MAX_EXTENT_M:g} m "
            f"a side; farthest from the rest: row {row}; units are metres)"
        )
    width = np.linalg.norm(data[:, 2:4] - data[:, 4:6], axis=1)
    for row in (int(np.argmin(width)), int(np.argmax(width))):
        w = float(width[row])
        if 0 < w < MIN_WIDTH_M or w > MAX_WIDTH_M:
            return (
                f"track width {w:.3g} m at row {row} is outside {MIN_WIDTH_M:g} - "
                f"{MAX_WIDTH_M:g} m (units are metres)"
            )
    return None


def _cross(ax: ArrayLike, ay: ArrayLike, bx: ArrayLike, by: ArrayLike) -> NDArray[np.float64]:
    return np.asarray(ax) * np.asarray(by) - np.asarray(ay) * np.asarray(bx)


def _near_pairs(
    a_mid: NDArray[np.float64], b_mid: NDArray[np.float64], cell: float
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """All index pairs (i, j) whose points a_mid[i], b_mid[j] lie in the same or adjacent grid cells.

    With ``cell`` at least the longest segment, two segments can only meet if
    their midpoints are this close, so the crossing test need not look at all
    N^2 pairs (a dense track of thousands of points stays fast).
    """
    ka = np.floor(a_mid / cell).astype(np.int64)
    kb = np.floor(b_mid / cell).astype(np.int64)
    low = np.minimum(ka.min(axis=0), kb.min(axis=0)) - 1
    ka, kb = ka - low, kb - low
    span = int(max(ka[:, 1].max(), kb[:, 1].max())) + 2
    key_b = kb[:, 0] * span + kb[:, 1]
    order = np.argsort(key_b, kind="stable")
    sorted_b = key_b[order]
    ia_parts, ib_parts = [], []
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            q = (ka[:, 0] + dx) * span + (ka[:, 1] + dy)
            lo = np.searchsorted(sorted_b, q, side="left")
            counts = np.searchsorted(sorted_b, q, side="right") - lo
            total = int(counts.sum())
            if total == 0:
                continue
            ia = np.repeat(np.arange(len(ka)), counts)
            first = np.repeat(np.cumsum(counts) - counts, counts)
            ib = order[np.repeat(lo, counts) + np.arange(total) - first]
            ia_parts.append(ia)
            ib_parts.append(ib)
    if not ia_parts:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty
    return np.concatenate(ia_parts), np.concatenate(ib_parts)


def _crossing_pairs(
    a: NDArray[np.float64], b: NDArray[np.float64], *, same: bool, closed: bool
) -> NDArray[np.int64]:
    """Index pairs (i, j) where segment i of polyline a properly crosses segment j of b.

    With ``same`` (a is b), neighbouring segments (which share an end point) are
    ignored, including the first/last pair of a closed loop.
    """
    p, r = a[:-1], a[1:] - a[:-1]
    q, s = b[:-1], b[1:] - b[:-1]
    cell = float(max(np.hypot(*r.T).max(), np.hypot(*s.T).max()))
    if cell <= 0:
        return np.zeros((0, 2), dtype=np.int64)
    i, j = _near_pairs(p + 0.5 * r, q + 0.5 * s, cell)
    if same:
        n = len(r)
        keep = (np.abs(i - j) > 1) & (i < j)
        if closed:
            keep &= ~((i == 0) & (j == n - 1))
        i, j = i[keep], j[keep]
    denom = _cross(r[i, 0], r[i, 1], s[j, 0], s[j, 1])
    qpx = q[j, 0] - p[i, 0]
    qpy = q[j, 1] - p[i, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = _cross(qpx, qpy, s[j, 0], s[j, 1]) / denom
        u = _cross(qpx, qpy, r[i, 0], r[i, 1]) / denom
    eps = 1e-9
    hit = (np.abs(denom) > 0) & (t > eps) & (t < 1 - eps) & (u > eps) & (u < 1 - eps)
    pairs = np.stack([i[hit], j[hit]], axis=1)
    return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))] if len(pairs) else pairs


def _ray_cells(
    start: NDArray[np.float64], stop: NDArray[np.float64], cell: float, margin: float
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """(item, cell x, cell y) for every grid cell each segment start[k]-stop[k] may touch.

    A segment is cut into pieces no longer than ``cell``; each piece, widened by
    ``margin``, spans at most 3 x 3 cells, all of which are listed. Every point of
    the segment (and of its ends' ``margin`` neighbourhood) lies in a listed cell.
    """
    length = np.hypot(*(stop - start).T)
    pieces = np.maximum(np.ceil(length / cell), 1).astype(np.int64)
    item = np.repeat(np.arange(len(start)), pieces)
    first = np.repeat(np.cumsum(pieces) - pieces, pieces)
    k = np.arange(len(item)) - first
    frac0 = k / pieces[item]
    frac1 = (k + 1) / pieces[item]
    d = (stop - start)[item]
    p0 = start[item] + frac0[:, None] * d
    p1 = start[item] + frac1[:, None] * d
    lo = np.floor((np.minimum(p0, p1) - margin) / cell).astype(np.int64)
    hi = np.floor((np.maximum(p0, p1) + margin) / cell).astype(np.int64)
    items, cx, cy = [], [], []
    for dx in (0, 1, 2):
        for dy in (0, 1, 2):
            keep = (lo[:, 0] + dx <= hi[:, 0]) & (lo[:, 1] + dy <= hi[:, 1])
            items.append(item[keep])
            cx.append(lo[keep, 0] + dx)
            cy.append(lo[keep, 1] + dy)
    return np.concatenate(items), np.concatenate(cx), np.concatenate(cy)


def _nearest_of(
    x: float, y: float, segments: Iterable[_Candidate]
) -> tuple[float, int, float, float, float]:
    """(d2, segment, t, ex, ey): the segment of ``segments`` (rows ``(index, ax, ay, dx,
    dy, 1 / length^2)``) nearest to the point (x, y), the first of equals; ``t`` in
    [0, 1] is the parameter of its nearest point, (ex, ey) the offset from that point
    to (x, y) and d2 its square length (inf, and index 0, for no segments). Pure
    Python for the one-point look-ups, with the batch paths' float operations in the
    same order."""
    best = math.inf
    bs, bt, bex, bey = 0, 0.0, 0.0, 0.0
    for s, ax, ay, dx, dy, inv_len2 in segments:
        px = x - ax
        py = y - ay
        t = (px * dx + py * dy) * inv_len2
        if t < 0.0:
            t = 0.0
        elif t > 1.0:
            t = 1.0
        ex = px - t * dx
        ey = py - t * dy
        d2 = ex * ex + ey * ey
        if d2 < best:
            best, bs, bt, bex, bey = d2, s, t, ex, ey
    return best, bs, bt, bex, bey


class _Rays(NamedTuple):
    """What every step of :func:`_ray_distance` reads: the rays (each row's origin and
    unit direction (nx, ny)) and the border polyline they are cast at (each segment's
    start ``a`` and vector ``seg``)."""

    origin: NDArray[np.float64]
    nx: NDArray[np.float64]
    ny: NDArray[np.float64]
    a: NDArray[np.float64]
    seg: NDArray[np.float64]


def _ray_hits(rays: _Rays, rows: NDArray[np.int64], segs: NDArray[np.int64]) -> NDArray[np.float64]:
    """Distance along the ray of each (row, segment) pair where the ray hits it, else inf."""
    origin, nx, ny, a, seg = rays
    ox = a[segs, 0] - origin[rows, 0]
    oy = a[segs, 1] - origin[rows, 1]
    sx, sy = seg[segs, 0], seg[segs, 1]
    rx, ry = nx[rows], ny[rows]
    denom = _cross(rx, ry, sx, sy)
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = _cross(ox, oy, sx, sy) / denom
        u = _cross(ox, oy, rx, ry) / denom
    ok = (denom != 0) & (lam >= 0) & (u >= -1e-9) & (u <= 1 + 1e-9)
    return np.where(ok, lam, np.inf)


def _ray_distance(
    origin: NDArray[np.float64],
    tangent: NDArray[np.float64],
    border: NDArray[np.float64],
    side: float,
) -> NDArray[np.float64]:
    """Distance from each origin along its normal (left for side=+1) to the border polyline.

    Falls back on the straight distance to the row's border point where the ray
    misses (it cannot on a valid track, but keeps the value finite).

    The answer is the all-pairs minimum over the border's segments, found at a
    cost near linear in the rows: no hit can be nearer than the nearest border
    point (less half the longest segment), so each ray is first searched only
    over a short stretch beyond that distance, then over twice the distance to
    the row's own border point, and only a ray that missed both is checked
    against every segment. Each stretch's candidate segments come from a grid
    (:func:`_ray_cells`), every hit is computed by the same float operations
    (:func:`_ray_hits`), and a hit inside a stretch can only be on a listed
    segment, so the minimum found there is the minimum over all segments.
    """
    seg = np.diff(border, axis=0)
    rays = _Rays(origin, -side * tangent[:, 1], side * tangent[:, 0], border[:-1], seg)
    out = np.linalg.norm(border - origin, axis=1)
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    scale = max(float(np.abs(border).max()), float(np.abs(origin).max()), 1.0)
    # Covers the hit test's tolerance on u, the rounding of cut points and distances.
    margin = 1e-9 * float(seg_len.max()) + 1e-9 * scale
    half = 0.5 * float(seg_len.max())
    nearest, slack = _border_distance_bound(origin, border, seg_len, out)
    near = np.maximum(nearest - slack - margin, 0.0)
    todo = np.arange(len(origin))
    for stop in (nearest + 0.01 * nearest + 4.0 * half + margin, 2.0 * out + margin):
        if not len(todo):
            break
        best = _ray_search(rays, todo, near[todo], stop[todo], margin)
        found = best <= stop[todo]
        out[todo[found]] = best[found]
        todo = todo[~found]
    n_seg = len(seg)
    for lo in range(0, len(todo), 256):  # chunks keep memory small on dense tracks
        rows_m = todo[lo : lo + 256]
        rows = np.repeat(rows_m, n_seg)
        segs = np.tile(np.arange(n_seg), len(rows_m))
        hit = _ray_hits(rays, rows, segs).reshape(len(rows_m), n_seg).min(axis=1)
        out[rows_m] = np.where(np.isfinite(hit), hit, out[rows_m])
    return out


def _border_distance_bound(
    origin: NDArray[np.float64],
    border: NDArray[np.float64],
    seg_len: NDArray[np.float64],
    reach: NDArray[np.float64],
) -> tuple[NDArray[np.float64], float]:
    """(d, r): each origin is d from some border point and at least d - r from every one.

    ``d`` is the distance to the nearest of every m-th border vertex (a k-d tree
    on those: on the full set of a dense track each query would visit the
    hundreds of vertices within a road's half-width); every border point is
    within ``r`` (half the longest arc between kept vertices) of a kept one.
    ``reach`` (the distance to each row's own border point) sets m.
    """
    step = float(np.median(seg_len[seg_len > 0])) if (seg_len > 0).any() else 1.0
    m = max(1, int(0.02 * float(np.median(reach)) / max(step, 1e-12)))
    keep = np.unique(np.append(np.arange(0, len(border), m), len(border) - 1))
    arc = np.concatenate([[0.0], np.cumsum(seg_len)])
    r = 0.5 * float(np.diff(arc[keep]).max()) if len(keep) > 1 else 0.0
    from scipy.spatial import cKDTree  # here: listing tracks must not load scipy

    return cKDTree(border[keep]).query(origin)[0], r


def _ray_search(
    rays: _Rays,
    rows: NDArray[np.int64],
    start: NDArray[np.float64],
    stop: NDArray[np.float64],
    margin: float,
) -> NDArray[np.float64]:
    """Nearest hit of each ray ``rows[k]`` among the segments near its stretch [start, stop]."""
    origin, nx, ny, a, seg = rays
    n = np.stack([nx[rows], ny[rows]], axis=1)
    p0 = origin[rows] + start[:, None] * n
    p1 = origin[rows] + stop[:, None] * n
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    cell = max(float(np.median(stop - start)), float(np.median(seg_len)), margin)
    s_item, s_cx, s_cy = _ray_cells(a, a + seg, cell, margin)
    r_item, r_cx, r_cy = _ray_cells(p0, p1, cell, margin)
    low_x, low_y = min(s_cx.min(), r_cx.min()), min(s_cy.min(), r_cy.min())
    span = int(max(s_cy.max(), r_cy.max()) - low_y) + 1
    s_key = (s_cx - low_x) * span + (s_cy - low_y)
    order = np.argsort(s_key, kind="stable")
    sorted_key, sorted_seg = s_key[order], s_item[order]
    r_key = (r_cx - low_x) * span + (r_cy - low_y)
    best = np.full(len(rows), np.inf)
    chunk = 1 << 16  # ray cells per pass: bounds the candidate pairs' memory
    for lo in range(0, len(r_key), chunk):
        keys, items = r_key[lo : lo + chunk], r_item[lo : lo + chunk]
        first = np.searchsorted(sorted_key, keys, side="left")
        counts = np.searchsorted(sorted_key, keys, side="right") - first
        total = int(counts.sum())
        if total == 0:
            continue
        pair_item = np.repeat(items, counts)
        offset = np.repeat(np.cumsum(counts) - counts, counts)
        segs = sorted_seg[np.repeat(first, counts) + np.arange(total) - offset]
        hits = _ray_hits(rays, rows[pair_item], segs)
        np.minimum.at(best, pair_item, hits)
    return best


def _check_sides(track: Track, fail: Callable[[str], TrackFormatError]) -> NDArray[np.int64]:
    """Each row's inner and outer points lie on opposite sides of the centre line, inner always on one side.

    First judged in the row's own frame (the centre line's tangent at the row).
    A row that fails there gets a second opinion, the one DeepRacer's own
    ``is_left_of_center`` gives: the side of each border point relative to its
    nearest centre-line segment.  Some real files (``Tokyo_Training_track``)
    sample their border points up to ~0.7 m along the track from the row's
    centre point, so on a wiggling centre line the row frame puts a border point
    on the wrong side while the road itself is sound.  Such rows are accepted
    if the centre point is on the road and the second opinion agrees, with one
    warning per file; a row that fails both (borders swapped, centre outside
    the road) is refused.  The file is not changed: waypoint indices stay the
    file's, and the half-widths are measured along the normal anyway.
    """
    center, inner, outer = track.center, track.inner, track.outer
    tx, ty = track._tangent[:, 0], track._tangent[:, 1]
    side_in = _cross(tx, ty, *(inner - center).T)
    side_out = _cross(tx, ty, *(outer - center).T)
    inner_sign = 1.0 if track.inner_is_left else -1.0
    suspect = ~((side_in * inner_sign > 0) & (side_out * inner_sign < 0))
    rows = np.flatnonzero(suspect)
    if not len(rows):
        return rows
    lat_in = track.project(inner[rows]).lateral
    lat_out = track.project(outer[rows]).lateral
    on_road = track.on_track(center[rows])
    for k, row in enumerate(rows.tolist()):
        if not (lat_in[k] * lat_out[k] < 0 and on_road[k]):
            raise fail(f"centre line is not between the borders at row {row}")
        if lat_in[k] * inner_sign < 0:
            raise fail(f"inner border changes side of the centre line at row {row}")
    return rows


def _warn_misaligned(track: Track, rows: NDArray[np.int64], label: str) -> None:
    """Say once per file which rows :func:`_check_sides` accepted on its second opinion."""
    if label in _WARNED_MISALIGNED:
        return
    _WARNED_MISALIGNED.add(label)
    off = _segment_distance(track.center[rows], track.inner[rows], track.outer[rows])
    warnings.warn(
        f"{label}: {len(rows)} rows whose border points are not across from their centre "
        f"point (up to {off.max():.2f} m off the inner-outer segment, first row "
        f"{int(rows[0])}); accepted as DeepRacer does, sides judged by the nearest "
        "centre-line segment",
        TrackWarning,
        stacklevel=4,
    )


def _segment_distance(
    p: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Distance from each point p[k] to the segment a[k]-b[k]."""
    ab = b - a
    t = np.clip(np.sum((p - a) * ab, axis=1) / np.sum(ab * ab, axis=1), 0.0, 1.0)
    return np.asarray(np.linalg.norm(p - (a + t[:, None] * ab), axis=1))


def _centre_revisit(center: NDArray[np.float64], closed: bool, tol: float) -> int | None:
    """The first row where the centre line crosses or touches an earlier stretch, or None.

    Besides proper crossings, a pass through an earlier waypoint counts (a figure
    8 drawn from its crossing point has one at row 0); repeated rows are merged
    first so that their zero-length segments do not make neighbours touch.
    """
    keep = np.concatenate([[True], np.linalg.norm(np.diff(center, axis=0), axis=1) > tol])
    rows = np.flatnonzero(keep)
    line = center[rows]
    hits = _crossing_pairs(line, line, same=True, closed=closed)
    found = [int(rows[j]) for _, j in hits[:1]]
    p, r = line[:-1], np.diff(line, axis=0)
    cell = float(np.hypot(*r.T).max())
    if cell > 0:
        i, j = _near_pairs(line[:-1, :], p + 0.5 * r, cell)  # vertex i vs segment j
        n = len(r)
        near = (j != i) & (j != i - 1) & ~(closed & (((i == 0) & (j == n - 1)) | (i == n)))
        near &= ~(closed & (i == n) & (j == 0))
        i, j = i[near], j[near]
        if len(i):
            t = np.clip(np.sum((line[i] - p[j]) * r[j], axis=1) / np.sum(r[j] ** 2, axis=1), 0, 1)
            gap = np.linalg.norm(line[i] - (p[j] + t[:, None] * r[j]), axis=1)
            touch = gap <= tol
            if touch.any():
                found.append(int(rows[max(int(i[touch][0]), int(j[touch][0]))]))
    return min(found) if found else None


def _missing_closing_row(
    data: NDArray[np.float64], step: NDArray[np.float64], tol: float
) -> float | None:
    """The gap between an open route's ends if it is a loop saved without its closing row.

    DeepRacer takes a route as a loop only when its last row equals its first;
    a loop exported without that row would drive as an open track whose seam
    (the missing last segment) is off the road. Ends closer than two typical
    steps, with the seam shorter than the road is wide there, can only be such
    a loop: returns the gap (metres) then, else None.
    """
    moving = step[step > tol]
    if not len(moving):
        return None
    gap = float(np.linalg.norm(data[0, 0:2] - data[-1, 0:2]))
    width = min(
        float(np.linalg.norm(data[0, 2:4] - data[0, 4:6])),
        float(np.linalg.norm(data[-1, 2:4] - data[-1, 4:6])),
    )
    return gap if gap <= 2.0 * float(np.median(moving)) and gap < width else None


def _close_route(
    data: NDArray[np.float64], label: str, fail: Callable[[str], TrackFormatError], warn: bool
) -> tuple[NDArray[np.float64], bool, float, NDArray[np.float64]]:
    """Whether a checked (N, 6) route is a loop, and its rows with the closing row.

    Returns the rows (a loop saved without its closing row gets row 0 appended, with
    a warning when ``warn``), whether it is closed, the coincidence tolerance (relative
    to the route's extent) and the centre-line step lengths. Both :meth:`Track.from_array`
    and :func:`route_summary` decide the loop here, so a listing and a load agree.
    """
    center = data[:, 0:2]
    scale = float(np.ptp(data.reshape(-1, 2), axis=0).max())
    if scale <= 0:
        raise fail("all points coincide")
    tol = _REL_TOL * scale

    closed = bool(np.linalg.norm(center[0] - center[-1]) <= tol)
    if closed and np.abs(data[0] - data[-1]).max() > tol:
        raise fail("closed loop's last row repeats the first centre point but not its borders")

    step = np.linalg.norm(np.diff(center, axis=0), axis=1)
    if not closed:
        gap = _missing_closing_row(data, step, tol)
        if gap is not None:
            if warn:
                warnings.warn(
                    f"{label}: the first and last rows are {100 * gap:.3g} cm apart, "
                    "closer than two waypoint steps: taken as a closed loop saved without "
                    f"its closing row (row 0 repeated as row {len(data)}); save the loop "
                    "with its last row equal to its first to silence this",
                    TrackWarning,
                    stacklevel=3,
                )
            data = np.concatenate([data, data[:1]])
            closed = True
            step = np.linalg.norm(np.diff(data[:, 0:2], axis=0), axis=1)
    return data, closed, tol, step


class Track:
    """A race track: centre line, inner and outer borders, and the geometry on them."""

    name: str
    closed: bool
    center: NDArray[np.float64]
    inner: NDArray[np.float64]
    outer: NDArray[np.float64]
    length: float
    cumulative: NDArray[np.float64]
    inner_is_left: bool
    """Whether the inner border is on the left of the driving direction (counter-clockwise)."""
    is_reversed: bool = False
    """Whether the track is driven against its route file's order (see :meth:`reversed`)."""
    left: NDArray[np.float64]
    """The border on the left of the driving direction (inner or outer), (N, 2)."""
    right: NDArray[np.float64]

    def __init__(
        self,
        center: NDArray[np.float64],
        inner: NDArray[np.float64],
        outer: NDArray[np.float64],
        *,
        name: str = "track",
        closed: bool,
    ) -> None:
        """Build from already validated arrays; use :meth:`from_array` for untrusted data."""
        self.name = name
        self.closed = closed
        self.center = np.ascontiguousarray(center, dtype=np.float64)
        self.inner = np.ascontiguousarray(inner, dtype=np.float64)
        self.outer = np.ascontiguousarray(outer, dtype=np.float64)
        n = len(self.center)

        seg = np.diff(self.center, axis=0)
        seg_len = np.hypot(seg[:, 0], seg[:, 1])
        self._seg_valid = seg_len > 0
        self._ax = self.center[:-1, 0].copy()
        self._ay = self.center[:-1, 1].copy()
        self._dx = seg[:, 0].copy()
        self._dy = seg[:, 1].copy()
        self._seg_len = seg_len
        safe = np.where(self._seg_valid, seg_len, 1.0)
        self._inv_len2 = np.where(self._seg_valid, 1.0 / safe**2, 0.0)
        self._ux = np.where(self._seg_valid, seg[:, 0] / safe, 0.0)
        self._uy = np.where(self._seg_valid, seg[:, 1] / safe, 0.0)
        # Zero-length segments (repeated rows) must never win the nearest-segment search.
        self._penalty = np.where(self._seg_valid, 0.0, np.inf)
        self.cumulative = np.concatenate([[0.0], np.cumsum(seg_len)])
        self.length = float(self.cumulative[-1])

        tangent = self._vertex_tangents()
        self._tangent = tangent
        self._vertex_heading = np.degrees(np.arctan2(tangent[:, 1], tangent[:, 0]))
        self._dheading = _wrap_deg(np.diff(self._vertex_heading))

        side = np.sign(
            _cross(tangent[:, 0], tangent[:, 1], *(self.inner - self.center).T).astype(float)
        )
        self.inner_is_left = bool(np.sum(side) >= 0)
        self.left = self.inner if self.inner_is_left else self.outer
        self.right = self.outer if self.inner_is_left else self.inner
        # Half-widths measured along the centre line's normal (the real files' border
        # points are not always straight across from their centre point).
        self._hw_left = _ray_distance(self.center, tangent, self.left, +1.0)
        self._hw_right = _ray_distance(self.center, tangent, self.right, -1.0)
        # Road outline as one edge list, filled by the even-odd rule: the ring between
        # both borders for a loop, left border + right border reversed for an open track.
        if closed:
            rings = [self.outer, self.inner]
        else:
            rings = [np.concatenate([self.inner, self.outer[::-1], self.inner[:1]])]
        e0 = np.concatenate([r[:-1] for r in rings])
        e1 = np.concatenate([r[1:] for r in rings])
        keep = np.any(e0 != e1, axis=1)
        e0, e1 = e0[keep], e1[keep]
        self._ex0, self._ey0 = e0[:, 0].copy(), e0[:, 1].copy()
        self._edx, self._edy = (e1 - e0)[:, 0].copy(), (e1 - e0)[:, 1].copy()
        self._ey1 = e1[:, 1].copy()
        self._inv_elen2 = 1.0 / (self._edx**2 + self._edy**2)
        with np.errstate(divide="ignore"):
            self._inv_edy = np.where(self._edy != 0, 1.0 / self._edy, 0.0)
        self._edge_eps2 = (1e-9 * max(self.length, 1.0)) ** 2
        self._width = np.linalg.norm(self.inner - self.outer, axis=1)
        # Per-segment linear-interpolation coefficients: value = v0 + t * dv.
        self._hwl0, self._dhwl = self._hw_left[:-1], np.diff(self._hw_left)
        self._hwr0, self._dhwr = self._hw_right[:-1], np.diff(self._hw_right)
        self._w0, self._dw = self._width[:-1], np.diff(self._width)
        self._h0 = self._vertex_heading[:-1]
        nxt = np.arange(1, n)
        if closed:
            nxt[-1] = 0  # the last row repeats row 0
        self._next_wp = nxt
        self._init_fast_paths()

    # ------------------------------------------------------------------ build
    def _vertex_tangents(self) -> NDArray[np.float64]:
        """Unit tangent at each waypoint: bisector of the neighbouring non-zero segments."""
        n_vert = len(self._seg_len) + 1
        valid = np.flatnonzero(self._seg_valid)
        i = np.arange(n_vert)
        # The next valid segment starting at or after vertex i, the previous one ending
        # at or before it (a loop wraps round; an open track has none past its ends).
        k_after = np.searchsorted(valid, i, side="left")
        k_before = np.searchsorted(valid, i - 1, side="right") - 1
        has_next = k_after < len(valid)
        has_prev = k_before >= 0
        if self.closed:
            nxt = valid[np.where(has_next, k_after, 0)]
            prv = valid[np.where(has_prev, k_before, len(valid) - 1)]
            has_next[:] = True
            has_prev[:] = True
        else:
            nxt = valid[np.minimum(k_after, len(valid) - 1)]
            prv = valid[np.maximum(k_before, 0)]
        vx = np.where(has_next, self._ux[nxt], 0.0) + np.where(has_prev, self._ux[prv], 0.0)
        vy = np.where(has_next, self._uy[nxt], 0.0) + np.where(has_prev, self._uy[prv], 0.0)
        norm = np.hypot(vx, vy)
        # A 180-degree reversal at one vertex: fall back on the next segment (else the previous).
        flat = norm < 1e-9
        if flat.any():
            k = np.where(has_next, nxt, prv)
            vx = np.where(flat, self._ux[k], vx)
            vy = np.where(flat, self._uy[k], vy)
            norm = np.where(flat, 1.0, norm)
        return np.stack([vx / norm, vy / norm], axis=1)

    def _init_fast_paths(self) -> None:
        """Per-segment Python rows and the (lazily filled) look-up tables of the fast paths.

        Every per-step query (one point, four wheels, a few distances) is answered
        in pure Python on these, doing float for float the arithmetic of the
        vectorised batch path, so both give identical results.
        """
        n_seg = len(self._seg_len)
        self._cum_list: list[float] = self.cumulative.tolist()
        cols = (
            self._ux, self._uy, self.cumulative[:-1], self._seg_len, self._h0, self._dheading,
            self._w0, self._dw, self._hwl0, self._dhwl, self._hwr0, self._dhwr,
            self._ax, self._ay, self._dx, self._dy,
        )  # fmt: skip
        self._rows: list[tuple[float, ...]] = list(zip(*(c.tolist() for c in cols), strict=True))
        self._next_list: list[int] = self._next_wp.tolist()
        self._closest_rows = list(np.stack([np.arange(n_seg), self._next_wp], axis=1))
        self._closest_pairs: list[tuple[int, int]] = [
            (s, nxt) for s, nxt in enumerate(self._next_list)
        ]
        self._n_seg = n_seg
        pts = np.concatenate([self.center, self.inner, self.outer])
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        extent = float(np.max(hi - lo))
        self._fast_tol = _FAST_SLACK * max(extent, float(np.abs(pts).max()), 1.0)
        # Nearest-segment grid: square cells about half a segment long, over the
        # bounding box plus a margin; each cell's candidate segments are found on
        # first use (see _cell_candidates).  Points off the grid take the batch search.
        valid_len = self._seg_len[self._seg_valid]
        cell = float(np.clip(0.5 * np.median(valid_len), extent / 2000, extent / 16))
        margin = max(1.0, 0.25 * extent)
        self._grid_x0, self._grid_y0 = float(lo[0] - margin), float(lo[1] - margin)
        self._cell = cell
        self._inv_cell = 1.0 / cell
        self._grid_nx = math.ceil((float(hi[0] - lo[0]) + 2 * margin) / cell)
        self._grid_ny = math.ceil((float(hi[1] - lo[1]) + 2 * margin) / cell)
        self._cells: dict[int, tuple[_Candidate, ...]] = {}
        self._bands: list[_Band] | None = None

    def _cell_candidates(self, i: int, j: int) -> tuple[_Candidate, ...]:
        """Segments that can be nearest to some point of grid cell (i, j), ascending.

        For every point p of the cell (enlarged by the slack), the nearest distance
        d*(p) is at most U = min over segments of the segment's largest distance to
        the cell, which is reached at a corner (distance to a segment is convex).
        A segment at distance dc from the cell's centre is at least dc - h from p
        (h = half the diagonal), so only segments with dc - h <= U can be nearest.
        Ascending order keeps the batch path's tie-break (the lowest index wins).
        Rows: (segment, ax, ay, dx, dy, 1 / length^2).
        """
        tol = self._fast_tol
        x0 = self._grid_x0 + i * self._cell - tol
        y0 = self._grid_y0 + j * self._cell - tol
        x1 = x0 + self._cell + 2 * tol
        y1 = y0 + self._cell + 2 * tol
        qx = np.array([[x0], [x1], [x0], [x1], [0.5 * (x0 + x1)]])
        qy = np.array([[y0], [y0], [y1], [y1], [0.5 * (y0 + y1)]])
        seg = np.flatnonzero(self._seg_valid)
        ax, ay, dx, dy = self._ax[seg], self._ay[seg], self._dx[seg], self._dy[seg]
        px, py = qx - ax, qy - ay
        t = np.clip((px * dx + py * dy) * self._inv_len2[seg], 0.0, 1.0)
        dist = np.hypot(px - t * dx, py - t * dy)
        bound = float(dist[:4].max(axis=0).min())
        half_diag = 0.5 * math.hypot(x1 - x0, y1 - y0)
        keep = seg[dist[4] - half_diag <= bound + tol]
        cols = (
            self._ax[keep],
            self._ay[keep],
            self._dx[keep],
            self._dy[keep],
            self._inv_len2[keep],
        )
        return tuple(zip(keep.tolist(), *(c.tolist() for c in cols), strict=True))

    def _edge_bands(self) -> list[_Band]:
        """Road-outline edges by horizontal band, built on first use.

        A band lists every edge whose y-range, widened by the on-border distance
        and the slack, meets the band: the only edges that can straddle a point's
        horizontal line or lie within the on-border distance of it.
        Each band is two tuples of rows over the same edges: for the crossing test
        (x0, y0, y1, dx, 1 / dy), and as segments for :func:`_nearest_of`
        (edge, x0, y0, dx, dy, 1 / length^2).
        """
        if self._bands is not None:
            return self._bands
        tol = self._fast_tol
        widen = math.sqrt(self._edge_eps2) + tol
        ylo = np.minimum(self._ey0, self._ey1) - widen
        yhi = np.maximum(self._ey0, self._ey1) + widen
        self._band_y0 = float(ylo.min())
        n_band = int(np.clip(len(ylo), 16, 4096))
        height = max(float(yhi.max()) - self._band_y0, tol) / n_band
        self._band_n = n_band
        self._inv_band = 1.0 / height
        first = np.clip(np.floor((ylo - tol - self._band_y0) / height), 0, n_band - 1)
        last = np.clip(np.floor((yhi + tol - self._band_y0) / height), 0, n_band - 1)
        crossings: list[list[tuple[float, ...]]] = [[] for _ in range(n_band)]
        edges: list[list[_Candidate]] = [[] for _ in range(n_band)]
        rows = zip(
            self._ex0.tolist(), self._ey0.tolist(), self._ey1.tolist(), self._edx.tolist(),
            self._edy.tolist(), self._inv_edy.tolist(), self._inv_elen2.tolist(), strict=True,
        )  # fmt: skip
        for e, ((x0, y0, y1, dx, dy, inv_dy, inv_len2), b0, b1) in enumerate(
            zip(rows, first.astype(int).tolist(), last.astype(int).tolist(), strict=True)
        ):
            for b in range(b0, b1 + 1):
                crossings[b].append((x0, y0, y1, dx, inv_dy))
                edges[b].append((e, x0, y0, dx, dy, inv_len2))
        self._bands = [(tuple(c), tuple(g)) for c, g in zip(crossings, edges, strict=True)]
        return self._bands

    @classmethod
    def from_array(
        cls,
        array: ArrayLike,
        name: str = "track",
        source: str | None = None,
        *,
        warn: bool = True,
    ) -> Track:
        """Validate a (N, 6) route array and build a track.

        ``source`` (a file path) names the data in error messages; otherwise ``name`` does.
        ``warn=False`` keeps a known file's accepted oddities quiet (see :func:`_check_sides`).
        Raises :class:`TrackFormatError` (a ``ValueError``) with a one-line message.
        """
        label = source if source is not None else name

        def fail(problem: str) -> TrackFormatError:
            return TrackFormatError(f"{label}: {problem}")

        try:
            data = np.asarray(array, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise fail(f"not a numeric array ({type(exc).__name__})") from None
        if data.ndim != 2 or data.shape[1] != 6:
            raise fail(f"expected shape (N, 6), got {data.shape}")
        if len(data) < 4:
            raise fail(f"expected at least 4 waypoints, got {len(data)}")
        bad = ~np.isfinite(data)
        if bad.any():
            row = int(np.argwhere(bad)[0, 0])
            raise fail(f"non-finite value (NaN or inf) at row {row}")
        problem = _size_problem(data)
        if problem is not None:
            raise fail(problem)
        data, closed, tol, step = _close_route(data, label, fail, warn)
        center, inner, outer = data[:, 0:2], data[:, 2:4], data[:, 4:6]
        dup = np.flatnonzero(step <= tol)
        for i in dup:
            if np.abs(data[i] - data[i + 1]).max() > tol:
                raise fail(
                    f"duplicate consecutive centre points at rows {i} and {i + 1} "
                    "(with different borders)"
                )
        n_distinct = int(np.sum(step > tol)) + (0 if closed else 1)
        if n_distinct < 3:
            raise fail(f"expected at least 3 distinct waypoints, got {n_distinct}")

        width = np.linalg.norm(inner - outer, axis=1)
        if (width <= tol).any():
            row = int(np.flatnonzero(width <= tol)[0])
            raise fail(f"zero track width at row {row} (inner and outer borders coincide)")

        # First: a self-crossing centre line (a figure 8) also puts the borders on
        # changing sides and makes the loop's areas meaningless; name the real fault.
        revisit = _centre_revisit(center, closed, tol)
        if revisit is not None:
            raise fail(f"the centre line crosses itself at row {revisit}")

        track = cls(center, inner, outer, name=name, closed=closed)
        misaligned = _check_sides(track, fail)

        if closed:
            # Centred first: the shoelace sum of coordinates far from the origin cancels
            # large terms and loses the area's digits.
            mid = center.mean(axis=0)
            a_c, a_i, a_o = (abs(_signed_area(p[:-1] - mid)) for p in (center, inner, outer))
            if not a_i < a_c < a_o:
                raise fail(
                    "inner and outer borders swapped (inner border encloses "
                    f"{a_i:.3g} m^2, outer {a_o:.3g} m^2)"
                )

        hits = _crossing_pairs(inner, outer, same=False, closed=closed)
        if len(hits):
            i, j = hits[0]
            raise fail(f"inner and outer borders cross (inner segment {i}, outer segment {j})")
        for what, line in (("inner border", inner), ("outer border", outer)):
            hits = _crossing_pairs(line, line, same=True, closed=closed)
            if len(hits):
                i, j = hits[0]
                raise fail(f"{what} crosses itself (segments {i} and {j})")
        if warn and len(misaligned):
            _warn_misaligned(track, misaligned, label)
        return track

    # ------------------------------------------------------------ properties
    @property
    def waypoints(self) -> NDArray[np.float64]:
        """Centre-line points (DeepRacer's ``params["waypoints"]``)."""
        return self.center

    def to_array(self) -> NDArray[np.float64]:
        """The (N, 6) route array."""
        return np.concatenate([self.center, self.inner, self.outer], axis=1)

    def reversed(self) -> Track:
        """The same road driven the other way, as DeepRacer's reverse direction.

        DeepRacer reverses every row list (centre line, borders): index k is the old
        row N - 1 - k (on a loop, whose last row repeats the first, waypoint 0 is still
        the start line), and progress grows the other way round; ``is_reversed`` is
        then True. Reversing twice gives the original.
        """
        track = Track(
            self.center[::-1],
            self.inner[::-1],
            self.outer[::-1],
            name=self.name,
            closed=self.closed,
        )
        track.is_reversed = not self.is_reversed
        return track

    def __repr__(self) -> str:
        shape = "closed" if self.closed else "open"
        return f"Track({self.name!r}, {shape}, {len(self.center)} waypoints, {self.length:.2f} m)"

    # -------------------------------------------------------------- geometry
    def project(self, xy: ArrayLike) -> TrackProjection:
        """Project points (shape (2,) or (..., 2)) onto the nearest centre-line segment."""
        pts = np.asarray(xy, dtype=np.float64)
        if pts.shape[-1:] != (2,):
            raise RacingError(f"project: expected points of shape (..., 2), got {pts.shape}")
        if pts.ndim == 1:
            x, y = pts.tolist()
            return self._project_one(x, y)
        lead = pts.shape[:-1]
        flat = pts.reshape(-1, 2)
        px = flat[:, 0:1] - self._ax  # (M, S)
        py = flat[:, 1:2] - self._ay
        t = (px * self._dx + py * self._dy) * self._inv_len2
        np.clip(t, 0.0, 1.0, out=t)
        ex = px - t * self._dx
        ey = py - t * self._dy
        d2 = ex * ex + ey * ey + self._penalty
        s = np.argmin(d2, axis=1)
        rows = np.arange(len(s))
        ts = t[rows, s]
        exs, eys = ex[rows, s], ey[rows, s]
        dist = np.sqrt(exs * exs + eys * eys)
        side = self._ux[s] * eys - self._uy[s] * exs
        lateral = np.where(side >= 0, dist, -dist)

        along = self.cumulative[s] + ts * self._seg_len[s]
        if self.closed:
            along = np.mod(along, self.length)
        progress = 100.0 * along / self.length
        heading = _wrap_deg(self._h0[s] + ts * self._dheading[s])
        closest = np.stack([s, self._next_wp[s]], axis=-1)

        def shape(a: NDArray) -> NDArray:
            return a.reshape(lead + a.shape[1:])

        return TrackProjection(
            progress=shape(progress),
            projection_distance=shape(along),
            distance_from_center=shape(dist),
            lateral=shape(lateral),
            is_left_of_center=shape(side > 0),
            closest_waypoints=shape(closest),
            segment=shape(s),
            track_width=shape(self._w0[s] + ts * self._dw[s]),
            heading=shape(heading),
            half_width_left=shape(self._hwl0[s] + ts * self._dhwl[s]),
            half_width_right=shape(self._hwr0[s] + ts * self._dhwr[s]),
        )

    def _nearest(self, x: float, y: float) -> tuple[int, float, float, float]:
        """(segment s, parameter t, offset ex, ey from the nearest point) for one point.

        Exactly the batch search's answer: inside the grid only the cell's
        candidate segments are scanned, with the batch path's float operations in
        the same order (the zero penalty of valid segments adds nothing); off the
        grid, or for a non-finite point, the whole numpy search runs.
        """
        fi = (x - self._grid_x0) * self._inv_cell
        fj = (y - self._grid_y0) * self._inv_cell
        if 0.0 <= fi < self._grid_nx and 0.0 <= fj < self._grid_ny:  # False for NaN
            i, j = int(fi), int(fj)
            key = i * self._grid_ny + j
            cands = self._cells.get(key)
            if cands is None:
                cands = self._cells[key] = self._cell_candidates(i, j)
            _, bs, bt, bex, bey = _nearest_of(x, y, cands)
            return bs, bt, bex, bey
        pxa = x - self._ax
        pya = y - self._ay
        tt = (pxa * self._dx + pya * self._dy) * self._inv_len2
        np.clip(tt, 0.0, 1.0, out=tt)
        exa = pxa - tt * self._dx
        eya = pya - tt * self._dy
        s = int(np.argmin(exa * exa + eya * eya + self._penalty))
        return s, float(tt[s]), float(exa[s]), float(eya[s])

    def _along(self, x: float, y: float) -> float:
        """``project((x, y)).projection_distance`` as a float."""
        s, ts, _, _ = self._nearest(x, y)
        row = self._rows[s]
        along = row[2] + ts * row[3]
        return along % self.length if self.closed else along

    def project_point(self, x: float, y: float) -> PointProjection:
        """:meth:`project` of one point ``(x, y)``, as Python scalars (bit-identical)."""
        s, ts, exs, eys = self._nearest(x, y)
        ux, uy, cum, seg_len, h0, dh, w0, dw, hwl0, dhwl, hwr0, dhwr = self._rows[s][:12]
        dist = math.sqrt(exs * exs + eys * eys)
        side = ux * eys - uy * exs
        along = cum + ts * seg_len
        if self.closed:
            along = along % self.length
        h = h0 + ts * dh
        return PointProjection(  # positional (field order): cheaper than keywords
            100.0 * along / self.length,
            along,
            dist,
            dist if side >= 0 else -dist,
            side > 0,
            self._closest_pairs[s],
            s,
            w0 + ts * dw,
            180.0 - (180.0 - h) % 360.0,
            hwl0 + ts * dhwl,
            hwr0 + ts * dhwr,
        )

    def _project_one(self, x: float, y: float) -> TrackProjection:
        """:meth:`project` for one point, on Python floats (bit-identical to the batch path)."""
        p = self.project_point(x, y)
        # One array for the float fields, handed out as 0-d views (cheaper than 8 arrays).
        f = np.array(
            (
                p.progress,
                p.projection_distance,
                p.distance_from_center,
                p.lateral,
                p.track_width,
                p.heading,
                p.half_width_left,
                p.half_width_right,
            )
        )
        return TrackProjection(
            f[0, ...],  # progress
            f[1, ...],  # projection_distance
            f[2, ...],  # distance_from_center
            f[3, ...],  # lateral
            np.array(p.is_left_of_center),  # is_left_of_center
            self._closest_rows[p.segment].copy(),  # closest_waypoints
            np.array(p.segment, dtype=np.int64),  # segment
            f[4, ...],  # track_width
            f[5, ...],  # heading
            f[6, ...],  # half_width_left
            f[7, ...],  # half_width_right
        )

    def on_track(self, xy: ArrayLike) -> NDArray[np.bool_]:
        """Whether points lie on the road surface between the borders (borders included).

        An exact point-in-polygon test (even-odd rule) on the outline made of the
        inner and outer border polylines, plus a distance test so that points on a
        border count as on the road.
        """
        pts = np.asarray(xy, dtype=np.float64)
        if pts.shape[-1:] != (2,):
            raise RacingError(f"on_track: expected points of shape (..., 2), got {pts.shape}")
        if pts.ndim == 2 and len(pts) <= _FAST_MAX:
            one = self._on_track_one
            fast = [one(px, py) for px, py in pts.tolist()]
            if None not in fast:
                return np.array(fast, dtype=np.bool_)
        elif pts.ndim == 1:
            x, y = pts.tolist()
            hit = self._on_track_one(x, y)
            if hit is not None:
                return np.array(hit)
        return self._on_track_batch(pts)

    def _on_track_one(self, x: float, y: float) -> bool | None:
        """:meth:`on_track` for one point on Python floats; None when it needs the batch path.

        Only the edges of the point's band (see :meth:`_edge_bands`) can straddle
        its horizontal line or lie within the on-border distance, so the crossing
        count and the border test, done with the batch path's float operations,
        give its answer exactly.  None for a point that is not finite.
        """
        bands = self._bands if self._bands is not None else self._edge_bands()
        if not (math.isfinite(x) and math.isfinite(y)):
            return None
        fb = (y - self._band_y0) * self._inv_band
        if not 0.0 <= fb < self._band_n:
            # Above or below every edge (by more than the border tolerance): no edge
            # straddles the point's line or comes within the tolerance, so it is off.
            return False
        crossings, edges = bands[int(fb)]
        inside = False
        for x0, y0, y1, dx, inv_dy in crossings:
            if (y0 > y) != (y1 > y) and x - x0 < (y - y0) * inv_dy * dx:
                inside = not inside
        if inside:
            return True
        return _nearest_of(x, y, edges)[0] <= self._edge_eps2

    def _on_track_batch(self, pts: NDArray[np.float64]) -> NDArray[np.bool_]:
        """:meth:`on_track` vectorised over any number of points (shape (..., 2))."""
        flat = pts.reshape(-1, 2)
        px = flat[:, 0:1] - self._ex0  # (M, E)
        py = flat[:, 1:2] - self._ey0
        # Crossing number: edges straddling the point's horizontal line, crossed to its right.
        straddle = (self._ey0 > flat[:, 1:2]) != (self._ey1 > flat[:, 1:2])
        x_cross = py * self._inv_edy * self._edx
        inside = np.count_nonzero(straddle & (px < x_cross), axis=1) % 2 == 1
        out = ~inside
        if out.any():
            # Only points found outside need the (costlier) on-a-border test.
            pxo, pyo = px[out], py[out]
            t = np.clip((pxo * self._edx + pyo * self._edy) * self._inv_elen2, 0.0, 1.0)
            gx = pxo - t * self._edx
            gy = pyo - t * self._edy
            inside[out] = np.min(gx * gx + gy * gy, axis=1) <= self._edge_eps2
        return np.asarray(inside.reshape(pts.shape[:-1]))

    @staticmethod
    def wheel_positions(
        x: float, y: float, yaw: float, length: float = 0.30, width: float = 0.20
    ) -> NDArray[np.float64]:
        """Contact points of the four wheels (front-left, front-right, rear-left, rear-right).

        The wheels sit at the corners of a ``length`` x ``width`` rectangle centred
        on the car's centre ``(x, y)``, rotated by ``yaw`` (radians).
        """
        fx, fy, fyaw, fl, fw = _real(x), _real(y), _real(yaw), _real(length), _real(width)
        if (
            fx is not None
            and fy is not None
            and fyaw is not None
            and fl is not None
            and fw is not None
        ):
            # All scalars: the batch arithmetic below, on Python floats.
            co, si = math.cos(fyaw), math.sin(fyaw)
            hl, hw = 0.5 * fl, 0.5 * fw
            return np.array(
                (
                    fx + co * hl - si * hw,
                    fy + si * hl + co * hw,
                    fx + co * hl - si * -hw,
                    fy + si * hl + co * -hw,
                    fx + co * -hl - si * hw,
                    fy + si * -hl + co * hw,
                    fx + co * -hl - si * -hw,
                    fy + si * -hl + co * -hw,
                )
            ).reshape(4, 2)
        c, s = np.cos(yaw), np.sin(yaw)
        fwd = np.array([0.5, 0.5, -0.5, -0.5]) * length
        left = np.array([0.5, -0.5, 0.5, -0.5]) * width
        return np.stack([x + c * fwd - s * left, y + s * fwd + c * left], axis=-1)

    def all_wheels_on_track(
        self, x: float, y: float, yaw: float, length: float = 0.30, width: float = 0.20
    ) -> bool:
        """DeepRacer's ``all_wheels_on_track``: all four wheel contact points are on the road."""
        return bool(self.on_track(self.wheel_positions(x, y, yaw, length, width)).all())

    def wheels_on_track(
        self, x: float, y: float, yaw: float, length: float = 0.30, width: float = 0.20
    ) -> tuple[bool, ...]:
        """``on_track(wheel_positions(...))`` for one car, as four Python bools."""
        co, si = math.cos(yaw), math.sin(yaw)
        hl, hw = 0.5 * length, 0.5 * width
        # The same float operations, in the same order, as wheel_positions' scalar path.
        wheels = (
            (x + co * hl - si * hw, y + si * hl + co * hw),
            (x + co * hl - si * -hw, y + si * hl + co * -hw),
            (x + co * -hl - si * hw, y + si * -hl + co * hw),
            (x + co * -hl - si * -hw, y + si * -hl + co * -hw),
        )
        one = self._on_track_one
        fast = tuple(one(wx, wy) for wx, wy in wheels)
        if None in fast:
            return tuple(bool(v) for v in self._on_track_batch(np.array(wheels)))
        return fast  # type: ignore[return-value]  # no None left

    def _locate(self, distance: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """Segment index and parameter t in [0, 1] at arc length(s) ``distance``."""
        d = np.asarray(distance, dtype=np.float64)
        d = np.mod(d, self.length) if self.closed else np.clip(d, 0.0, self.length)
        s = np.searchsorted(self.cumulative, d, side="right") - 1
        s = np.clip(s, 0, len(self._seg_len) - 1)
        seg_len = self._seg_len[s]
        t = np.where(seg_len > 0, (d - self.cumulative[s]) / np.where(seg_len > 0, seg_len, 1.0), 0)
        return s, np.clip(t, 0.0, 1.0)

    def _locate_one(self, d: float) -> tuple[int, float]:
        """:meth:`_locate` for one finite distance, on Python floats (same operations)."""
        if self.closed:
            d = d % self.length
        else:
            d = 0.0 if d < 0.0 else (self.length if d > self.length else d)
        s = bisect.bisect_right(self._cum_list, d) - 1
        s = 0 if s < 0 else (self._n_seg - 1 if s >= self._n_seg else s)
        seg_len = self._rows[s][3]
        t = (d - self._cum_list[s]) / seg_len if seg_len > 0 else 0.0
        return s, (0.0 if t < 0.0 else (1.0 if t > 1.0 else t))

    def _pose_one(self, d: float, lat: float) -> tuple[float, float, float]:
        """:meth:`pose_at` for one finite distance and offset, on Python floats."""
        if self.closed:
            d = d % self.length
        else:
            d = 0.0 if d < 0.0 else (self.length if d > self.length else d)
        cum = self._cum_list
        s = bisect.bisect_right(cum, d) - 1
        s = 0 if s < 0 else (self._n_seg - 1 if s >= self._n_seg else s)
        row = self._rows[s]
        t = (d - cum[s]) / row[3] if row[3] > 0 else 0.0
        t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
        yaw = math.radians(row[4] + t * row[5])
        x = (row[12] + t * row[14]) - lat * math.sin(yaw)
        y = (row[13] + t * row[15]) + lat * math.cos(yaw)
        return x, y, math.radians(180.0 - (180.0 - math.degrees(yaw)) % 360.0)

    def pose_point(self, distance: float, lateral: float = 0.0) -> tuple[float, float, float]:
        """:meth:`pose_at` of one distance and offset, as Python floats."""
        if math.isfinite(distance) and math.isfinite(lateral):
            return self._pose_one(distance, lateral)
        x, y, yaw = self.pose_at(distance, lateral)
        return float(x), float(y), float(yaw)

    def pose_at(
        self, distance: ArrayLike, lateral: ArrayLike = 0.0
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """(x, y, yaw in radians) at arc length ``distance`` and signed ``lateral`` offset.

        Arc length wraps on loops and clips on open tracks.  The offset is taken
        along the left normal of the interpolated track direction, so poses along
        a lane are continuous; ``yaw`` is the track direction.
        """
        fast = self._pose_fast(distance, lateral)
        if fast is not None:
            return fast
        s, t = self._locate(distance)
        lat = np.asarray(lateral, dtype=np.float64)
        yaw = np.radians(self._h0[s] + t * self._dheading[s])
        cx = self._ax[s] + t * self._dx[s]
        cy = self._ay[s] + t * self._dy[s]
        x = cx - lat * np.sin(yaw)
        y = cy + lat * np.cos(yaw)
        yaw = np.radians(_wrap_deg(np.degrees(yaw)))
        return np.asarray(x), np.asarray(y), np.asarray(yaw)

    def _pose_fast(
        self, distance: ArrayLike, lateral: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]] | None:
        """:meth:`pose_at` for a few finite values (lateral a scalar or the same shape), else None."""
        lat = _real(lateral)
        d = _real(distance)
        if d is not None:
            if lat is None or not (math.isfinite(d) and math.isfinite(lat)):
                return None  # a scalar distance broadcast over offsets, or NaN / inf
            x, y, yaw = self._pose_one(d, lat)
            return np.asarray(x), np.asarray(y), np.asarray(yaw)
        ds = _small_reals(distance)
        if ds is None:
            return None
        if lat is not None:
            lats = [lat] * len(ds)
        else:
            lat_list = _small_reals(lateral)
            if lat_list is None or len(lat_list) != len(ds):
                return None
            lats = lat_list
        if not (all(map(math.isfinite, ds)) and all(map(math.isfinite, lats))):
            return None
        xs, ys, yaws = zip(*map(self._pose_one, ds, lats), strict=True)
        return np.array(xs), np.array(ys), np.array(yaws)

    def lane(self, which: LaneName) -> NDArray[np.float64]:
        """Lane centre line (N, 2): halfway between the centre line and a border."""
        if which == "center":
            return self.center.copy()
        if which == "inner":
            return 0.5 * (self.center + self.inner)
        if which == "outer":
            return 0.5 * (self.center + self.outer)
        raise RacingError(f"lane: unknown lane {which!r}; expected 'center', 'inner' or 'outer'")

    def lane_lateral(self, which: LaneName, distance: ArrayLike) -> NDArray[np.float64]:
        """Signed lateral offset (+ = left) of a lane's centre at arc length ``distance``."""
        d = _real(distance)
        if d is not None and math.isfinite(d) and which in ("inner", "outer"):
            s1, t1 = self._locate_one(d)
            row = self._rows[s1]
            if (which == "inner") == self.inner_is_left:
                return np.asarray(0.5 * (row[8] + t1 * row[9]))
            return np.asarray(-0.5 * (row[10] + t1 * row[11]))
        s, t = self._locate(distance)
        if which == "center":
            return np.zeros_like(t)
        left = self._hwl0[s] + t * self._dhwl[s]
        right = self._hwr0[s] + t * self._dhwr[s]
        if which not in ("inner", "outer"):
            raise RacingError(
                f"lane_lateral: unknown lane {which!r}; expected 'center', 'inner' or 'outer'"
            )
        on_left = (which == "inner") == self.inner_is_left
        return np.asarray(0.5 * left if on_left else -0.5 * right)

    def sample_start_poses(
        self,
        rng: np.random.Generator,
        n: int = 1,
        *,
        randomize: bool = True,
        spacing: float = 0.6,
        max_lateral_fraction: float = 0.3,
    ) -> NDArray[np.float64]:
        """Start poses (n, 3) of ``(x, y, yaw)``.

        ``randomize=False``: a starting grid.  Car 0 is on the centre line at
        waypoint 0 (n == 1) or, for several cars, in the left lane at waypoint 0;
        car k is ``k * spacing`` metres behind it, alternating left / right lanes.
        On an open track, which has nothing behind waypoint 0, the grid is shifted
        forward so the last car sits at waypoint 0.

        ``randomize=True``: arc positions uniform over the track, at least
        ``spacing`` apart (see :meth:`_random_distances`), each with a lateral
        offset uniform within ``max_lateral_fraction`` of the half-width on its side.
        """
        if n < 1:
            raise RacingError(f"sample_start_poses: n must be >= 1, got {n}")
        if spacing < 0:
            raise RacingError(f"sample_start_poses: spacing must be >= 0, got {spacing}")
        if not 0 <= max_lateral_fraction < 1:
            raise RacingError(
                "sample_start_poses: max_lateral_fraction must be in [0, 1), "
                f"got {max_lateral_fraction}"
            )
        if not randomize:
            needed = (n if self.closed else n - 1) * spacing
            if n > 1 and needed > self.length:
                raise RacingError(
                    f"sample_start_poses: {n} cars {spacing} m apart do not fit on "
                    f"{self.name!r} ({self.length:.2f} m)"
                )
            k = np.arange(n)
            dist = -spacing * k if self.closed else spacing * (n - 1 - k)
            if n == 1:
                lat = np.zeros(1)
            else:
                lat_left = self.lane_lateral("inner" if self.inner_is_left else "outer", dist)
                lat_right = self.lane_lateral("outer" if self.inner_is_left else "inner", dist)
                lat = np.where(k % 2 == 0, lat_left, lat_right)
        else:
            dist = self._random_distances(rng, n, spacing)
            s, t = self._locate(dist)
            left = self._hwl0[s] + t * self._dhwl[s]
            right = self._hwr0[s] + t * self._dhwr[s]
            u = rng.uniform(-1.0, 1.0, size=n) * max_lateral_fraction
            lat = np.where(u >= 0, u * left, u * right)
        x, y, yaw = self.pose_at(dist, lat)
        return np.stack([x, y, yaw], axis=-1)

    def _random_distances(self, rng: np.random.Generator, n: int, spacing: float) -> NDArray:
        """n arc positions, uniform over all placements at least ``spacing`` apart.

        The classic construction: n sorted uniforms on the length left over after
        reserving the gaps, the k-th shifted by k gaps; on a loop the whole set is
        then rotated by a uniform offset (so the wrap-around gap is respected too).
        Car order is shuffled.  On an open track the ends keep a car length free.
        """
        if self.closed:
            lo, room = 0.0, self.length - n * spacing
        else:
            lo = min(_END_MARGIN, self.length / 4)
            room = self.length - 2 * lo - (n - 1) * spacing
        if room < 0:
            raise RacingError(
                f"sample_start_poses: {n} cars {spacing} m apart do not fit on "
                f"{self.name!r} ({self.length:.2f} m)"
            )
        dist = lo + np.sort(rng.uniform(0.0, room, size=n)) + spacing * np.arange(n)
        if self.closed:
            dist = np.mod(dist + rng.uniform(0.0, self.length), self.length)
        return np.asarray(rng.permutation(dist))


#: Most rows a route file may have: DeepRacer's own have 50 - 300; a million rows is
#: a waypoint every 8 mm on the largest allowed loop (4 x MAX_EXTENT_M), and loads in
#: seconds (docs/results/bench_track_load.json).
MAX_ROWS = 1_000_000


def _check_npy_header(path: Path) -> None:
    """Refuse a ``.npy`` whose header cannot describe a route, before reading its data.

    The header gives the dtype and shape; ``np.load`` would otherwise allocate
    whatever the header claims (a 5 kB file can claim 600 GB) or read a
    truncated file. Checked: a numeric dtype, shape (N, 6), N <= MAX_ROWS, and a
    data size that matches the file's.
    """
    try:
        with path.open("rb") as fh:
            version = npformat.read_magic(fh)
            if version == (1, 0):
                shape, _, dtype = npformat.read_array_header_1_0(fh)
            elif version in ((2, 0), (3, 0)):
                shape, _, dtype = npformat.read_array_header_2_0(fh)
            else:
                raise ValueError(f"unsupported .npy version {version}")
            offset = fh.tell()
    except (OSError, ValueError, EOFError) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise TrackFormatError(f"{path}: unreadable .npy header ({reason})") from None
    if dtype.hasobject:
        raise TrackFormatError(
            f"{path}: unreadable .npy file (an object array; routes are numbers)"
        )
    if not np.issubdtype(dtype, np.number):
        raise TrackFormatError(f"{path}: expected a numeric array, got dtype {dtype}")
    if len(shape) != 2 or shape[1] != 6:
        raise TrackFormatError(f"{path}: expected shape (N, 6), got {tuple(shape)}")
    if shape[0] > MAX_ROWS:
        raise TrackFormatError(
            f"{path}: the header claims {shape[0]:,} rows; a route has at most {MAX_ROWS:,}"
        )
    expected = shape[0] * shape[1] * dtype.itemsize
    actual = path.stat().st_size - offset
    if actual != expected:
        raise TrackFormatError(
            f"{path}: the header's shape {tuple(shape)} of {dtype} needs {expected:,} bytes of "
            f"data, the file has {actual:,} (truncated or not written by numpy.save)"
        )


def _read_route_file(path: str | Path) -> tuple[Path, NDArray[np.number]]:
    """A route ``.npy`` file's array, its header checked before its data is read."""
    p = Path(path)
    if p.suffix != ".npy":
        raise TrackFormatError(f"{p}: not a .npy route file")
    try:
        with p.open("rb") as fh:
            magic = fh.read(6)
    except FileNotFoundError:
        raise TrackFormatError(f"{p}: file not found") from None
    except OSError as exc:
        raise TrackFormatError(f"{p}: cannot read ({exc.strerror or exc})") from None
    if magic != b"\x93NUMPY":
        # np.load would take it for a pickle; it is more often a CSV or text export.
        what = "empty" if not magic else "no NumPy header"
        raise TrackFormatError(f"{p}: not a .npy file ({what}; save routes with numpy.save)")
    _check_npy_header(p)
    try:
        data = np.load(p, allow_pickle=False)
    except FileNotFoundError:
        raise TrackFormatError(f"{p}: file not found") from None
    except (OSError, ValueError, EOFError) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise TrackFormatError(f"{p}: unreadable .npy file ({reason})") from None
    if not isinstance(data, np.ndarray) or not np.issubdtype(data.dtype, np.number):
        raise TrackFormatError(f"{p}: expected a numeric array, got dtype {data.dtype}")
    return p, data


def load_track(path: str | Path, *, warn: bool = True) -> Track:
    """Load and validate a route ``.npy`` file; bad files raise :class:`TrackFormatError`."""
    p, data = _read_route_file(path)
    return Track.from_array(data, name=p.stem, source=str(p), warn=warn)


class RouteSummary(NamedTuple):
    """The few numbers ``race tracks`` lists for a route."""

    name: str
    length: float
    """Centre-line length, metres (:attr:`Track.length`)."""
    min_width: float
    """Narrowest inner-to-outer border distance at a waypoint, metres."""
    max_width: float
    waypoints: int
    """Rows, a loop's closing row included (``len(Track.center)``)."""
    closed: bool


def track_summary(track: Track) -> RouteSummary:
    """The listing's numbers of a built track."""
    width = np.linalg.norm(track.inner - track.outer, axis=1)
    return RouteSummary(
        track.name,
        track.length,
        float(width.min()),
        float(width.max()),
        len(track.center),
        track.closed,
    )


def route_summary(path: str | Path) -> RouteSummary:
    """The listing's numbers of a route file, without building its :class:`Track`.

    Building a track (tangents, half-widths, the border search grids, the crossing
    checks) costs about 15 ms a file; listing 130 files needs only the length, the
    widths and the loop flag, read here from the raw rows with the loader's own
    header checks and loop rule (:func:`_close_route`). It does not validate the
    geometry: use it for the shipped files, which the tests load in full
    (tests/sim/test_deepracer_tracks.py), and :func:`load_track` for anything else.
    """
    p, raw = _read_route_file(path)

    def fail(problem: str) -> TrackFormatError:
        return TrackFormatError(f"{p}: {problem}")

    data = np.asarray(raw, dtype=np.float64)
    if len(data) < 4 or not np.isfinite(data).all():
        raise fail("not a route (under 4 rows or a non-finite value); load it for the reason")
    data, closed, _, step = _close_route(data, str(p), fail, warn=False)
    width = np.linalg.norm(data[:, 2:4] - data[:, 4:6], axis=1)
    return RouteSummary(
        p.stem, float(np.sum(step)), float(width.min()), float(width.max()), len(data), closed
    )


def project_track_names() -> list[str]:
    """Names of the project's own tracks (``tracks/*.npy``), sorted."""
    return sorted(p.stem for p in _TRACKS_DIR.glob("*.npy"))


def deepracer_track_names() -> list[str]:
    """DeepRacer's track names (``tracks/deepracer/*.npy``, the simapp's route files), sorted."""
    return sorted(p.stem for p in _DEEPRACER_DIR.glob("*.npy"))


def shipped_track_names() -> list[str]:
    """Every track selectable by name: the project's own first, then DeepRacer's."""
    return project_track_names() + deepracer_track_names()


def shipped_track_path(name: str) -> Path | None:
    """The route file of a shipped track name, or None (the project's own win a clash)."""
    for folder in (_TRACKS_DIR, _DEEPRACER_DIR):
        path = folder / f"{name}.npy"
        if name and "/" not in name and "\\" not in name and path.is_file():
            return path
    return None


def get_track(name_or_path: str | Path) -> Track:
    """A shipped track by name (``"oval"``, DeepRacer's ``"reInvent2019_track"``) or any route file by path."""
    text = str(name_or_path)
    shipped = shipped_track_path(text)
    if shipped is not None:
        # A shipped file's oddities are known and documented (tracks/deepracer/NOTICE).
        return load_track(shipped, warn=False)
    path = Path(name_or_path)
    if path.suffix == ".npy" or path.exists():
        return load_track(path)
    raise RacingError(unknown_track_message(text))


def unknown_track_message(text: str) -> str:
    """One line for a track option that names neither a shipped track nor a file.

    A path (a ``.npy`` name or one with a folder) gets "no such file"; a name gets
    up to three close shipped names, never the whole list.
    """
    if text.endswith(".npy") or "/" in text or "\\" in text:
        return f"track {text!r}: no such file"
    names = shipped_track_names()
    close = _close_track_names(text, names)
    hint = f"; did you mean {', '.join(repr(n) for n in close)}?" if close else ""
    # Route names never hold spaces; the DeepRacer console's display names ("Forever
    # Raceway") do, and the simapp's route files carry no table from one to the other.
    display = (
        "; DeepRacer console display names are not route names, give the route name"
        if " " in text.strip()
        else ""
    )
    return (
        f"unknown track {text!r}{hint}{display} (`race tracks` lists the {len(names)} shipped "
        f"tracks: {', '.join(project_track_names())} and DeepRacer's by their route names)"
    )


def _close_track_names(text: str, names: list[str]) -> list[str]:
    """Up to three shipped names like ``text``, ignoring case, spaces and underscores."""
    if not text:
        return []

    def norm(name: str) -> str:
        return "".join(ch for ch in name.lower() if ch.isalnum())

    key = norm(text)
    keyed = {norm(n): n for n in reversed(names)}  # the project's own win a clash
    close = [n for n in names if key and key in norm(n)][:3]
    if not close:
        close = [keyed[k] for k in difflib.get_close_matches(key, list(keyed), n=3, cutoff=0.6)]
    if not close:  # a word of a display name inside a route name ("Tokyo Training")
        words = [norm(w) for w in text.replace("_", " ").split() if len(norm(w)) >= 4]
        close = [n for n in names if any(w in norm(n) for w in words)][:3]
    return close
