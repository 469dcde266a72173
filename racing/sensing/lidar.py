"""A 2D lidar: ranges from the car to the track's borders, boxes and other cars.

DeepRacer Evo's sensor, with the figures of DeepRacer's simulation application
as defaults: 64 beams spread evenly from -150 to +150 degrees (0 = straight
ahead, + = left, as ROS orders a scan), ranges 0.15-12 m read to 0.01 m, with
Gaussian noise of sd 0.01 m. A beam that meets nothing within range reads the
maximum range; a hit nearer than the minimum range reads the minimum.

The sensor sits at the car's centre, in the plane of the road: borders are
walls (the painted lines of the real track are seen as the lidar of a car on a
walled track would see them), boxes and other cars their footprint rectangles.

Three outputs, by DeepRacer's sensor names (``LidarConfig.output``):

* ``"LIDAR"``: the ``samples`` ranges, metres.
* ``"SECTOR_LIDAR"``: ``sectors`` (8) equal groups of beams, each 1.0 when its
  nearest range is below ``clip_distance`` (0.5 m), else 0.0.
* ``"DISCRETIZED_SECTOR_LIDAR"``: per sector, the nearest range clipped at
  ``clip_distance`` (2.0 m) and binned into ``values_per_sector`` (8) equal bins,
  one-hot; a sector with nothing nearer than the clip distance is all zeros.

The borders do not move, so they are binned once into a uniform grid; each beam
walks the grid cells it crosses (Amanatides and Woo's traversal) and stops at
the first cell that starts beyond its nearest hit. Boxes and cars, a handful
of segments, are tested against every beam. Both loops are Numba-compiled.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from racing.errors import RacingError
from racing.sim.track import Track

LidarOutput = Literal["LIDAR", "SECTOR_LIDAR", "DISCRETIZED_SECTOR_LIDAR"]
_DEFAULT_CLIP = {"SECTOR_LIDAR": 0.5, "DISCRETIZED_SECTOR_LIDAR": 2.0}
#: Older names of :class:`LidarConfig` fields still read (presets, run folders' config,
#: env options): old name -> field.
LIDAR_ALIASES = {"kind": "output"}


@dataclass(frozen=True)
class LidarConfig:
    """The lidar's beams, range, noise and output (DeepRacer's simapp defaults)."""

    output: LidarOutput = "LIDAR"
    """Which of DeepRacer's three lidar outputs the sensor gives (module docstring)."""
    samples: int = 64
    min_angle_deg: float = -150.0
    max_angle_deg: float = 150.0
    min_range: float = 0.15
    max_range: float = 12.0
    resolution: float = 0.01
    """Readings are rounded to this step (0: no rounding)."""
    noise_std: float = 0.01
    """Gaussian noise on each reading, metres (0: exact)."""
    sectors: int = 8
    values_per_sector: int = 8
    clip_distance: float | None = None
    """Sector threshold: 0.5 m for SECTOR_LIDAR, 2.0 m for DISCRETIZED_SECTOR_LIDAR."""

    def __post_init__(self) -> None:
        if self.output not in ("LIDAR", "SECTOR_LIDAR", "DISCRETIZED_SECTOR_LIDAR"):
            raise RacingError(
                "lidar output must be 'LIDAR', 'SECTOR_LIDAR' or 'DISCRETIZED_SECTOR_LIDAR', "
                f"got {self.output!r}"
            )
        if self.samples < 1:
            raise RacingError(f"lidar samples must be >= 1, got {self.samples}")
        if not 0 <= self.min_range < self.max_range:
            raise RacingError(
                f"lidar range must satisfy 0 <= min < max, got {self.min_range}..{self.max_range}"
            )
        if self.min_angle_deg > self.max_angle_deg:
            raise RacingError(
                f"lidar min_angle_deg {self.min_angle_deg} is above max_angle_deg {self.max_angle_deg}"
            )
        if self.resolution < 0 or self.noise_std < 0:
            raise RacingError("lidar resolution and noise_std must be >= 0")
        if self.output != "LIDAR":
            if self.sectors < 1 or self.samples % self.sectors:
                raise RacingError(
                    f"lidar samples ({self.samples}) must split evenly into sectors ({self.sectors})"
                )
            if self.values_per_sector < 1:
                raise RacingError(
                    f"lidar values_per_sector must be >= 1, got {self.values_per_sector}"
                )
            if self.clip_distance is not None and self.clip_distance <= 0:
                raise RacingError(f"lidar clip_distance must be > 0, got {self.clip_distance}")

    @property
    def clip(self) -> float:
        """The sector threshold in force."""
        return self.clip_distance if self.clip_distance is not None else _DEFAULT_CLIP[self.output]

    @property
    def size(self) -> int:
        """Length of the observation vector."""
        if self.output == "LIDAR":
            return self.samples
        if self.output == "SECTOR_LIDAR":
            return self.sectors
        return self.sectors * self.values_per_sector

    @property
    def low_high(self) -> tuple[float, float]:
        """Bounds of every observation value."""
        return (self.min_range, self.max_range) if self.output == "LIDAR" else (0.0, 1.0)

    def angles(self) -> NDArray[np.float64]:
        """Beam angles relative to the car's heading, radians, ascending (right to left)."""
        if self.samples == 1:
            return np.array([math.radians(0.5 * (self.min_angle_deg + self.max_angle_deg))])
        return np.radians(np.linspace(self.min_angle_deg, self.max_angle_deg, self.samples))


