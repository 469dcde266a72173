"""RaceEnv: Gymnasium API, determinism, DeepRacer episode rules, reward interface."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import racing  # noqa: F401  (registers the envs)
from racing.drivers.pure_pursuit import pure_pursuit
from racing.envs import make_env
from racing.envs.race_env import RaceEnv
from racing.rewards.terms import RewardFunctionError
from racing.sim.track import get_track, load_track, project_track_names
from tests.paths import DEEPRACER_ROUTES as ROUTES

SMALL_CAMERA = {"width": 64, "height": 48}


@pytest.mark.parametrize(
    "kwargs",
    [
        {"observation": "camera"},
        {"observation": "state"},
        {"observation": "state", "action_space": "discrete"},
        {
            "observation": "camera_state",
            "camera": {"width": 84, "height": 84, "stereo": True},
            "frame_stack": 2,
        },
    ],
    ids=["camera", "state", "discrete", "camera_state-stereo-stack"],
)
def test_check_env_passes_with_warnings_as_errors(kwargs: dict) -> None:
    env = gym.make("racing/TimeTrial-v0", track="oval", render_mode="rgb_array", **kwargs).unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, skip_render_check=False)
    env.close()
    env.close()  # closing twice is safe


def test_gymnasium_make() -> None:
    env = gym.make("racing/TimeTrial-v0", track="oval", observation="state")
    obs, _ = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    env.close()


def _rollout(seed: int, steps: int) -> list:
    env = RaceEnv("reinvent2018", observation="camera_state", camera=SMALL_CAMERA, max_steps=steps)
    obs, info = env.reset(seed=seed)
    out = [(obs["camera"].copy(), obs["state"].copy(), info["params"]["x"])]
    rng = np.random.default_rng(1234)
    for _ in range(steps):
        action = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-0.8, -0.2)], dtype=np.float32)
        obs, reward, term, trunc, info = env.step(action)
        params = {k: v for k, v in info["params"].items() if k != "waypoints"}
        out.append(
            (
                obs["camera"].copy(),
                obs["state"].copy(),
                reward,
                term,
                trunc,
                params,
                info["reward_terms"],
            )
        )
        if term or trunc:
            obs, info = env.reset()
            out.append(("reset", obs["camera"].copy(), obs["state"].copy()))
    env.close()
    return out


def _equal(a: object, b: object) -> bool:
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and np.array_equal(a, b)
    if isinstance(a, tuple | list):
        return (
            isinstance(b, tuple | list)
            and len(a) == len(b)
            and all(_equal(x, y) for x, y in zip(a, b, strict=True))
        )
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_equal(a[k], b[k]) for k in a)
    return a == b


def test_same_seed_same_rollout_for_300_steps() -> None:
    a = _rollout(seed=7, steps=300)
    b = _rollout(seed=7, steps=300)
    assert len(a) == len(b) >= 301
    for step_a, step_b in zip(a, b, strict=True):
        assert _equal(step_a, step_b)


def test_different_seeds_give_different_starts() -> None:
    env = RaceEnv("oval", observation="state")
    starts = {tuple(np.round(env.reset(seed=s)[0][:2], 6)) for s in range(5)}
    assert len(starts) == 5
    env.close()


def test_step_limit_truncates_exactly() -> None:
    env = RaceEnv("oval", observation="state", max_steps=25, random_start=False)
    env.reset(seed=0)
    for k in range(1, 26):
        st = env.core.world.car_state(0)  # type: ignore[union-attr]
        _, _, term, trunc, _ = env.step(
            env.action_map.encode(*pure_pursuit(env.track, st.x, st.y, st.yaw, speed=1.0))
        )
        assert not term
        assert trunc == (k == 25)
    env.close()


def _drive_lap(track_name_or_path: str | Path, speed: float) -> dict:
    env = RaceEnv(
        track_name_or_path,
        observation="state",
        max_steps=3000,
        random_start=False,
        speed_range=(0.1, 4.0),
    )
    env.reset(seed=0)
    info: dict = {}
    for _ in range(3000):
        st = env.core.world.car_state(0)  # type: ignore[union-attr]
        action = pure_pursuit(env.track, st.x, st.y, st.yaw, speed=speed)
        _, _, term, trunc, info = env.step(env.action_map.encode(*action))
        assert info["params"]["all_wheels_on_track"], (
            f"left the track at {info['params']['progress']:.1f}%"
        )
        if term or trunc:
            break
    env.close()
    return info


@pytest.mark.parametrize("speed", [1.0, 2.0])
@pytest.mark.parametrize("track", [*project_track_names(), "reInvent2019_track"])
def test_pure_pursuit_drives_a_full_lap(track: str, speed: float) -> None:
    path: str | Path = ROUTES / f"{track}.npy" if track == "reInvent2019_track" else track
    info = _drive_lap(path, speed)
    assert info["episode_status"] == "lap_complete"
    assert info["completion_pct"] == pytest.approx(100.0)
    assert info["offtrack_count"] == 0
    length = get_track(path).length
    assert info["lap_time"] == pytest.approx(length / speed, rel=0.08)


def test_open_straight_track_finishes_at_its_end() -> None:
    info = _drive_lap(ROUTES / "Straight_track.npy", 1.0)
    assert info["episode_status"] == "lap_complete"


def test_car_steered_into_border_goes_off_track() -> None:
    env = RaceEnv("oval", observation="state", random_start=False)
    env.reset(seed=0)
    info: dict = {}
    term = False
    for _ in range(200):
        _, _, term, trunc, info = env.step(env.action_map.encode(30.0, 1.0))
        if term or trunc:
            break
    assert term
    assert info["params"]["is_offtrack"] is True
    assert info["episode_status"] == "offtrack"
    assert info["offtrack_count"] == 1
    env.close()


def test_progress_wraps_at_start_line_without_reward_jump() -> None:
    env = RaceEnv("oval", observation="state", max_steps=200, reward={"progress": 1.0})
    track = env.track
    x, y, yaw = track.pose_at(np.array([track.length - 1.0]))
    env.reset(seed=0, options={"poses": [float(x[0]), float(y[0]), float(yaw[0])]})
    rewards, dists = [], []
    for _ in range(40):
        st = env.core.world.car_state(0)  # type: ignore[union-attr]
        _, r, term, _, info = env.step(
            env.action_map.encode(*pure_pursuit(track, st.x, st.y, st.yaw, speed=1.0))
        )
        rewards.append(r)
        dists.append(info["params"]["projection_distance"])
        assert not term
    # The car crossed waypoint 0 (absolute distance wrapped from ~L to ~0) ...
    assert max(dists) > track.length - 0.5 and min(dists) < 1.0
    # ... while its per-step progress reward stayed smooth: 1 m/s for 1/15 s on an L m lap.
    expected = 100.0 * (1.0 / 15.0) / track.length
    assert max(abs(r - expected) for r in rewards[10:]) < 0.25 * expected
    env.close()


def test_reward_file_from_deepracer_works_unchanged(tmp_path: Path) -> None:
    src = tmp_path / "reward.py"
    src.write_text(
        "def reward_function(params):\n"
        "    track_width = params['track_width']\n"
        "    distance_from_center = params['distance_from_center']\n"
        "    marker_1 = 0.1 * track_width\n"
        "    if distance_from_center <= marker_1:\n"
        "        reward = 1.0\n"
        "    else:\n"
        "        reward = 1e-3\n"
        "    return float(reward)\n"
    )
    env = RaceEnv("oval", observation="state", reward=str(src), random_start=False)
    env.reset(seed=0)
    _, reward, _, _, info = env.step(env.action_map.encode(0.0, 1.0))
    assert reward == 1.0
    assert info["reward_terms"]["function"] == 1.0
    env.close()


def test_params_have_every_deepracer_key() -> None:
    from racing.rewards.params import PARAM_KEYS

    env = RaceEnv("oval", observation="state")
    _, info = env.reset(seed=0)
    assert set(PARAM_KEYS) <= set(info["params"])
    p = info["params"]
    assert -180 < p["heading"] <= 180
    assert p["track_length"] == pytest.approx(env.track.length)
    assert len(p["closest_waypoints"]) == 2
    env.close()


def test_reward_function_that_raises_gets_clear_error() -> None:
    def bad(params: dict) -> float:
        return 1.0 / 0.0

    env = RaceEnv("oval", observation="state", reward=bad)
    env.reset(seed=0)  # DeepRacer first judges the first action, at steps = 1
    with pytest.raises(RewardFunctionError, match="failed at step 1: ZeroDivisionError"):
        env.step(env.action_map.encode(0.0, 1.0))
    env.close()


def test_reward_function_returning_nan_gets_clear_error() -> None:
    env = RaceEnv("oval", observation="state", reward=lambda params: math.nan)
    env.reset(seed=0)
    with pytest.raises(RewardFunctionError, match="nan"):
        env.step(env.action_map.encode(0.0, 1.0))
    env.close()


def test_bad_reward_file_and_name(tmp_path: Path) -> None:
    with pytest.raises(RewardFunctionError, match="not found"):
        RaceEnv("oval", reward=str(tmp_path / "missing.py"))
    (tmp_path / "noreward.py").write_text("x = 1\n")
    with pytest.raises(RewardFunctionError, match="defines no reward_function"):
        RaceEnv("oval", reward=str(tmp_path / "noreward.py"))
    with pytest.raises(ValueError, match="unknown reward term"):
        RaceEnv("oval", reward={"progres": 1.0})


def test_real_track_file_loads_into_env() -> None:
    track = load_track(ROUTES / "Bowtie_track.npy")
    env = RaceEnv(track, observation="camera", camera=SMALL_CAMERA)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (48, 64, 1)
    # A camera on the road sees dark road, bright border paint and the (brighter) ground.
    assert obs.min() < 90 and obs.max() > 150
    env.close()


def test_steer_change_measures_the_zig_zag_and_weights_into_the_reward() -> None:
    # Actions are (steering, speed) in [-1, 1]; -1..1 steering spans -30..30 degrees.
    weights = {"progress": 1.0, "steer_change": -2.0}
    env = RaceEnv(track="oval", observation="state", reward=weights, steering_range=(-30, 30))
    env.reset(seed=0)
    changes, rewards = [], []
    for steer in (0.0, 0.0, 1.0, -1.0, -1.0, 0.5):  # from a standing 0 degrees
        _, r, *_, info = env.step(np.array([steer, 0.0], dtype=np.float32))
        changes.append(info["reward_terms"]["steer_change"])
        rewards.append((r, info["reward_terms"]))
    # |30 - 0| / 60, |-30 - 30| / 60 = 1 (the full swing), then none, then 45 / 60.
    np.testing.assert_allclose(changes, [0.0, 0.0, 0.5, 1.0, 0.0, 0.75], atol=1e-9)
    for r, terms in rewards:  # the reward is exactly the weighting of the terms
        assert r == pytest.approx(terms["progress"] - 2.0 * terms["steer_change"], abs=1e-12)
    env.close()


def test_both_envs_take_the_reset_option_poses_and_the_old_name_pose() -> None:
    env = RaceEnv("oval", observation="state")
    track = env.track
    x, y, yaw = (float(v[0]) for v in track.pose_at(np.array([3.0])))
    for key in ("poses", "pose"):
        env.reset(seed=0, options={key: [x, y, yaw]})
        st = env.core.world.car_state(0)  # type: ignore[union-attr]
        assert (st.x, st.y, st.yaw) == pytest.approx((x, y, yaw), abs=1e-6), key
    env.close()
    multi = make_env("multicar", track="oval", num_cars=2, observation="state")
    rows = [[x, y, yaw], [float(v[0]) for v in track.pose_at(np.array([6.0]))]]
    multi.reset(seed=0, options={"poses": rows})
    got = [multi.core.world.car_state(i) for i in range(2)]  # type: ignore[attr-defined]
    assert np.allclose([[s.x, s.y, s.yaw] for s in got], rows, atol=1e-6)
    multi.close()
