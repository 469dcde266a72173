"""The fast camera's compiled kernels: OpenCV's gray conversion, the flat-layer
composition, and the depth-buffered box drawing (order-independent, occlusion,
paint over a body's lowest strip)."""

from __future__ import annotations

import cv2
import numpy as np

from racing.sensing.camera_config import CameraConfig
from racing.sensing.fast_camera import FastCamera
from racing.sensing.raster import compose_gray, gray_level
from racing.sim.track import get_track
from racing.sim.world import World


def test_gray_level_is_opencvs_conversion() -> None:
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (200_000, 3), dtype=np.uint8)
    rgb[:8] = [[0, 0, 0], [255, 255, 255], [255, 0, 0], [0, 255, 0], [0, 0, 255], [1, 2, 3]] + [
        [128, 128, 128]
    ] * 2
    want = cv2.cvtColor(rgb.reshape(-1, 1, 3), cv2.COLOR_RGB2GRAY).reshape(-1)
    got = np.array([gray_level(int(r), int(g), int(b)) for r, g, b in rgb[:20_000]])
    assert np.array_equal(got, want[:20_000])


def test_compose_gray_matches_the_opencv_pipeline() -> None:
    rng = np.random.default_rng(1)
    h, w, row0 = 90, 160, 30
    low = rng.integers(0, 256, (h, w, 4), dtype=np.uint8)
    centre = rng.integers(0, 256, (h, w), dtype=np.uint8)
    cap = np.where(rng.random((h, w)) < 0.2, 255, 0).astype(np.uint8)
    valid = np.where(rng.random((h, w)) < 0.9, 255, 0).astype(np.uint8)
    img = np.full((h + row0, w), 7, np.uint8)
    mask = np.full((h + row0, w), 9, np.uint8)
    compose_gray(low, centre, cap, valid, img, mask, row0)
    # The reference: the same steps with OpenCV (as the RGB and label modes do).
    layer = np.maximum(low[..., 0], cap)
    _, border = cv2.threshold(np.ascontiguousarray(low[..., 1]), 127, 255, cv2.THRESH_BINARY)
    _, line = cv2.threshold(centre, 127, 255, cv2.THRESH_BINARY)
    paint = cv2.bitwise_and(cv2.max(border, line), valid)
    want = np.where(paint > 0, low[..., 2], layer)
    assert np.array_equal(img[row0:], want) and np.array_equal(mask[row0:], paint)
    assert (img[:row0] == 7).all() and (mask[:row0] == 9).all()  # rows above are left alone


def _scene() -> tuple[World, FastCamera]:
    track = get_track("oval")
    world = World(track)
    x, y, yaw = (float(v) for v in track.pose_at(1.0))
    world.add_car(x, y, yaw)
    c, s = np.cos(yaw), np.sin(yaw)
    # A box 1.2 m ahead and another car 2.2 m ahead behind it, half hidden.
    world.add_box(x + 1.2 * c, y + 1.2 * s, yaw, size=(0.3, 0.3), height=0.2)
    world.add_car(x + 2.2 * c - 0.15 * s, y + 2.2 * s + 0.15 * c, yaw + 0.4)
    return world, FastCamera(CameraConfig(), world)


def test_boxes_are_depth_buffered_in_any_order() -> None:
    world, cam = _scene()
    boxes, colours = cam._objects(world)
    drawn = cam._render_lens(world, 0, 0, "label", (boxes, colours))
    flipped = cam._render_lens(world, 0, 0, "gray", (boxes[::-1].copy(), colours[::-1].copy()))
    straight = cam._render_lens(world, 0, 0, "gray", (boxes, colours))
    assert np.array_equal(flipped, straight)
    # Only the box and the car behind it: each alone covers some pixels, and together
    # the nearer box hides part of the car.
    only_box = cam._render_lens(world, 0, 0, "label", (boxes[:1], colours[:1]))
    only_far_car = cam._render_lens(world, 0, 0, "label", (boxes[2:], colours[2:]))
    obj = 5
    box_px, car_px = only_box == obj, only_far_car == obj
    assert box_px.sum() > 50 and car_px.sum() > 50 and (box_px & car_px).any()
    both = cam._render_lens(world, 0, 0, "gray", (boxes[[0, 2]], colours[[0, 2]]))
    box_gray = cam._render_lens(world, 0, 0, "gray", (boxes[:1], colours[:1]))
    overlap = box_px & car_px
    assert np.array_equal(both[overlap], box_gray[overlap])
    assert (drawn == obj).sum() == (box_px | car_px).sum()
    world.close()
