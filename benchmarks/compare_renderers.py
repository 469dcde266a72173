"""Agreement and speed of the fast camera against PyBullet's TinyRenderer.

Samples on-car poses across every shipped track with boxes and other cars in
view, renders each pose with both renderers, and prints JSON: per-class IoU of
the road / border / object masks (TinyRenderer's from its segmentation buffer),
mean absolute grayscale difference, and the time per frame of each renderer.

    .venv/bin/python -m benchmarks.compare_renderers [--poses 240] [--seed 0] [--png out.png] [--threads 1]

Times are CPU seconds of this process (``time.process_time``); pin it to one core
with ``taskset -c 0`` for the one-core figure.

The "border" class is all white-or-yellow paint: the two border lines and the
centre-line dashes (the two are also reported separately).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import time
from collections.abc import Iterator
from dataclasses import replace
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from benchmarks.machine import machine_reference
from racing.sensing import fast_camera as fc
from racing.sensing.bullet_camera import BulletCamera
from racing.sensing.camera_config import CameraConfig
from racing.sim.track import get_track, project_track_names
from racing.sim.world import World

CLASSES = {
    "road": (fc.CLASS_ROAD,),
    "border": (fc.CLASS_BORDER, fc.CLASS_CENTERLINE),
    "object": (fc.CLASS_OBJECT,),
    "border_lines_only": (fc.CLASS_BORDER,),
    "centerline_only": (fc.CLASS_CENTERLINE,),
}
MIN_PIXELS = 20
REPEAT = 20  # fast renders per pose, for a steady timing  # a class with fewer pixels in both images is left out of that pose's IoU


def reference_frame(
    cam: BulletCamera, world: World, car: int
) -> tuple[NDArray[np.uint8], NDArray[np.uint8]]:
    """TinyRenderer's RGB image and class-id image (from its segmentation buffer)."""
    cfg = cam.config
    eye, forward = cfg.lens_poses(world.car_state(car))[0]
    rgba, seg = cam.capture(world, eye, forward, segmentation=True)
    assert seg is not None
    rgb = rgba[:, :, :3]
    seg = seg & ((1 << 24) - 1)
    seg[rgba[:, :, 3] == 0] = -1
    labels = fc.true_classes(world, seg)
    return np.ascontiguousarray(rgb), labels