def lidar_options(options: Mapping[str, Any]) -> dict[str, Any]:
    """``options`` (a dict of :class:`LidarConfig` fields) with an older field name read
    as the field it became (:data:`LIDAR_ALIASES`: ``kind`` -> ``output``)."""
    out = dict(options)
    for old, new in LIDAR_ALIASES.items():
        if old in out:
            if new in out:
                raise RacingError(
                    f"lidar options {old!r} and {new!r} are one option under its older and "
                    f"its current name: give {new!r} only"
                )
            out[new] = out.pop(old)
    return out


def rectangle_segments(
    x: float, y: float, yaw: float, length: float, width: float
) -> list[tuple[float, float, float, float]]:
    """The four sides ``(ax, ay, ex, ey)`` of a ``length`` x ``width`` rectangle at a pose."""
    c, s = math.cos(yaw), math.sin(yaw)
    hl, hw = 0.5 * length, 0.5 * width
    corners = [
        (x + c * fx - s * fy, y + s * fx + c * fy)
        for fx, fy in ((hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw))
    ]
    return [
        (ax, ay, bx - ax, by - ay)
        for (ax, ay), (bx, by) in zip(corners, corners[1:] + corners[:1], strict=True)
    ]


class Lidar:
    """A lidar on one track: :meth:`ranges` casts the beams, :meth:`observe` gives the output."""

    def __init__(self, track: Track, config: LidarConfig | None = None, cell: float = 0.5) -> None:
        self.config = config or LidarConfig()
        self._angles = self.config.angles()
        borders = [track.inner, track.outer]
        a = np.concatenate([b[:-1] for b in borders])
        e = np.concatenate([np.diff(b, axis=0) for b in borders])
        keep = np.any(e != 0, axis=1)
        self.segments = np.ascontiguousarray(np.concatenate([a[keep], e[keep]], axis=1))
        self._build_grid(cell)
        self._out = np.empty(len(self._angles))
        self._no_extra = np.zeros((0, 4))
        self._no_noise = np.zeros(len(self._angles))

    def _build_grid(self, cell: float) -> None:
        """Bin every border segment into each grid cell its bounding box touches."""
        a, e = self.segments[:, :2], self.segments[:, 2:]
        lo = np.minimum(a, a + e)
        hi = np.maximum(a, a + e)
        self._x0, self._y0 = float(lo[:, 0].min()) - cell, float(lo[:, 1].min()) - cell
        self._cell = cell
        self._nx = math.ceil((float(hi[:, 0].max()) - self._x0) / cell) + 2
        self._ny = math.ceil((float(hi[:, 1].max()) - self._y0) / cell) + 2
        i0 = np.floor((lo[:, 0] - self._x0) / cell).astype(np.int64)
        i1 = np.floor((hi[:, 0] - self._x0) / cell).astype(np.int64)
        j0 = np.floor((lo[:, 1] - self._y0) / cell).astype(np.int64)
        j1 = np.floor((hi[:, 1] - self._y0) / cell).astype(np.int64)
        cells, items = [], []
        for s in range(len(self.segments)):
            for i in range(i0[s], i1[s] + 1):
                for j in range(j0[s], j1[s] + 1):
                    cells.append(i * self._ny + j)
                    items.append(s)
        cells_arr = np.asarray(cells, dtype=np.int64)
        order = np.argsort(cells_arr, kind="stable")
        self._cell_items = np.asarray(items, dtype=np.int64)[order]
        counts = np.bincount(cells_arr, minlength=self._nx * self._ny)
        self._cell_start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)

    def distances(
        self, x: float, y: float, yaw: float, extra: NDArray[np.float64] | None = None
    ) -> NDArray[np.float64]:
        """Exact distance of each beam's nearest hit (inf beyond ``max_range``), no noise.

        ``extra``: (E, 4) segments ``(ax, ay, ex, ey)`` of boxes and cars.
        """
        out = np.empty(len(self._angles))
        self._cast(x, y, yaw, extra, out)
        return out

    def _cast(
        self,
        x: float,
        y: float,
        yaw: float,
        extra: NDArray[np.float64] | None,
        out: NDArray[np.float64],
    ) -> None:
        """Write each beam's exact nearest-hit distance into ``out`` (inf beyond range)."""
        from racing.sensing.lidar_kernels import cast_rays

        segs = self._no_extra if extra is None or len(extra) == 0 else extra
        cast_rays(
            float(x), float(y), float(yaw), self._angles, self.config.max_range,
            self.segments, self._cell_start, self._cell_items, self._x0, self._y0,
            self._cell, self._nx, self._ny, np.ascontiguousarray(segs, dtype=np.float64), out,
        )  # fmt: skip

    def ranges(
        self,
        x: float,
        y: float,
        yaw: float,
        extra: NDArray[np.float64] | None = None,
        rng: np.random.Generator | None = None,
    ) -> NDArray[np.float64]:
        """The readings: distances with noise (from ``rng``), clipped to range, rounded."""
        from racing.sensing.lidar_kernels import _finish

        cfg = self.config
        d = self._out
        self._cast(x, y, yaw, extra, d)
        noisy = rng is not None and cfg.noise_std > 0
        noise = rng.standard_normal(len(d)) if noisy else self._no_noise  # type: ignore[union-attr]
        out = np.empty(len(d))
        _finish(d, noise, cfg.noise_std if noisy else 0.0, cfg.resolution, cfg.min_range,
                cfg.max_range, out)  # fmt: skip
        return out

    def observe(
        self,
        x: float,
        y: float,
        yaw: float,
        extra: NDArray[np.float64] | None = None,
        rng: np.random.Generator | None = None,
    ) -> NDArray[np.float32]:
        """The configured output (see the module docstring), float32."""
        return sector_output(self.config, self.ranges(x, y, yaw, extra, rng))


def sector_output(config: LidarConfig, ranges: NDArray[np.float64]) -> NDArray[np.float32]:
    """Ranges turned into the ``config.output`` form (ranges unchanged for "LIDAR")."""
    from racing.sensing.lidar_kernels import _sectors

    if config.output == "LIDAR":
        return ranges.astype(np.float32)
    out = np.zeros(config.size, dtype=np.float32)
    onehot = config.output == "DISCRETIZED_SECTOR_LIDAR"
    _sectors(ranges, config.sectors, config.values_per_sector, config.clip, onehot, out)
    return out


def __getattr__(name: str) -> object:
    # The compiled kernels, from their own module: importing this one (a config check
    # does, for LidarConfig) must not load Numba.
    if name == "cast_rays":
        from racing.sensing import lidar_kernels

        return lidar_kernels.cast_rays
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "LIDAR_ALIASES",
    "Lidar",
    "LidarConfig",
    "LidarOutput",
    "lidar_options",
    "rectangle_segments",
    "sector_output",
]
