"""``state_view = "camera"``: a state vector with only what the on-car camera shows."""

from __future__ import annotations

import numpy as np
import pytest

from racing import make_env
from racing.errors import RacingError
from racing.sensing.features import CAMERA_VIEW_MASK, CAMERA_VISIBLE_FEATURES, CAR_FEATURE_NAMES

HIDDEN = {"x", "y", "cos_yaw", "sin_yaw", "vx", "vy", "steering", "progress_cos", "progress_sin"}


def test_the_camera_view_zeroes_exactly_the_map_pose_and_the_steering() -> None:
    assert set(CAR_FEATURE_NAMES) - set(CAMERA_VISIBLE_FEATURES) == HIDDEN
    assert CAMERA_VIEW_MASK.sum() == len(CAR_FEATURE_NAMES) - len(HIDDEN)
    full = make_env("object_avoidance", track="oval", observation="state")
    cam = make_env("object_avoidance", track="oval", observation="state", state_view="camera")
    a, _ = full.reset(seed=3)
    b, _ = cam.reset(seed=3)
    hidden = np.array([n in HIDDEN for n in CAR_FEATURE_NAMES])
    for _ in range(20):  # the same race: the view changes what is read, not what happens
        assert cam.observation_space.contains(b)
        np.testing.assert_array_equal(b[hidden], 0.0)
        np.testing.assert_array_equal(b[~hidden], a[~hidden])
        a, *_ = full.step(np.array([0.3, 0.5], dtype=np.float32))
        b, *_ = cam.step(np.array([0.3, 0.5], dtype=np.float32))
    assert np.any(a[hidden] != 0.0)  # the full view does show them
    full.close()
    cam.close()


def test_the_camera_view_is_the_same_wherever_the_car_is_on_the_map() -> None:
    # The oval's two straights mirror each other: the same place on each, facing
    # along the track, looks the same to a camera, though x, y, yaw and progress differ.
    env = make_env("time_trial", track="oval", observation="state", state_view="camera")
    track = env.unwrapped.track
    views = []
    for s in (0.25 * track.length, 0.75 * track.length):
        x, y, yaw = track.pose_point(s)
        obs, _ = env.reset(seed=0, options={"poses": [x, y, yaw]})
        views.append(obs)
    np.testing.assert_allclose(views[0], views[1], atol=1e-4)
    env.close()


def test_multicar_envs_take_the_view_and_report_the_car_in_view() -> None:
    env = make_env(
        "multicar", track="oval", num_cars=2, observation="state", opponent_features=1,
        state_view="camera",
    )  # fmt: skip
    obs, _ = env.reset(seed=0)
    own = obs["car_0"][: len(CAR_FEATURE_NAMES)]
    np.testing.assert_array_equal(own * CAMERA_VIEW_MASK, own)
    # car_1 starts behind car_0 and sees it: the car ahead is still reported.
    assert obs["car_1"][len(CAR_FEATURE_NAMES) + 3] == 1.0
    env.close()


def test_an_unknown_view_is_one_line() -> None:
    with pytest.raises(RacingError, match="state_view must be one of"):
        make_env("time_trial", track="oval", observation="state", state_view="cam")
