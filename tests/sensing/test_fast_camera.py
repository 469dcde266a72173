"""The fast camera: same images as TinyRenderer on a few poses, shapes, modes, factory."""

from __future__ import annotations

import math
from dataclasses import replace

import cv2
import numpy as np
import pytest

from racing.sensing import fast_camera as fc
from racing.sensing.bullet_camera import BulletCamera
from racing.sensing.camera_config import CameraConfig
from racing.sensing.cameras import make_camera
from racing.sim.track import get_track
from racing.sim.world import World


@pytest.fixture(scope="module")
def world() -> World:
    """The oval with the camera car, two other cars and two boxes in view."""
    w = World(get_track("oval"))
    x, y, heading = (float(np.asarray(v).reshape(-1)[0]) for v in w.track.pose_at(np.array([3.0])))
    yaw = math.radians(heading)
    w.add_car(x, y, yaw)
    w.add_car(x + 1.2 * math.cos(yaw), y + 1.2 * math.sin(yaw), yaw + 0.4)
    w.add_car(-1000.0, -1000.0, 0.0)
    w.add_box(x + 2.2 * math.cos(yaw + 0.2), y + 2.2 * math.sin(yaw + 0.2), 0.5, size=(0.4, 0.5))
    w.add_box(x + 3.0 * math.cos(yaw - 0.25), y + 3.0 * math.sin(yaw - 0.25), 1.1, size=(0.4, 0.5))
    yield w
    w.close()


def _pose(w: World, s: float, lateral: float, dyaw: float) -> None:
    x, y, heading = (float(np.asarray(v).reshape(-1)[0]) for v in w.track.pose_at(np.array([s])))
    h = math.radians(heading)
    w.reset_car(0, x - lateral * math.sin(h), y + lateral * math.cos(h), h + dyaw)


def _reference_labels(w: World, cfg: CameraConfig) -> tuple[np.ndarray, np.ndarray]:
    """TinyRenderer's grayscale image and per-pixel class (from its segmentation mask)."""
    cam = BulletCamera(replace(cfg, grayscale=False, renderer="tiny"), w)
    eye, forward = cfg.lens_poses(w.car_state(0))[0]
    rgba, seg = cam.capture(w, eye, forward, segmentation=True)
    assert seg is not None
    rgb = rgba[:, :, :3]
    gray = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY)
    return gray, fc.true_classes(w, seg)


@pytest.mark.parametrize(
    ("s", "lateral", "dyaw"),
    [(3.0, 0.0, 0.0), (3.0, 0.15, -0.2), (9.5, -0.2, 0.3), (14.0, 0.1, 0.5)],
)
def test_agrees_with_tinyrenderer(world: World, s: float, lateral: float, dyaw: float) -> None:
    cfg = CameraConfig()
    _pose(world, s, lateral, dyaw)
    fast = fc.FastCamera(cfg, world)
    gray = fast.render(world, 0)[:, :, 0]
    labels = fast.render_labels(world, 0)[0]
    ref_gray, ref_labels = _reference_labels(world, cfg)
    assert float(np.mean(np.abs(gray.astype(np.int16) - ref_gray))) <= 3.0
    groups = {
        "road": (fc.CLASS_ROAD,),
        "paint": (fc.CLASS_BORDER, fc.CLASS_CENTERLINE),
        "object": (fc.CLASS_OBJECT,),
    }
    for name, cls in groups.items():
        a, b = np.isin(ref_labels, cls), np.isin(labels, cls)
        if a.sum() < 20:
            continue
        iou = (a & b).sum() / (a | b).sum()
        assert iou >= 0.9, f"{name} IoU {iou:.3f} at s={s}"


def test_car_against_the_lens_is_near_clipped(world: World) -> None:
    """A car 0.35 m ahead has corners behind the near plane; both renderers clip it alike."""
    _pose(world, 6.0, 0.0, 0.0)
    st = world.car_state(0)
    world.reset_car(1, st.x + 0.42 * math.cos(st.yaw), st.y + 0.42 * math.sin(st.yaw), st.yaw + 1.2)
    try:
        cfg = CameraConfig()
        fast = fc.FastCamera(cfg, world)
        labels = fast.render_labels(world, 0)[0]
        ref_gray, ref_labels = _reference_labels(world, cfg)
        a, b = ref_labels == fc.CLASS_OBJECT, labels == fc.CLASS_OBJECT
        assert a.mean() > 0.3  # the car fills a good part of the view
        assert (a & b).sum() / (a | b).sum() >= 0.95
        gray = fast.render(world, 0)[:, :, 0]
        assert float(np.mean(np.abs(gray.astype(np.int16) - ref_gray))) <= 3.0
    finally:
        x, y, h = (
            float(np.asarray(v).reshape(-1)[0]) for v in world.track.pose_at(np.array([4.2]))
        )
        world.reset_car(1, x, y, math.radians(h) + 0.4)


@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        {"grayscale": False},
        {"stereo": True},
        {"stereo": True, "grayscale": False},
        {"width": 97, "height": 61},
        {"width": 84, "height": 84, "fov_h": 1.4},
    ],
)
def test_shapes_dtypes_and_modes_match_the_reference(world: World, kwargs: dict) -> None:
    _pose(world, 3.0, 0.05, 0.1)
    cfg = CameraConfig(**kwargs)
    fast = make_camera(cfg, world)
    ref = make_camera(replace(cfg, renderer="tiny"), world)
    assert isinstance(fast, fc.FastCamera)
    assert isinstance(ref, BulletCamera)
    img, ref_img = fast.render(world, 0), ref.render(world, 0)
    assert img.dtype == np.uint8
    assert img.shape == ref_img.shape == (cfg.height, cfg.width, cfg.channels)
    assert float(np.mean(np.abs(img.astype(np.int16) - ref_img))) <= 3.0
    if cfg.stereo:
        # The two lenses see different pictures, each matching its own reference lens.
        per = cfg.channels // 2
        assert np.any(img[:, :, :per] != img[:, :, per:])


def test_rgb_and_gray_agree(world: World) -> None:
    _pose(world, 9.5, 0.0, 0.0)
    gray = fc.FastCamera(CameraConfig(), world).render(world, 0)[:, :, 0]
    rgb = fc.FastCamera(CameraConfig(grayscale=False), world).render(world, 0)
    assert float(np.mean(np.abs(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(np.int16) - gray))) < 1


def test_shading_model() -> None:
    # A face turned away from the light gets the ambient term only.
    assert fc.face_intensity(np.array([-1.0, 0.0, 0.0])) == pytest.approx(0.6)
    lz = 1.0 / math.sqrt(0.3**2 + 0.2**2 + 1.0)
    # An upward face: ambient, diffuse and the specular highlight.
    up = fc.face_intensity(np.array([0.0, 0.0, 1.0]))
    assert up == pytest.approx(0.6 + 0.35 * lz + 0.05 * lz**2)
    # 0.95 * 255 truncates to 242 before the light is applied, as TinyRenderer does.
    assert fc.shade_rgb((0.95, 0.45, 0.05, 1.0), 0.6).tolist() == [145, 68, 7]


def test_textures_are_shared_per_track() -> None:
    a, b = World(get_track("oval")), World(get_track("oval"))
    try:
        assert fc.scene_textures(a) is fc.scene_textures(b)
    finally:
        a.close()
        b.close()


def test_renderer_names() -> None:
    assert CameraConfig().renderer == "fast"
    with pytest.raises(ValueError, match="renderer"):
        CameraConfig(renderer="opengl")  # type: ignore[arg-type]
