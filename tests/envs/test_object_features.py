"""Box features appended to the state vector (stage 1 from the state vector)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from racing import make_env
from racing.envs.object_features import ObjectFeatures
from racing.sensing.features import CAR_FEATURE_DIM


def oval_with_boxes(*positions: tuple[float, str]) -> Any:
    """The state-vector oval race from its start line, boxes at ``(lap %, lane)``."""
    return make_env(
        "object_avoidance",
        track="oval",
        observation="state",
        random_start=False,
        obstacles={"placement": "explicit", "positions": [list(p) for p in positions]},
    )


def test_the_nearest_boxes_ahead_are_reported_along_the_track_and_across_it() -> None:
    base = oval_with_boxes((10.0, "inner"), (20.0, "outer"), (70.0, "inner"))
    env = ObjectFeatures(base, k=2, horizon=4.0)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (CAR_FEATURE_DIM + 6,) and env.observation_space.contains(obs)
    track = base.track
    feats = obs[CAR_FEATURE_DIM:].reshape(2, 3)
    here = float(track.project(np.array(track.center[0])).projection_distance)
    # Box 1 at 10 % of the lap, box 2 at 20 %: both within 4 m of the start on the 18 m oval.
    for slot, pct in enumerate((10.0, 20.0)):
        ahead = pct / 100.0 * track.length - here
        assert feats[slot, 0] == pytest.approx(ahead / 4.0, abs=0.03)
        assert feats[slot, 2] == 1.0
    inner_sign = 1.0 if track.inner_is_left else -1.0
    assert np.sign(feats[0, 1]) == inner_sign and np.sign(feats[1, 1]) == -inner_sign
    assert 0.3 < abs(feats[0, 1]) < 0.7  # a lane is half way to the border
    env.close()


def test_no_box_within_the_horizon_gives_empty_slots() -> None:
    base = oval_with_boxes((60.0, "inner"))
    env = ObjectFeatures(base, k=2, horizon=2.0)
    obs, _ = env.reset(seed=0)
    assert obs[CAR_FEATURE_DIM:].tolist() == [1.0, 0.0, 0.0, 1.0, 0.0, 0.0]
    env.close()


def test_object_features_need_a_state_vector() -> None:
    with pytest.raises(ValueError, match="state"):
        ObjectFeatures(
            make_env("object_avoidance", track="oval", camera={"width": 16, "height": 12}), 2
        )


def test_the_camera_view_drops_the_boxes_beside_the_car() -> None:
    """view="camera" lists the boxes of view="track" that the camera shows: the same
    ones ahead, none of those beside the car as it passes them."""
    from racing.drivers.pure_pursuit import pure_pursuit

    def race() -> Any:
        return oval_with_boxes((12.0, "inner"), (40.0, "outer"))

    track_env = ObjectFeatures(race(), k=2, horizon=4.0, view="track")
    camera_env = ObjectFeatures(race(), k=2, horizon=4.0, view="camera")
    track_env.reset(seed=0)
    camera_env.reset(seed=0)
    core = track_env.unwrapped.core
    dropped = kept = 0
    for _ in range(60):
        st = core.world.car_state(0)
        lane = core.track.lane_lateral("outer", 0.0)
        deg, _ = pure_pursuit(core.track, st.x, st.y, st.yaw, speed=1.0, lateral=lane)
        action = np.array([deg / 30.0, -0.6], dtype=np.float32)
        a, *_ = track_env.step(action)
        b, *_ = camera_env.step(action)
        fa = a[CAR_FEATURE_DIM:].reshape(2, 3)
        fb = b[CAR_FEATURE_DIM:].reshape(2, 3)
        listed_a = {round(float(r[0]), 4) for r in fa if r[2] == 1.0}
        listed_b = {round(float(r[0]), 4) for r in fb if r[2] == 1.0}
        assert listed_b <= listed_a  # same boxes, same features: only fewer of them
        dropped += len(listed_a - listed_b)
        kept += len(listed_b)
    assert kept > 5 and dropped > 0


def test_an_unknown_view_is_refused() -> None:
    base = make_env("object_avoidance", track="oval", observation="state")
    with pytest.raises(ValueError, match="object_features_view"):
        ObjectFeatures(base, 2, view="lidar")


def test_a_non_positive_horizon_is_refused() -> None:
    base = make_env("object_avoidance", track="oval", observation="state")
    with pytest.raises(ValueError, match="object_features_horizon must be > 0"):
        ObjectFeatures(base, 2, horizon=0.0)


def test_a_longer_horizon_lists_a_box_the_default_one_does_not() -> None:
    # A box at 30 % of the 18 m oval: about 5 m ahead of the start line.
    near, far = (
        ObjectFeatures(oval_with_boxes((30.0, "inner")), k=1, horizon=h) for h in (4.0, 8.0)
    )
    a, _ = near.reset(seed=0)
    b, _ = far.reset(seed=0)
    assert a[CAR_FEATURE_DIM:].tolist() == [1.0, 0.0, 0.0]
    assert b[CAR_FEATURE_DIM + 2] == 1.0 and 0.5 < b[CAR_FEATURE_DIM] < 0.8
    near.close()
    far.close()


def test_the_horizon_of_a_config_reaches_its_envs_box_features() -> None:
    from racing.experiment.config.presets import PresetError, load_preset
    from racing.experiment.runs.env_factory import make_eval_env

    for sets, metres in (([], 4.0), (["env.object_features_horizon=8.0"], 8.0)):
        env = make_eval_env(load_preset("stage1_camera_teacher", ["env.track=oval", *sets]))
        assert isinstance(env, ObjectFeatures) and env.horizon == metres
        env.close()
    with pytest.raises(PresetError, match="object_features_horizon") as info:
        load_preset("stage1_camera_teacher", ["env.object_features_horizon=0"])
    assert len(str(info.value).splitlines()) == 1
