"""Headless evaluation video: top-down map, chase camera, on-car camera inset and a HUD.

:class:`RaceVideo` composes one frame per control step from a
:class:`~racing.race.view.RaceView` and writes an MP4 with OpenCV. The top-down
map is drawn from the track geometry (not rendered), so it costs little; the
chase camera uses PyBullet's renderer.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np
from numpy.typing import NDArray

from racing.errors import RacingError
from racing.render.topdown import MAP_SIZE, TopDownMap
from racing.sensing.bullet_camera import BulletCamera
from racing.sensing.camera_config import CameraConfig

if TYPE_CHECKING:
    from racing.race.view import RaceView

FRAME_W, FRAME_H = 960, 480
CHASE_W, CHASE_H = 480, 360


class RaceVideo:
    """Writes an evaluation MP4 of a race, following car `ego`."""

    def __init__(self, path: str | Path, race: RaceView, ego: int = 0, fps: float = 15.0) -> None:
        self.path = Path(path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise RacingError(
                f"{self.path}: cannot create its folder ({exc.strerror or exc})"
            ) from exc
        self.race = race
        self.ego = ego
        self.map = TopDownMap(race.track)
        self.chase = BulletCamera(
            replace(
                CameraConfig(), width=CHASE_W, height=CHASE_H, grayscale=False, fov_h=1.2, far=25.0
            ),
            race.world,
        )
        self.writer = cv2.VideoWriter(
            str(self.path), cv2.VideoWriter.fourcc(*"mp4v"), fps, (FRAME_W, FRAME_H)
        )
        if not self.writer.isOpened():
            raise RacingError(f"{self.path}: OpenCV could not open it for writing (mp4v)")
        self.frames = 0

    def chase_frame(self) -> NDArray[np.uint8]:
        """A BGR frame from behind and above the ego car, looking along its heading."""
        st = self.race.car_state(self.ego)
        c, s = math.cos(st.yaw), math.sin(st.yaw)
        eye = np.array([st.x - 0.9 * c, st.y - 0.9 * s, 0.55])
        target = np.array([st.x + 0.6 * c, st.y + 0.6 * s, 0.0])
        d = target - eye
        rgb = self.chase.render_rgb(self.race.world, eye, d / np.linalg.norm(d))
        return cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)

    def add_frame(
        self, ego_camera: NDArray[np.uint8] | None = None, lap: int = 1, extra: str = ""
    ) -> None:
        """Compose and write one frame; `ego_camera` is the learner's own input (H, W, C)."""
        frame = np.zeros((FRAME_H, FRAME_W, 3), np.uint8)
        frame[:, :MAP_SIZE] = self.map.draw(self.race)
        chase = self.chase_frame()
        frame[:CHASE_H, MAP_SIZE : MAP_SIZE + CHASE_W] = chase
        if ego_camera is not None:
            inset = ego_camera[:, :, :3] if ego_camera.shape[2] >= 3 else ego_camera[:, :, :1]
            if inset.shape[2] == 1:
                inset = cv2.cvtColor(inset, cv2.COLOR_GRAY2BGR)
            else:
                inset = cv2.cvtColor(inset, cv2.COLOR_RGB2BGR)
            inset = cv2.resize(inset, (160, 120), interpolation=cv2.INTER_NEAREST)
            x0 = FRAME_W - 160 - 6
            frame[6 : 6 + 120, x0 : x0 + 160] = inset
            cv2.rectangle(frame, (x0 - 1, 5), (x0 + 160, 6 + 120), (255, 255, 255), 1)
            cv2.putText(
                frame,
                "car camera",
                (x0 + 4, 120),
                cv2.FONT_HERSHEY_SIMPLEX,
                0.4,
                (255, 255, 255),
                1,
                cv2.LINE_AA,
            )
        self._hud(frame, lap, extra)
        self.writer.write(frame)
        self.frames += 1

    def _hud(self, frame: NDArray[np.uint8], lap: int, extra: str) -> None:
        race = self.race
        m = race.metrics(self.ego)
        p = race.params(self.ego)
        lines = [
            f"lap {lap}   progress {m['completion_pct']:5.1f}%   step {race.steps(self.ego)}",
            f"speed {p['speed']:.2f} m/s   steering {p['steering_angle']:+5.1f} deg",
            f"position {race.race_position(self.ego)}/{race.num_cars}   "
            f"off-track {m['offtrack_count']}   crashes {m['crash_count']}",
        ]
        if extra:
            lines.append(extra)
        y0 = CHASE_H + 24
        for k, text in enumerate(lines):
            cv2.putText(
                frame,
                text,
                (MAP_SIZE + 12, y0 + 26 * k),
                cv2.FONT_HERSHEY_SIMPLEX,
                0.55,
                (255, 255, 255),
                1,
                cv2.LINE_AA,
            )

    def close(self) -> None:
        """Finish the video file; safe to call twice."""
        if self.writer is not None:
            self.writer.release()
            self.writer = None  # type: ignore[assignment]