@contextlib.contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Silence C-level stdout (PyBullet prints a banner on connect) so the JSON stays clean."""
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def place_scene(world: World, rng: np.random.Generator) -> None:
    """Camera car somewhere on the track; boxes and other cars ahead of it, in view."""
    track = world.track
    s = float(rng.uniform(0, track.length))
    x, y, heading = (float(np.asarray(v).reshape(-1)[0]) for v in track.pose_at(np.array([s])))
    yaw = math.radians(heading) + float(rng.normal(0, 0.25))
    proj = track.project(np.array([x, y]))
    half = float(proj.track_width) / 2
    lat = float(rng.uniform(-0.6, 0.6)) * half
    x, y = x - lat * math.sin(math.radians(heading)), y + lat * math.cos(math.radians(heading))
    world.reset_car(0, x, y, yaw)

    def ahead(dmin: float, dmax: float) -> tuple[float, float, float]:
        d = float(rng.uniform(dmin, dmax))
        px, py, ph = (float(np.asarray(v).reshape(-1)[0]) for v in track.pose_at(np.array([s + d])))
        off = float(rng.uniform(-0.7, 0.7)) * half
        h = math.radians(ph)
        return px - off * math.sin(h), py + off * math.cos(h), h + float(rng.normal(0, 0.5))

    def in_view(dmin: float, dmax: float) -> tuple[float, float, float]:
        d = float(rng.uniform(dmin, dmax))
        bearing = yaw + float(rng.uniform(-0.45, 0.45))
        return x + d * math.cos(bearing), y + d * math.sin(bearing), float(rng.uniform(-3.2, 3.2))

    for b in range(len(world.box_ids)):
        world.move_box(b, *(in_view(0.8, 3.5) if rng.random() < 0.7 else ahead(0.7, 3.5)))
    for c in range(1, world.num_cars):
        if c == 1 and rng.random() < 0.3:
            # A car right next to the lens: exercises near-plane clipping.
            d = float(rng.uniform(0.32, 0.5))
            ang = float(rng.uniform(-0.5, 0.5))
            cx = x + (0.14 + d) * math.cos(yaw + ang)
            cy = y + (0.14 + d) * math.sin(yaw + ang)
            world.reset_car(c, cx, cy, yaw + float(rng.normal(0, 0.6)))
        else:
            world.reset_car(c, *(in_view(0.6, 3.0) if rng.random() < 0.7 else ahead(0.5, 3.0)))


def place_scene_camera_only(world: World, rng: np.random.Generator) -> None:
    """A camera pose as in place_scene, leaving the other bodies where they are."""
    track = world.track
    s = float(rng.uniform(0, track.length))
    x, y, heading = (float(np.asarray(v).reshape(-1)[0]) for v in track.pose_at(np.array([s])))
    world.reset_car(0, x, y, math.radians(heading) + float(rng.normal(0, 0.25)))


def _iou(a: NDArray[np.bool_], b: NDArray[np.bool_]) -> tuple[int, int]:
    return int((a & b).sum()), int((a | b).sum())


def compare(poses: int, seed: int, png: str | None, config: CameraConfig) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    machine_before = machine_reference()
    names = project_track_names()
    per_track = [poses // len(names) + (i < poses % len(names)) for i in range(len(names))]
    ious: dict[str, list[float]] = {k: [] for k in CLASSES}
    pooled = {k: [0, 0] for k in CLASSES}
    mads: list[float] = []
    t_ref = t_fast = 0.0
    n_frames = 0
    n_objects = 0
    t_flat = 0.0
    n_flat = 0
    panels: list[NDArray[np.uint8]] = []
    ref_cfg = replace(config, grayscale=False, stereo=False, renderer="tiny")
    for name, count in zip(names, per_track, strict=True):
        with _quiet_stdout():
            world = World(get_track(name))
        for _ in range(3):
            world.add_car(-1000.0, -1000.0, 0.0)
        for k in range(2):
            world.add_box(-990.0 - 3 * k, -1000.0, 0.0, size=(0.4, 0.5))
        ref = BulletCamera(ref_cfg, world)
        fast_gray = fc.FastCamera(replace(config, grayscale=True, stereo=False), world)
        fast_gray.render(world, 0)  # builds the per-mode textures once
        for _ in range(count):
            place_scene(world, rng)
            t0 = time.process_time()
            rgb, ref_labels = reference_frame(ref, world, 0)
            t1 = time.process_time()
            for _ in range(REPEAT):
                gray_fast = fast_gray.render(world, 0)[:, :, 0]
            t2 = time.process_time()
            t_ref += t1 - t0
            t_fast += (t2 - t1) / REPEAT
            n_frames += 1
            n_objects += sum(1 for k in np.unique(ref_labels[ref_labels == fc.CLASS_OBJECT]) if k)
            fast_labels = fast_gray.render_labels(world, 0)[0]
            gray_ref = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
            mads.append(float(np.mean(np.abs(gray_ref.astype(np.int16) - gray_fast))))
            for key, cls in CLASSES.items():
                a = np.isin(ref_labels, cls)
                b = np.isin(fast_labels, cls)
                inter, union = _iou(a, b)
                pooled[key][0] += inter
                pooled[key][1] += union
                if a.sum() >= MIN_PIXELS or b.sum() >= MIN_PIXELS:
                    ious[key].append(inter / max(union, 1))
            if png and len(panels) < 8 and (ref_labels == fc.CLASS_OBJECT).any():
                diff = np.clip(np.abs(gray_ref.astype(np.int16) - gray_fast) * 4, 0, 255)
                panels.append(np.concatenate([gray_ref, gray_fast, diff.astype(np.uint8)], axis=1))
        # The same poses' flat layers alone: every body parked out of view.
        for c in range(1, world.num_cars):
            world.reset_car(c, -1000.0 + 3 * c, -1000.0, 0.0)
        for k_box in range(len(world.box_ids)):
            world.move_box(k_box, -990.0 - 3 * k_box, -1000.0, 0.0)
        for _ in range(max(1, count // 4)):
            place_scene_camera_only(world, rng)
            t0 = time.process_time()
            for _ in range(REPEAT):
                fast_gray.render(world, 0)
            t_flat += (time.process_time() - t0) / REPEAT
            n_flat += 1
        world.close()
    if png and panels:
        sheet = np.concatenate(panels, axis=0)
        cv2.imwrite(png, cv2.resize(sheet, None, fx=2, fy=2, interpolation=cv2.INTER_NEAREST))
    out: dict[str, Any] = {
        "poses": n_frames,
        "tracks": names,
        "camera": f"{config.width}x{config.height}",
        "iou": {
            k: {
                "mean": float(np.mean(v)) if v else None,
                "min": float(np.min(v)) if v else None,
                "p05": float(np.percentile(v, 5)) if v else None,
                "poses_counted": len(v),
                "pooled": pooled[k][0] / max(pooled[k][1], 1),
            }
            for k, v in ious.items()
        },
        "gray_mad": {"mean": float(np.mean(mads)), "max": float(np.max(mads))},
        "poses_with_objects_in_view": n_objects,
        "cpu_ms_per_frame": {
            "tinyrenderer_rgb_with_segmentation": 1e3 * t_ref / n_frames,
            "fast_gray": 1e3 * t_fast / n_frames,
            "fast_gray_no_bodies_in_view": 1e3 * t_flat / max(n_flat, 1),
        },
        "machine_before_and_after": [machine_before, machine_reference()],
    }
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--poses", type=int, default=240)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--png", default=None, help="write a side-by-side sheet (ref | fast | diff)"
    )
    args = parser.parse_args()
    print(json.dumps(compare(args.poses, args.seed, args.png, CameraConfig()), indent=2))


if __name__ == "__main__":
    main()
