"""Stage 1 obstacles: static boxes placed in the lanes of a track.

A lane is halfway between the centre line and a border (DeepRacer's
definition). Boxes are placed alternating between the inner and outer lane, at
random, or at explicit (progress %, lane) positions, and always at least
``min_gap`` metres apart along the track.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from racing.errors import RacingError
from racing.sim.dynamics import CarConfig
from racing.sim.track import Track

Placement = Literal["alternate", "random", "explicit"]
Lane = Literal["inner", "outer"]

#: Largest box side or height, metres: a box must fit in a lane of a 0.6 - 2 m road.
MAX_BOX_SIDE = 2.0


@dataclass(frozen=True)
class ObstacleConfig:
    """Where and how many boxes go on the track.

    ``size`` is (length along the track, width across it) in metres; centred in a
    lane, a box leaves ``road width / 2 - size[1] / 2`` metres beside it for a
    0.2 m car, so narrow (0.6 m) roads need boxes narrower than the default. With
    ``placement="explicit"``, ``positions`` lists (progress %, lane) pairs.
    ``randomize_each_episode``: draw new positions at every reset (from the env's
    RNG) for "alternate" and "random" placements.
    """

    count: int = 3
    size: tuple[float, float] = (0.5, 0.4)
    height: float = 0.3
    placement: Placement = "alternate"
    positions: tuple[tuple[float, str], ...] = field(default_factory=tuple)
    min_gap: float = 2.0
    randomize_each_episode: bool = True

    def __post_init__(self) -> None:
        if self.placement not in ("alternate", "random", "explicit"):
            raise RacingError(
                f"obstacle placement must be 'alternate', 'random' or 'explicit', got {self.placement!r}"
            )
        if self.placement == "explicit":
            for prog, lane in self.positions:
                if not 0.0 <= float(prog) <= 100.0:
                    raise RacingError(f"obstacle progress must be within [0, 100] %, got {prog}")
                if lane not in ("inner", "outer"):
                    raise RacingError(f"obstacle lane must be 'inner' or 'outer', got {lane!r}")
        elif self.count < 0:
            raise RacingError(f"obstacle count must be >= 0, got {self.count}")
        if min(self.size) <= 0 or self.height <= 0:
            raise RacingError(
                f"obstacle size and height must be positive, got {self.size}, {self.height}"
            )
        if max(*self.size, self.height) > MAX_BOX_SIDE:
            raise RacingError(
                f"obstacle size and height must be at most {MAX_BOX_SIDE:g} m (DeepRacer's boxes "
                f"are about 0.5 m), got size {self.size}, height {self.height}"
            )

    @property
    def num_boxes(self) -> int:
        """How many boxes this config places (the explicit positions, or ``count``)."""
        return len(self.positions) if self.placement == "explicit" else self.count


def box_poses(
    track: Track,
    config: ObstacleConfig,
    rng: np.random.Generator,
    keep_clear: Sequence[float] = (),
    clear_radius: float = 1.5,
) -> NDArray[np.float64]:
    """Box poses (n, 3) of (x, y, yaw) for a config.

    ``keep_clear`` lists arc lengths (e.g. the cars' start positions) that no box
    may be within ``clear_radius`` metres of, for the random placements.
    """
    n = config.num_boxes
    if n == 0:
        return np.zeros((0, 3))
    if config.placement == "explicit":
        dist = np.array([float(p) / 100.0 * track.length for p, _ in config.positions])
        lanes: list[Lane] = [lane for _, lane in config.positions]  # type: ignore[misc]
    else:
        dist = _spaced_distances(track, n, config.min_gap, rng, keep_clear, clear_radius)
        if config.placement == "alternate":
            first = int(rng.integers(2))
            lanes = ["inner" if (k + first) % 2 == 0 else "outer" for k in range(n)]
        else:
            lanes = ["inner" if rng.random() < 0.5 else "outer" for _ in range(n)]
    lateral = np.array(
        [float(track.lane_lateral(lane, d)) for lane, d in zip(lanes, dist, strict=True)]
    )
    x, y, yaw = track.pose_at(dist, lateral)
    poses = np.stack([np.atleast_1d(x), np.atleast_1d(y), np.atleast_1d(yaw)], axis=1)
    _check_boxes(track, config, poses, dist, keep_clear, clear_radius)
    return poses


def _check_boxes(
    track: Track,
    config: ObstacleConfig,
    poses: NDArray[np.float64],
    dist: NDArray[np.float64],
    keep_clear: Sequence[float],
    clear_radius: float,
) -> None:
    """Refuse boxes that would end every episode at step 0: on a start, overlapping, too wide."""
    width = np.atleast_1d(track.project(poses[:, :2]).track_width)
    for k in range(len(poses)):
        if config.size[1] >= width[k]:
            raise RacingError(
                f"obstacle box {k} is {config.size[1]:g} m wide on a {width[k]:.2f} m road: "
                "no room to pass; use a smaller obstacle size"
            )
        # Placed boxes keep clear_radius from the starts; a given box must at least not
        # touch a car on its start (the car's half-length plus the box's, and 5 cm).
        clear = (
            clear_radius
            if config.placement != "explicit"
            else 0.5 * (config.size[0] + CarConfig().length) + 0.05
        )
        for start in keep_clear:
            gap = abs(dist[k] - start)
            if track.closed:
                gap = min(gap, track.length - gap)
            if gap < clear:
                raise RacingError(
                    f"obstacle box {k} at progress {100 * dist[k] / track.length:.1f}% is "
                    f"{gap:.2f} m from a car's start (a box must be {clear:.2f} m clear)"
                )
    reach = float(np.hypot(*config.size))
    for k in range(len(poses)):
        for m in range(k + 1, len(poses)):
            apart = float(np.hypot(*(poses[k, :2] - poses[m, :2])))
            if apart < reach:
                raise RacingError(
                    f"obstacle boxes {k} and {m} overlap ({apart:.2f} m apart; a "
                    f"{config.size[0]:g} x {config.size[1]:g} m box needs {reach:.2f} m)"
                )


def _spaced_distances(
    track: Track,
    n: int,
    min_gap: float,
    rng: np.random.Generator,
    keep_clear: Sequence[float],
    clear_radius: float,
) -> NDArray[np.float64]:
    usable = track.length if track.closed else track.length - 2.0
    if n * min_gap > usable:
        raise RacingError(
            f"{n} boxes {min_gap} m apart do not fit on {track.name!r} ({track.length:.1f} m)"
        )
    for _ in range(2000):
        # Evenly spread with jitter: always feasible and well mixed around the lap.
        spacing = usable / n
        offset = rng.uniform(0.0, spacing)
        jitter = rng.uniform(-0.25, 0.25, size=n) * max(spacing - min_gap, 0.0)
        dist = offset + spacing * np.arange(n) + jitter
        if not track.closed:
            dist += 1.0
        dist = dist % track.length if track.closed else dist
        srt = np.sort(dist)
        gaps = np.diff(srt)
        if track.closed:
            gaps = np.append(gaps, srt[0] + track.length - srt[-1])
        if len(gaps) and gaps.min() < min_gap:
            continue
        if keep_clear:
            d = np.abs(dist[:, None] - np.asarray(keep_clear, dtype=np.float64)[None, :])
            if track.closed:
                d = np.minimum(d, track.length - d)
            if d.min() < clear_radius:
                continue
        return dist
    raise RacingError(
        f"could not place {n} boxes {min_gap} m apart, clear of the start, on {track.name!r}"
    )
