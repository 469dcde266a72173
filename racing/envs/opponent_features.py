"""Other cars in the state observation (stage 2 and 3 from the state vector).

The state vector (:data:`racing.sensing.features.CAR_FEATURE_NAMES`) describes the
car itself and the road ahead, nothing of the other cars, so a state-vector actor
racing lane-changing bots drives blind: it can only win when the bots happen to
leave its lane free (stage 2 from behind won 50% with 5 crashes in 10 before this
option). With ``opponent_features = k`` (a :class:`~racing.envs.spec.RaceSpec`
option) the observation gets, for the ``k`` other racing cars nearest along the
track within ``[-BEHIND, AHEAD]`` metres, four numbers: the gap along the track
(their distance travelled minus ours, as a fraction of ``AHEAD``; < 0 behind),
their lateral offset from the centre line as a fraction of the half width (+ =
left, the scale of the car's own ``lateral`` feature), their speed minus ours as
a fraction of the top speed, and a presence flag; an empty slot is ``(1, 0, 0, 0)``.
It is the privileged counterpart of what the camera shows, as DeepRacer's
``other_cars_*`` params are for reward functions.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from racing.race.core import RaceCore
from racing.sensing.camera_config import CameraConfig
from racing.sensing.features import CAMERA_VIEW_MASK
from racing.sensing.visibility import box_points, in_view

AHEAD = 4.0  # metres ahead along the track that a car is reported
BEHIND = 1.5  # metres behind: a car alongside or just behind can still be hit
PER_CAR = 4


def car_in_view(core: RaceCore, ego: int, other: int, camera: CameraConfig) -> bool:
    """Whether any part of car ``other``'s body is inside car ``ego``'s camera view."""
    car = core.config.world.car
    them, me = core.world.car_state(other), core.world.car_state(ego)
    pts = box_points(them.x, them.y, them.yaw, (car.length, car.width), car.height)
    return bool(in_view(pts, me.x, me.y, me.yaw, camera).any())


def opponent_features(
    core: RaceCore, ego: int, k: int, camera: CameraConfig | None = None
) -> NDArray[np.float32]:
    """``4 * k`` features of the cars nearest to car ``ego`` along the track; with a
    ``camera``, of those its camera shows only (a car alongside or behind is left out)."""
    out = np.zeros((k, PER_CAR), dtype=np.float32)
    out[:, 0] = 1.0
    here = core.race_position_m(ego)
    me = core.world.car_state(ego)
    max_speed = core.config.world.car.max_speed
    rows = []
    for j in range(core.config.num_cars):
        if j == ego or not core.trackers[j].active:
            continue
        gap = core.race_position_m(j) - here
        if core.track.closed:  # a lapped car is as near as the shorter way round
            length = core.track.length
            gap = (gap + length / 2) % length - length / 2
        if not -BEHIND <= gap <= AHEAD:
            continue
        if camera is not None and not car_in_view(core, ego, j, camera):
            continue
        proj = core.projection(j)
        half = max(proj.track_width / 2, 1e-6)
        speed = core.world.car_state(j).speed - me.speed
        rows.append((abs(gap), gap / AHEAD, proj.lateral / half, speed / max_speed))
    rows.sort()
    for slot, (_, gap, lateral, speed) in enumerate(rows[:k]):
        out[slot] = (gap, lateral, speed, 1.0)
    return out.reshape(-1)


def state_observation(
    core: RaceCore, index: int, k: int, view: str = "full", camera: CameraConfig | None = None
) -> NDArray[np.float32]:
    """The car's state observation: its own features, then ``k`` opponent slots.

    ``view = "camera"`` zeroes the car's features that no camera frame shows
    (:data:`~racing.sensing.features.CAMERA_VISIBLE_FEATURES`) and lists only the
    other cars inside ``camera``'s view: a teacher that reads only those must act on
    what its camera student can see (one that brakes for a car beside it teaches a
    student to brake at an empty road). Zeroed, not dropped, so the vector's shape
    (and any critic reading it) is the same for both views.
    """
    own = core.features(index)
    if view == "camera":
        own = own * CAMERA_VIEW_MASK
    if k <= 0:
        return own
    seen = (camera or CameraConfig()) if view == "camera" else None
    return np.concatenate([own, opponent_features(core, index, k, seen)])
