"""A top-down map of a track with every car and box on it (OpenCV drawing, no PyBullet)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import cv2
import numpy as np
from numpy.typing import NDArray

from racing.sim.track import Track
from racing.sim.world import CAR_COLORS

if TYPE_CHECKING:
    from racing.race.view import RaceView

MAP_SIZE = 480


def _bgr(rgba: tuple[float, ...]) -> tuple[int, int, int]:
    return int(rgba[2] * 255), int(rgba[1] * 255), int(rgba[0] * 255)


class TopDownMap:
    """A static raster of the track plus a transform from metres to pixels."""

    def __init__(self, track: Track, size: int = MAP_SIZE, margin: float = 0.5) -> None:
        pts = np.concatenate([track.inner, track.outer])
        lo = pts.min(0) - margin
        hi = pts.max(0) + margin
        self.scale = size / float(max(hi - lo))
        self.offset = lo
        self.size = size
        self.track = track
        img = np.full((size, size, 3), (40, 95, 45), np.uint8)
        inner, outer = self.to_px(track.inner), self.to_px(track.outer)
        for i in range(len(inner) - 1):
            quad = np.array([inner[i], inner[i + 1], outer[i + 1], outer[i]], np.int32)
            cv2.fillConvexPoly(img, quad, (80, 78, 76), lineType=cv2.LINE_AA)
        cv2.polylines(img, [inner], track.closed, (240, 240, 240), 1, cv2.LINE_AA)
        cv2.polylines(img, [outer], track.closed, (240, 240, 240), 1, cv2.LINE_AA)
        center = self.to_px(track.center)
        for i in range(0, len(center) - 1, 2):
            cv2.line(img, tuple(center[i]), tuple(center[i + 1]), (30, 200, 240), 1, cv2.LINE_AA)
        start = self.to_px(np.stack([track.inner[0], track.outer[0]]))
        cv2.line(img, tuple(start[0]), tuple(start[1]), (255, 255, 255), 2, cv2.LINE_AA)
        self.base = img

    def preview(self, label_every: int = 10, arrows: int = 12) -> NDArray[np.uint8]:
        """The map annotated for reading a track: driving-direction arrows along the
        centre line and the waypoint index of every ``label_every``-th waypoint (the
        indices a reward's ``closest_waypoints`` name), set outside the road."""
        img = self.base.copy()
        track = self.track
        n = len(track.center) - (1 if track.closed else 0)
        for tail, head in self.direction_arrows(arrows):
            cv2.arrowedLine(
                img, self.to_px(tail).tolist(), self.to_px(head).tolist(), (0, 0, 255), 2,
                cv2.LINE_AA, tipLength=0.45,
            )  # fmt: skip
        font, scale = cv2.FONT_HERSHEY_SIMPLEX, 0.3 if self.size < 360 else 0.38
        for k in range(0, n, label_every):
            # Beyond the outer border, on the normal through the waypoint.
            c, o = track.center[k], track.outer[k]
            away = o - c
            norm = float(np.hypot(*away)) or 1.0
            spot = o + away / norm * (10.0 / self.scale)
            text = str(k)
            (w, h), _ = cv2.getTextSize(text, font, scale, 1)
            px, py = self.to_px(spot)
            # Kept inside the tile (the margin beyond a border is small on small tiles).
            org = (
                int(min(max(px - w / 2, 2), self.size - w - 2)),
                int(min(max(py + h / 2, h + 2), self.size - 3)),
            )
            cv2.circle(img, tuple(self.to_px(c)), 2, (255, 255, 255), -1, cv2.LINE_AA)
            cv2.putText(img, text, org, font, scale, (0, 0, 0), 3, cv2.LINE_AA)
            cv2.putText(img, text, org, font, scale, (255, 255, 255), 1, cv2.LINE_AA)
        return img

    def direction_arrows(self, count: int) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:
        """(tail, head) in metres of ``count`` arrows on the centre line, evenly spaced,
        pointing the driving direction, each about 4 % of the map long."""
        track = self.track
        arrow_m = 0.04 * self.size / self.scale
        out = []
        for d in (np.arange(count) + 0.5) * track.length / count:
            x, y, yaw = (float(v[0]) for v in track.pose_at(np.array([d])))
            out.append(
                (
                    np.array([x, y]),
                    np.array([x + arrow_m * math.cos(yaw), y + arrow_m * math.sin(yaw)]),
                )
            )
        return out

    def to_px(self, xy: NDArray[np.float64]) -> NDArray[np.int32]:
        """World (x, y) metres to image pixels (y flipped: the image's rows grow downwards)."""
        p = (np.asarray(xy, dtype=np.float64) - self.offset) * self.scale
        return np.stack([p[..., 0], self.size - p[..., 1]], axis=-1).round().astype(np.int32)

    def rect(
        self, x: float, y: float, yaw: float, length: float, width: float
    ) -> NDArray[np.int32]:
        """Pixel corners of a ``length`` x ``width`` box centred at (x, y), turned by ``yaw``."""
        c, s = math.cos(yaw), math.sin(yaw)
        corners = np.array(
            [
                [length / 2, width / 2],
                [length / 2, -width / 2],
                [-length / 2, -width / 2],
                [-length / 2, width / 2],
            ]
        )
        world = corners @ np.array([[c, s], [-s, c]]) + np.array([x, y])
        return self.to_px(world)

    def draw(self, race: RaceView) -> NDArray[np.uint8]:
        """The map with every box and every car still racing, now."""
        img = self.base.copy()
        world = race.world
        for b in range(len(world.box_ids)):
            x, y, yaw = world.box_pose(b)
            size = world.box_sizes[b]
            cv2.fillConvexPoly(
                img, self.rect(x, y, yaw, size[0], size[1]), (20, 120, 240), cv2.LINE_AA
            )
        car = world.config.car
        for i in range(world.num_cars):
            if race.started and not race.active(i):
                continue
            st = world.car_state(i)
            poly = self.rect(
                st.x, st.y, st.yaw, car.length * 1.6, car.width * 1.6
            )  # enlarged to be visible
            cv2.fillConvexPoly(img, poly, _bgr(CAR_COLORS[i % len(CAR_COLORS)]), cv2.LINE_AA)
            cv2.polylines(img, [poly], True, (255, 255, 255), 1, cv2.LINE_AA)
        return img
