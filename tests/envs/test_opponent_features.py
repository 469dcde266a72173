"""Other cars appended to the state observation (stage 2 and 3 from the state vector)."""

from __future__ import annotations

import numpy as np
import pytest

from racing import make_env
from racing.envs.opponent_features import AHEAD, PER_CAR
from racing.envs.stages import make_parallel_env
from racing.errors import RacingError
from racing.sensing.features import CAR_FEATURE_DIM

BOTS = [{"speed": 1.0, "lane_changes": False}, {"speed": 1.0, "lane_changes": False}]


def test_the_bots_ahead_on_the_grid_are_reported_nearest_first() -> None:
    env = make_parallel_env(
        "fixed_opponent", track="oval", observation="state", random_start=False, bots=BOTS,
        grid_spacing=1.2, start_slots=[2, 0, 1], opponent_features=2,
    )  # fmt: skip
    obs = env.reset(seed=0)[0]["car_0"]
    assert obs.shape == (CAR_FEATURE_DIM + 2 * PER_CAR,)
    assert env.observation_space("car_0").contains(obs)
    feats = obs[CAR_FEATURE_DIM:].reshape(2, PER_CAR)
    # Slot 1 of the grid is 1.2 m ahead of the learner (slot 2), slot 0 2.4 m.
    np.testing.assert_allclose(feats[:, 0], [1.2 / AHEAD, 2.4 / AHEAD], atol=0.03)
    np.testing.assert_array_equal(feats[:, 3], [1.0, 1.0])
    assert np.all(np.abs(feats[:, 1]) < 1.0)  # both on the road, in opposite lanes
    assert np.sign(feats[0, 1]) != np.sign(feats[1, 1])
    np.testing.assert_allclose(feats[:, 2], 0.0, atol=1e-6)  # all standing still
    own = make_parallel_env(
        "fixed_opponent", track="oval", observation="state", random_start=False, bots=BOTS,
        grid_spacing=1.2, start_slots=[2, 0, 1],
    )  # fmt: skip
    plain = own.reset(seed=0)[0]["car_0"]
    np.testing.assert_array_equal(plain, obs[:CAR_FEATURE_DIM])  # the car's own part is unchanged
    env.close()
    own.close()


def test_a_car_behind_is_seen_and_empty_slots_read_as_no_car() -> None:
    env = make_env(
        "multicar", track="oval", num_cars=2, observation="camera_state", grid_spacing=0.8,
        opponent_features=2,
    )  # fmt: skip
    obs, _ = env.reset(seed=0)
    front = obs["car_0"]["state"][CAR_FEATURE_DIM:].reshape(2, PER_CAR)
    back = obs["car_1"]["state"][CAR_FEATURE_DIM:].reshape(2, PER_CAR)
    assert front[0, 0] == pytest.approx(-0.8 / AHEAD, abs=0.03) and front[0, 3] == 1.0
    assert back[0, 0] == pytest.approx(0.8 / AHEAD, abs=0.03) and back[0, 3] == 1.0
    np.testing.assert_array_equal(front[1], [1.0, 0.0, 0.0, 0.0])  # only one other car
    assert env.observation_space("car_0")["state"].shape == (CAR_FEATURE_DIM + 2 * PER_CAR,)
    env.close()


def test_a_negative_count_is_one_line() -> None:
    with pytest.raises(RacingError, match="opponent_features"):
        make_env("time_trial", track="oval", observation="state", opponent_features=-1)
    # The Gymnasium env (stages 0-2 with PPO) takes the option too.
    env = make_env(
        "fixed_opponent", track="oval", observation="state", bots=BOTS, opponent_features=1
    )
    assert env.observation_space.shape == (CAR_FEATURE_DIM + PER_CAR,)
    assert env.observation_space.contains(env.reset(seed=0)[0])
    env.close()


def test_the_camera_view_lists_the_car_ahead_and_not_the_one_behind() -> None:
    # Two cars 0.8 m apart on the grid: car 1 sees car 0 ahead through its camera,
    # car 0 cannot see car 1 behind it, so its camera-view teacher is not told of it.
    def race(view: str) -> tuple[np.ndarray, np.ndarray]:
        env = make_env(
            "multicar", track="oval", num_cars=2, observation="state", grid_spacing=0.8,
            opponent_features=2, state_view=view, random_start=False,
        )  # fmt: skip
        obs, _ = env.reset(seed=0)
        env.close()
        return tuple(obs[a][CAR_FEATURE_DIM:].reshape(2, PER_CAR) for a in ("car_0", "car_1"))

    front, back = race("full")
    assert front[0, 3] == 1.0 and back[0, 3] == 1.0
    front_cam, back_cam = race("camera")
    np.testing.assert_array_equal(back_cam, back)  # the car ahead is in view: as before
    np.testing.assert_array_equal(front_cam, [[1.0, 0.0, 0.0, 0.0]] * 2)  # behind: no car
