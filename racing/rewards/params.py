"""The DeepRacer ``params`` dict that every reward function receives.

Keys and units follow the AWS DeepRacer reward-function input reference, so a
reward file written for DeepRacer works unchanged:

==============================  ==========================================================
``all_wheels_on_track``         bool, all four wheels on the road surface
``x``, ``y``                    float, car centre, metres
``heading``                     float, car yaw in degrees, (-180, 180]
``distance_from_center``        float, metres from the centre line
``projection_distance``         float, metres along the centre line from waypoint 0
``progress``                    float, percent of the lap completed since the start, 0..100
``steps``                       int, steps completed in this episode
``speed``                       float, commanded speed, m/s (DeepRacer reports the action)
``steering_angle``              float, commanded steering, degrees, + = left
``track_width``                 float, local road width, metres
``track_length``                float, centre-line length, metres
``waypoints``                   list of (x, y) centre-line points
``closest_waypoints``           [previous, next] waypoint indices
``is_left_of_center``           bool
``is_reversed``                 bool, the track is driven against its route file's order (``reverse_direction``)
``is_crashed``                  bool, the car touched a box or another car this step (real contacts)
``is_offtrack``                 bool, all four wheels are off the road
``closest_objects``             [behind, ahead] indices into the objects lists ([0, 0] with no objects, as DeepRacer)
``objects_location``            list of (x, y) of every object (boxes, then other cars; a car that
                                left the race stays in every objects list, where it left, speed 0)
``objects_left_of_center``      list of bool
``object_in_camera``            bool, some object is inside the camera's horizontal field of view, ahead, within range
``objects_distance``            list of float, each object's distance along the centre line from waypoint 0
``objects_distance_from_center`` list of float
``objects_heading``             list of float, degrees (boxes: their yaw; cars: their yaw)
``objects_speed``               list of float, m/s (boxes: 0)
``sim_time``                    float, simulated seconds since the race started (DeepRacer: its
                                simulator's clock; differences between steps agree)
==============================  ==========================================================

Races with more than one car add keys about the other (still racing) cars, each
list in the same order, nearest first not implied (see :func:`race_fields`):

==============================  ==========================================================
``other_cars``                  list of int, the other cars' indices (0-based, as in ``car_<i>``)
``other_cars_location``         list of (forward, left), metres, in the ego car's frame
``other_cars_distance``         list of float, straight-line distance, metres
``other_cars_heading``          list of float, degrees, their yaw minus ours, (-180, 180]
``other_cars_speed``            list of float, m/s, their speed minus ours
``other_cars_progress_gap``     list of float, metres along the track, + = they are ahead
``closest_car``                 int, index into the lists above of the nearest car (-1 if none)
``race_position``               int, 1 = leading
``num_cars``                    int, cars in the race
==============================  ==========================================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class SceneObject:
    """Something on the track other than the ego car: a box or another car, with its
    track projection (computed once per step by the caller)."""

    x: float
    y: float
    heading_deg: float
    speed: float
    body: str  # "box" or "car"
    distance: float  # along the centre line from waypoint 0, metres
    left_of_center: bool
    distance_from_center: float
    # False for a car that has left the race: DeepRacer keeps such a car in the objects
    # lists (their indices stay put), but it is out of everyone's way and out of view.
    racing: bool = True


def wrap_degrees(angle: float) -> float:
    """Wrap an angle in degrees to (-180, 180]."""
    a = math.fmod(angle + 180.0, 360.0)
    if a <= 0:
        a += 360.0
    return a - 180.0


def objects_fields(
    track_length: float,
    closed: bool,
    ego_x: float,
    ego_y: float,
    ego_yaw: float,
    ego_distance: float,
    objects: list[SceneObject],
    camera_fov_h: float = 1.13,
    camera_range: float = 6.0,
) -> dict[str, Any]:
    """DeepRacer's object keys for the ego car and the other objects on the track."""
    if not objects:
        return {
            # DeepRacer's default when the track has no objects.
            "closest_objects": [0, 0],
            "objects_location": [],
            "objects_left_of_center": [],
            "object_in_camera": False,
            "objects_distance": [],
            "objects_distance_from_center": [],
            "objects_heading": [],
            "objects_speed": [],
        }
    # Signed gap along the track from the ego car to each object, wrapped on loops.
    gaps = []
    for o in objects:
        g = o.distance - ego_distance
        if closed:
            g = (g + track_length / 2) % track_length - track_length / 2
        gaps.append(g)
    ahead = [k for k, g in enumerate(gaps) if g >= 0]
    behind = [k for k, g in enumerate(gaps) if g < 0]
    # With nothing ahead (or behind) on an open track, fall back to the extreme one.
    idx_ahead = (
        min(ahead, key=gaps.__getitem__) if ahead else min(range(len(gaps)), key=gaps.__getitem__)
    )
    idx_behind = (
        max(behind, key=gaps.__getitem__) if behind else max(range(len(gaps)), key=gaps.__getitem__)
    )
    c, s = math.cos(ego_yaw), math.sin(ego_yaw)
    half_fov = camera_fov_h / 2
    in_camera = False
    for o in objects:
        if not o.racing:
            continue
        dx, dy = o.x - ego_x, o.y - ego_y
        fwd = dx * c + dy * s
        left = -dx * s + dy * c
        if (
            fwd > 0
            and abs(math.atan2(left, fwd)) <= half_fov
            and math.hypot(fwd, left) <= camera_range
        ):
            in_camera = True
            break
    return {
        "closest_objects": [idx_behind, idx_ahead],
        "objects_location": [(o.x, o.y) for o in objects],
        "objects_left_of_center": [o.left_of_center for o in objects],
        "object_in_camera": in_camera,
        "objects_distance": [o.distance for o in objects],
        "objects_distance_from_center": [o.distance_from_center for o in objects],
        "objects_heading": [o.heading_deg for o in objects],
        "objects_speed": [o.speed for o in objects],
    }


