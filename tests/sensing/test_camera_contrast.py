"""Every car stands out from the road in the grayscale camera.

A camera student can only avoid a car it can see. Under TinyRenderer's flat shading a
side face is drawn at 0.60-0.72 of its colour, as is the road mesh, by where on the
track it lies; a car whose gray falls inside the road's range vanishes into it. The
bright red and blue of the first two cars did exactly that (sides gray 47-56 and 46-54
against the road's 45-54), so these tests hold every car colour away from the road and
the ground: in closed form over a wider shading range (0.60-0.95, a margin for light
and geometry), and in PyBullet's own images (the old blue, purple and brown fail there).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import replace

import cv2
import numpy as np
import pytest

from racing.sensing import fast_camera as fc
from racing.sensing.bullet_camera import BulletCamera
from racing.sensing.camera_config import CameraConfig
from racing.sim.track import get_track
from racing.sim.world import CAR_COLORS, GROUND_RGBA, ROAD_RGBA, World

#: Gray levels (of 255) that separate a car from the road and the ground at the least.
MIN_CONTRAST = 12


def _gray(rgba: tuple[float, ...], intensity: np.ndarray) -> np.ndarray:
    rgb = fc.shade_rgb(rgba, intensity)
    return cv2.cvtColor(rgb.reshape(-1, 1, 3), cv2.COLOR_RGB2GRAY).reshape(-1).astype(int)


def _car_face_intensities() -> np.ndarray:
    """Every side face a car can turn to the light, and its roof."""
    yaws = np.linspace(0.0, 2.0 * math.pi, 73)
    sides = [fc.face_intensity((math.cos(a), math.sin(a), 0.0)) for a in yaws]
    return np.array([*sides, fc.face_intensity((0.0, 0.0, 1.0))])


def test_every_car_colour_is_apart_from_the_road_and_the_ground() -> None:
    # The road is a bare-vertex mesh shaded by its azimuth (0.60-0.72); checked over 0.60-0.95.
    road = _gray(ROAD_RGBA, np.linspace(fc.AMBIENT, fc.AMBIENT + fc.DIFFUSE, 71))
    ground = _gray(GROUND_RGBA, np.array([fc.face_intensity((0.0, 0.0, 1.0))]))
    faces = _car_face_intensities()
    for colour in CAR_COLORS:
        car = _gray(colour, faces)
        gap_road = np.abs(car[:, None] - road[None, :]).min()
        gap_ground = np.abs(car[:, None] - ground[None, :]).min()
        assert gap_road >= MIN_CONTRAST, (colour, car.min(), car.max(), road.min(), road.max())
        assert gap_ground >= MIN_CONTRAST, (colour, car.min(), car.max(), ground)


def test_car_colours_are_distinct_hues() -> None:
    """Dark is what the gray camera needs; the colour camera and the videos still tell
    the cars apart."""
    rgb = np.array([c[:3] for c in CAR_COLORS])
    gaps = np.abs(rgb[:, None, :] - rgb[None, :, :]).sum(axis=2)
    np.fill_diagonal(gaps, np.inf)
    assert gaps.min() >= 0.1


@pytest.fixture(scope="module")
def world() -> Iterator[World]:
    """The oval with the camera car and one car of every colour (parked far off)."""
    w = World(get_track("oval"))
    for k in range(len(CAR_COLORS)):
        w.add_car(-1000.0 - 10.0 * k, -1000.0, 0.0)
    yield w
    w.close()


@pytest.mark.parametrize("car", range(1, len(CAR_COLORS)))
@pytest.mark.parametrize(("s", "dyaw"), [(3.0, 0.0), (9.0, 0.7), (15.0, -1.2)])
def test_a_car_ahead_stands_out_in_tinyrenderer(
    world: World, car: int, s: float, dyaw: float
) -> None:
    """PyBullet's reference renderer, gray: the car 1.2 m ahead on the road differs from
    the road around it, pixel by pixel."""
    track = world.track
    x, y, heading = (float(np.asarray(v).reshape(-1)[0]) for v in track.pose_at(np.array([s])))
    h = math.radians(heading)
    world.reset_car(0, x, y, h)
    ahead = (x + 1.2 * math.cos(h), y + 1.2 * math.sin(h))
    world.reset_car(car, ahead[0], ahead[1], h + dyaw)
    try:
        cfg = CameraConfig(renderer="tiny")
        cam = BulletCamera(replace(cfg, grayscale=False), world)
        eye, forward = cfg.lens_poses(world.car_state(0))[0]
        rgba, seg = cam.capture(world, eye, forward, segmentation=True)
        assert seg is not None
        gray = cv2.cvtColor(np.ascontiguousarray(rgba[:, :, :3]), cv2.COLOR_RGB2GRAY).astype(int)
        car_px = gray[seg == world.car_ids[car]]
        road_px = gray[fc.true_classes(world, seg) == fc.CLASS_ROAD]
        assert car_px.size > 50 and road_px.size > 500
        lo, hi = np.percentile(road_px, [1, 99])
        apart = (car_px < lo - MIN_CONTRAST) | (car_px > hi + MIN_CONTRAST)
        assert apart.mean() >= 0.95, (car, car_px.min(), car_px.max(), lo, hi)
    finally:
        world.reset_car(car, -1000.0 - 10.0 * car, -1000.0, 0.0)
