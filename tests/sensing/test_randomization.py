"""Image randomisation: seeded (same seed, same frames), off by default, bad values one line."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from racing import make_env
from racing.errors import RacingError
from racing.sensing.randomization import ImageRandomization, ImageRandomizer

SMALL = {"width": 32, "height": 24}
FULL = {"brightness": 0.2, "contrast": 0.2, "noise": 4.0, "yaw_deg": 3.0, "pitch_deg": 2.0,
        "roll_deg": 2.0}  # fmt: skip


def frames(seed: int, randomization: Any, stage: str = "object_avoidance") -> np.ndarray:
    kwargs: dict[str, Any] = {"obstacles": 2} if stage == "object_avoidance" else {"num_cars": 2}
    env = make_env(stage, track="oval", observation="camera", camera=SMALL, frame_stack=2,
                   image_randomization=randomization, **kwargs)  # fmt: skip
    out = []
    for episode in range(2):
        obs, _ = env.reset(seed=seed + episode)
        out.append(obs if stage == "object_avoidance" else obs["car_0"])
        for _ in range(5):
            if stage == "object_avoidance":
                obs, *_ = env.step(np.zeros(2, np.float32))
                out.append(obs)
            else:
                obs, *_ = env.step({a: np.zeros(2, np.float32) for a in env.agents})
                out.append(obs["car_1"])
    env.close()
    return np.stack(out)


def test_same_seed_same_frames_and_off_by_default() -> None:
    clean = frames(0, None)
    assert np.array_equal(frames(0, {}), clean)  # all amplitudes 0: off, bit-identical
    a, b = frames(0, FULL), frames(0, FULL)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, clean)
    assert 3.0 < np.abs(a.astype(int) - clean).mean() < 60.0
    assert not np.array_equal(frames(1, FULL)[6:], a[6:])  # another seed: other perturbations


def test_multicar_frames_are_seeded_too() -> None:
    assert np.array_equal(frames(3, FULL, "multicar"), frames(3, FULL, "multicar"))


def test_each_perturbation() -> None:
    rng = np.random.default_rng(0)
    frame = np.tile(np.arange(32, dtype=np.uint8)[None, :, None] * 8, (24, 1, 1))
    only_yaw = ImageRandomizer(ImageRandomization(yaw_deg=5.0), fov_h=1.13)
    only_yaw.new_episode(rng)
    moved = only_yaw.apply(frame, rng)
    # A pure yaw moves the picture sideways: each row stays one monotone ramp.
    assert moved.shape == frame.shape and not np.array_equal(moved, frame)
    assert np.all(np.diff(moved[:, :, 0].astype(int), axis=1) >= 0)
    bright = ImageRandomizer(ImageRandomization(brightness=0.3), fov_h=1.13)
    bright.new_episode(rng)
    shift = bright.apply(frame, rng).astype(int) - frame
    inside = (frame > 80) & (frame < 170)
    assert np.all(shift[inside] == shift[inside][0]) and shift[inside][0] != 0
    with pytest.raises(RacingError, match=r"image_randomization\.noise must be >= 0"):
        ImageRandomization(noise=-1.0)
    with pytest.raises(RacingError, match="unknown image_randomization option"):
        make_env("time_trial", track="oval", image_randomization={"blur": 1.0})