def race_fields(
    ego: Any,
    others: list[Any],
    progress_gaps: list[float],
    position: int,
    num_cars: int,
    indices: list[int],
) -> dict[str, Any]:
    """The race keys of the ego car (states are :class:`~racing.sim.world.CarState`)."""
    c, s = math.cos(ego.yaw), math.sin(ego.yaw)
    loc, dist, head, speed = [], [], [], []
    for o in others:
        dx, dy = o.x - ego.x, o.y - ego.y
        loc.append((c * dx + s * dy, -s * dx + c * dy))
        dist.append(math.hypot(dx, dy))
        head.append(wrap_degrees(math.degrees(o.yaw - ego.yaw)))
        speed.append(o.speed - ego.speed)
    return {
        "other_cars": list(indices),
        "other_cars_location": loc,
        "other_cars_distance": dist,
        "other_cars_heading": head,
        "other_cars_speed": speed,
        "other_cars_progress_gap": [float(g) for g in progress_gaps],
        "closest_car": min(range(len(dist)), key=dist.__getitem__) if dist else -1,
        "race_position": int(position),
        "num_cars": int(num_cars),
    }


RACE_KEYS: tuple[str, ...] = (
    "other_cars",
    "other_cars_location",
    "other_cars_distance",
    "other_cars_heading",
    "other_cars_speed",
    "other_cars_progress_gap",
    "closest_car",
    "race_position",
    "num_cars",
)

PARAM_KEYS: tuple[str, ...] = (
    "all_wheels_on_track",
    "x",
    "y",
    "heading",
    "distance_from_center",
    "projection_distance",
    "progress",
    "steps",
    "speed",
    "steering_angle",
    "track_width",
    "track_length",
    "waypoints",
    "closest_waypoints",
    "is_left_of_center",
    "is_reversed",
    "closest_objects",
    "objects_location",
    "objects_left_of_center",
    "object_in_camera",
    "objects_speed",
    "objects_heading",
    "objects_distance_from_center",
    "objects_distance",
    "is_crashed",
    "is_offtrack",
    "sim_time",
)
