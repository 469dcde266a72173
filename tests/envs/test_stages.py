"""The three DeepRacer stages: boxes, bots, multi-car PettingZoo env, rewards and terms."""

from __future__ import annotations

import math
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test

import racing  # noqa: F401  (registers the envs)
from racing import make_env
from racing.drivers.bots import LaneBot, LaneBotConfig
from racing.drivers.pure_pursuit import pure_pursuit
from racing.envs.multicar_env import MultiCarRaceEnv
from racing.envs.race_env import RaceEnv
from racing.race.core import CoreConfig, RaceCore
from racing.rewards.params import RACE_KEYS
from racing.rewards.terms import BUILTIN_FUNCTIONS, RewardConfig, bubble_reward, safe_angle_reward
from racing.sim.obstacles import ObstacleConfig
from racing.sim.track import get_track, load_track, project_track_names
from tests.paths import CLOSED_REAL_TRACKS as CLOSED_REAL
from tests.paths import DEEPRACER_ROUTES as ROUTES


# ---------------------------------------------------------------------- API checks
@pytest.mark.parametrize("num_cars", [2, 4])
def test_parallel_api_test_passes(num_cars: int) -> None:
    env = MultiCarRaceEnv("oval", num_cars=num_cars, observation="state", max_steps=100)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        parallel_api_test(env, num_cycles=150)
    env.close()


def test_parallel_api_test_passes_with_cameras_and_bots() -> None:
    env = MultiCarRaceEnv(
        "oval",
        num_cars=2,
        observation="camera",
        camera={"width": 48, "height": 32},
        bots=[{"speed": 1.0}],
        max_steps=60,
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        parallel_api_test(env, num_cycles=60)
    env.close()


@pytest.mark.parametrize("env_id", ["racing/ObjectAvoidance-v0", "racing/FixedOpponent-v1"])
def test_check_env_stage1_and_stage2(env_id: str) -> None:
    env = gym.make(env_id, track="oval", observation="state").unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env)
    env.close()


def test_make_env_builds_each_stage_and_rejects_bad_ones() -> None:
    assert isinstance(make_env("time_trial", track="oval", observation="state"), RaceEnv)
    s1 = make_env(1, track="oval", observation="state")
    assert isinstance(s1, RaceEnv) and len(s1.core.world.box_ids) == 3  # type: ignore[union-attr]
    s2 = make_env("fixed_opponent", track="oval", observation="state")
    assert isinstance(s2, RaceEnv) and s2.core.config.num_cars == 2  # type: ignore[union-attr]
    assert isinstance(
        make_env("multicar", track="oval", observation="state", num_cars=3), MultiCarRaceEnv
    )
    with pytest.raises(ValueError, match="unknown stage"):
        make_env("drifting")
    with pytest.raises(ValueError, match="unknown obstacle option"):
        make_env(1, track="oval", obstacles={"cout": 3})
    with pytest.raises(ValueError, match="unknown bot option"):
        make_env(2, track="oval", bots=[{"sped": 1.0}])


# ---------------------------------------------------------------------- determinism
def _multi_rollout(seed: int) -> list[Any]:
    env = MultiCarRaceEnv(
        "reinvent2018",
        num_cars=3,
        observation="camera_state",
        camera={"width": 32, "height": 24},
        bots=[{"speed": 1.2, "change_interval": [1.0, 2.0]}],
        obstacles={"count": 2, "placement": "random"},
        random_start=True,
        max_steps=300,
    )
    obs, infos = env.reset(seed=seed)
    out: list[Any] = [obs, env.state()]
    rng = np.random.default_rng(99)
    for _ in range(300):
        if not env.agents:
            obs, infos = env.reset()
            out.append(("reset", obs))
        actions = {
            a: rng.uniform(-1, 1, size=2).astype(np.float32) * [0.3, 0.5] for a in env.agents
        }
        obs, rew, term, trunc, infos = env.step(actions)
        slim = {a: {k: v for k, v in i.items() if k != "params"} for a, i in infos.items()}
        params = {
            a: {k: v for k, v in i["params"].items() if k != "waypoints"} for a, i in infos.items()
        }
        out.append((obs, rew, term, trunc, slim, params, env.state()))
    env.close()
    return out


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.dtype == b.dtype and np.array_equal(a, b)
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list | tuple):
        return (
            isinstance(b, list | tuple)
            and len(a) == len(b)
            and all(_same(x, y) for x, y in zip(a, b, strict=True))
        )
    return bool(a == b)


def test_multicar_same_seed_same_outputs_for_300_steps() -> None:
    a, b = _multi_rollout(5), _multi_rollout(5)
    assert len(a) == len(b)
    assert all(_same(x, y) for x, y in zip(a, b, strict=True))
    c = _multi_rollout(6)
    assert not _same(a[1], c[1])  # another seed starts differently


def test_multicar_step_limit_truncates_exactly() -> None:
    env = MultiCarRaceEnv("oval", num_cars=2, observation="state", max_steps=20)
    env.reset(seed=0)
    for k in range(1, 21):
        actions = {}
        for a in env.agents:
            st = env.core.world.car_state(env.possible_agents.index(a))  # type: ignore[union-attr]
            actions[a] = env.action_map.encode(
                *pure_pursuit(env.track, st.x, st.y, st.yaw, speed=1.0)
            )
        _, _, term, trunc, _ = env.step(actions)
        assert not any(term.values())
        assert all(v == (k == 20) for v in trunc.values())
    assert env.agents == []
    env.close()


def test_state_is_the_god_camera() -> None:
    env = MultiCarRaceEnv(
        "oval", num_cars=2, observation="camera", camera={"width": 32, "height": 24}
    )
    env.reset(seed=0)
    s = env.state()
    assert env.state_space.contains(s)
    assert np.array_equal(s[: len(env.core.features(0))], env.core.features(0))  # type: ignore[union-attr]
    env.close()


# ---------------------------------------------------------------------- collisions
def inner_lane_action(env: RaceEnv, speed: float) -> Any:
    """Car 0's action that pursues the inner lane at ``speed``."""
    track = env.track
    st = env.core.world.car_state(0)  # type: ignore[union-attr]
    steer_speed = pure_pursuit(
        track, st.x, st.y, st.yaw, speed=speed,
        lateral=lambda d: float(track.lane_lateral("inner", d)),
    )  # fmt: skip
    return env.action_map.encode(*steer_speed)


def test_car_driven_into_box_crashes_and_terminates() -> None:
    env = RaceEnv(
        "oval",
        observation="state",
        random_start=False,
        obstacles={"placement": "explicit", "positions": [(8.0, "inner")]},
    )
    env.reset(seed=0)
    info: dict[str, Any] = {}
    for _ in range(300):
        _, _, term, _, info = env.step(inner_lane_action(env, speed=1.5))
        if term:
            break
    assert info["params"]["is_crashed"] is True
    assert info["episode_status"] == "crashed"
    assert info["crash_count"] == 1
    env.close()


def test_car_passing_box_in_other_lane_does_not_crash() -> None:
    env = RaceEnv(
        "oval",
        observation="state",
        random_start=False,
        obstacles={"placement": "explicit", "positions": [(8.0, "outer"), (40.0, "outer")]},
        max_steps=230,
    )
    env.reset(seed=0)
    saw_in_camera = False
    trunc = False
    for _ in range(230):
        _, _, term, trunc, info = env.step(inner_lane_action(env, speed=1.0))
        saw_in_camera |= info["params"]["object_in_camera"]
        assert not info["params"]["is_crashed"]
        assert not term
    assert trunc and saw_in_camera
    assert info["params"]["progress"] > 50.0
    env.close()


def test_two_cars_driven_into_each_other_both_crash() -> None:
    env = MultiCarRaceEnv("oval", num_cars=2, observation="state")
    track = env.track
    x, y, yaw = track.pose_at(np.array([2.0, 3.5]))
    # Car 1 faces back toward car 0: a head-on collision.
    poses = [[x[0], y[0], yaw[0]], [x[1], y[1], yaw[1] + math.pi]]
    env.reset(seed=0, options={"poses": poses})
    term: dict[str, bool] = {}
    infos: dict[str, Any] = {}
    for _ in range(60):
        actions = {}
        for a in env.agents:
            i = env.possible_agents.index(a)
            st = env.core.world.car_state(i)  # type: ignore[union-attr]
            other = env.core.world.car_state(1 - i)  # type: ignore[union-attr]
            bearing = math.degrees(math.atan2(other.y - st.y, other.x - st.x) - st.yaw)
            bearing = (bearing + 180) % 360 - 180
            actions[a] = env.action_map.encode(float(np.clip(bearing, -30, 30)), 1.0)
        _, _, term, _, infos = env.step(actions)
        if any(term.values()):
            break
    assert term == {"car_0": True, "car_1": True}
    assert infos["car_0"]["params"]["is_crashed"] and infos["car_1"]["params"]["is_crashed"]
    # Cars out of the race read as zeros in the god-camera state, not as parked far away.
    assert not env.state().any()
    env.close()


# ---------------------------------------------------------------------- bots
@pytest.mark.parametrize("track_name", [*project_track_names(), *CLOSED_REAL])
def test_lane_bot_drives_three_laps_past_a_box_in_the_other_lane(track_name: str) -> None:
    track = (
        get_track(track_name)
        if track_name in project_track_names()
        else load_track(ROUTES / f"{track_name}.npy")
    )
    # A 0.4 m-wide box centred in one lane of a 0.61 m road leaves no room for a 0.2 m car
    # in the other lane, so on the narrow real tracks the box is 0.25 m wide.
    proj = track.project(track.center)
    narrow = float(np.min(proj.half_width_left + proj.half_width_right)) < 0.7
    size = (0.5, 0.25) if narrow else (0.5, 0.4)
    cfg = CoreConfig(
        num_cars=1,
        laps=3,
        max_steps=5000,
        random_start=False,
        obstacles=ObstacleConfig(placement="explicit", positions=((50.0, "outer"),), size=size),
    )
    bot = LaneBot(LaneBotConfig(speed=1.5, lane="inner", lane_changes=False, lookahead=0.4))
    core = RaceCore(track, cfg, [RewardConfig()], bots={0: bot})
    x, y, yaw = track.pose_at(np.array([0.5]), track.lane_lateral("inner", np.array([0.5])))
    core.reset(np.random.default_rng(0), poses=np.array([[x[0], y[0], yaw[0]]]))
    for _ in range(5000):
        core.step({})
        p = core.params[0]
        assert p["all_wheels_on_track"], f"bot left the track at {p['progress']:.1f}%"
        assert not p["is_crashed"]
        if core.trackers[0].race_finished:
            break
    assert core.trackers[0].race_finished
    assert core.trackers[0].travelled >= 3 * track.length
    core.close()


def test_lane_bot_changes_lanes_on_a_seeded_schedule() -> None:
    def lanes(seed: int) -> list[str]:
        env = RaceEnv(
            "reinvent2018",
            observation="state",
            bots=[{"speed": 1.0, "change_interval": [1.0, 3.0]}],
            random_start=False,
        )
        env.reset(seed=seed)
        bot = env.core.bots[1]  # type: ignore[union-attr]
        seen = []
        for _ in range(150):
            env.step(env.action_map.encode(0.0, 0.5))
            seen.append(bot.lane)  # type: ignore[union-attr]
        env.close()
        return seen

    a, b = lanes(1), lanes(1)
    assert a == b
    assert len(set(a)) == 2  # it changed lanes within 10 s
    assert lanes(2) != a


def test_frozen_policy_opponent_drives() -> None:
    def policy(obs: np.ndarray) -> np.ndarray:
        # Steer toward the centre line 1 m ahead: features "ahead_1m_fwd/left".
        from racing.sensing.features import CAR_FEATURE_NAMES

        fwd = obs[CAR_FEATURE_NAMES.index("ahead_1m_fwd")]
        left = obs[CAR_FEATURE_NAMES.index("ahead_1m_left")]
        steer = np.clip(math.degrees(math.atan2(left, fwd)) * 1.5, -30, 30)
        return np.array([steer / 30.0, -0.6], dtype=np.float32)

    env = make_env("fixed_opponent", track="oval", observation="state", bots=[{"policy": policy}])
    env.reset(seed=0)
    for _ in range(150):
        env.step(env.action_map.encode(0.0, 0.1))
    core = env.core
    assert core is not None and core.trackers[1].active
    assert core.trackers[1].progress > 20.0
    env.close()


# ---------------------------------------------------------------------- rewards
def _stage1_trajectory(avoid: bool) -> tuple[list[dict[str, Any]], str]:
    env = RaceEnv(
        "reinvent2018",
        observation="state",
        random_start=False,
        obstacles={"count": 6, "placement": "alternate"},
        max_steps=1500,
    )
    env.reset(seed=3)
    core = env.core
    assert core is not None
    track = env.track
    params_seen: list[dict[str, Any]] = []

    def lateral(d: float) -> float:
        if not avoid:
            return 0.0
        # Take the lane away from the nearest box ahead within 2.5 m (else the inner lane).
        p = params_seen[-1] if params_seen else core.params[0]
        best = None
        for k, od in enumerate(p["objects_distance"]):
            gap = (od - p["projection_distance"]) % track.length
            if gap < 2.5 and (best is None or gap < best[0]):
                best = (gap, k)
        lane = "inner"
        if best is not None:
            ox, oy = p["objects_location"][best[1]]
            box_lane_left = float(track.project(np.array([ox, oy])).lateral) > 0
            inner_left = float(track.lane_lateral("inner", d)) > 0
            lane = "outer" if box_lane_left == inner_left else "inner"
        return float(track.lane_lateral(lane, d))  # type: ignore[arg-type]

    status = "in_progress"
    for _ in range(1500):
        st = core.world.car_state(0)
        action = pure_pursuit(track, st.x, st.y, st.yaw, speed=1.2, lateral=lateral, lookahead=0.45)
        _, _, term, trunc, info = env.step(env.action_map.encode(*action))
        params_seen.append(info["params"])
        status = info["episode_status"]
        if term or trunc:
            break
    env.close()
    return params_seen, status


def test_lane_changing_car_finishes_stage1_and_rewards_rank_it_higher() -> None:
    avoid, avoid_status = _stage1_trajectory(avoid=True)
    straight, straight_status = _stage1_trajectory(avoid=False)
    assert avoid_status == "lap_complete"
    assert straight_status == "crashed"
    for fn in (bubble_reward, safe_angle_reward, BUILTIN_FUNCTIONS["safe_angle_30"]):
        r_avoid = [fn(p) for p in avoid]
        r_straight = [fn(p) for p in straight]
        assert sum(r_avoid) > sum(r_straight)
        assert np.mean(r_avoid) > np.mean(r_straight)


def test_weighted_terms_reproduce_the_reward_exactly() -> None:
    weights = {
        "progress": 1.0,
        "speed": 0.3,
        "center": 0.2,
        "crash": -5.0,
        "overtake": 2.0,
        "step": -0.01,
    }
    env = MultiCarRaceEnv(
        "oval", num_cars=2, observation="state", reward=[weights, "relative_information"]
    )
    env.reset(seed=1)
    rng = np.random.default_rng(0)
    for _ in range(60):
        if not env.agents:
            break
        _, rewards, _, _, infos = env.step(
            {a: rng.uniform(-0.3, 0.3, 2).astype(np.float32) for a in env.agents}
        )
        for a, r in rewards.items():
            spec = env.reward_configs[env.possible_agents.index(a)]
            terms = infos[a]["reward_terms"]
            assert r == sum(spec.weights.get(k, 0.0) * v for k, v in terms.items())
            assert set(RACE_KEYS) <= set(infos[a]["params"])
    env.close()


def test_start_slots_put_a_learner_behind_the_bots() -> None:
    bots = [{"speed": 1.0, "lane_changes": False}, {"speed": 1.2, "lane_changes": False}]
    ahead = MultiCarRaceEnv("oval", num_cars=1, observation="state", bots=bots, grid_spacing=1.0)
    behind = MultiCarRaceEnv(
        "oval", num_cars=1, observation="state", bots=bots, grid_spacing=1.0, start_slots=[2, 0, 1]
    )
    _, info_front = ahead.reset(seed=0)
    _, info_back = behind.reset(seed=0)
    assert info_front["car_0"]["position"] == 1 and info_back["car_0"]["position"] == 3
    # The learner took the bots' last grid slot; the bots moved up one slot each.
    core_a, core_b = ahead.core, behind.core
    assert core_a is not None and core_b is not None
    slot = [core_a.world.car_state(i) for i in range(3)]
    assert (core_b.world.car_state(0).x, core_b.world.car_state(0).y) == (slot[2].x, slot[2].y)
    assert (core_b.world.car_state(1).x, core_b.world.car_state(1).y) == (slot[0].x, slot[0].y)
    with pytest.raises(ValueError, match="permutation"):
        MultiCarRaceEnv("oval", num_cars=1, observation="state", bots=bots, start_slots=[0, 0, 1])
    # The Gymnasium stage-2 env (a single learner, e.g. PPO) takes the same grid.
    gym_env = make_env(
        "fixed_opponent", track="oval", observation="state", bots=bots, grid_spacing=1.0,
        start_slots=[2, 0, 1],
    )  # fmt: skip
    _, info = gym_env.reset(seed=0)
    assert info["position"] == 3
    st = gym_env.unwrapped.core.world.car_state(0)
    assert (st.x, st.y) == (slot[2].x, slot[2].y)
    gym_env.close()
    ahead.close()
    behind.close()


@pytest.mark.parametrize("keep", [0.8, 0.0])
def test_a_faster_bot_follows_a_slower_one_instead_of_ramming_it(keep: float) -> None:
    """Two bots in one lane, the faster behind: it slows to the car ahead (with
    keep_distance 0, the old behaviour, it drives into it)."""
    bots = [
        {"speed": 0.8, "lane": "inner", "lane_changes": False, "keep_distance": keep},
        {"speed": 1.6, "lane": "inner", "lane_changes": False, "keep_distance": keep},
    ]
    env = RaceEnv("reinvent2018", observation="state", bots=bots, random_start=False)
    env.reset(seed=0)
    core = env.core
    assert core is not None
    crashed = False
    for _ in range(100):  # (the learner, at 2.5 m/s, would lap them after ~150 steps)
        st = core.world.car_state(0)  # the learner drives away ahead of both
        env.step(env.action_map.encode(*pure_pursuit(env.track, st.x, st.y, st.yaw, speed=2.5)))
        crashed = crashed or any(core.trackers[i].crash_count for i in (1, 2))
        if crashed or not all(core.trackers[i].active for i in (1, 2)):
            break
    assert crashed == (keep == 0.0)
    if keep > 0:  # the faster bot ended up at the slower one's speed
        assert core.world.car_state(2).speed == pytest.approx(0.8, abs=0.15)
    env.close()


def test_the_gym_stage2_env_counts_the_overtakes_of_an_episode() -> None:
    """One learner passes a slow bot in the other lane: info["overtakes"] counts it once
    (the overtake term is per step) and the race position goes from 2 to 1."""
    from racing.drivers.pure_pursuit import pure_pursuit

    env = make_env(
        "fixed_opponent", track="oval", observation="state", grid_spacing=1.0,
        bots=[{"speed": 0.5, "lane": "inner", "lane_changes": False}], start_slots=[1, 0],
    )  # fmt: skip
    _, info = env.reset(seed=0)
    assert info["position"] == 2 and info["overtakes"] == 0
    core = env.unwrapped.core
    for _ in range(120):
        st = core.world.car_state(0)
        d = float(core.track.project(np.array([st.x, st.y])).projection_distance)
        lane = float(core.track.lane_lateral("outer", d + 0.5))
        deg, _ = pure_pursuit(core.track, st.x, st.y, st.yaw, speed=1.5, lateral=lane)
        *_, term, _trunc, info = env.step(np.array([deg / 30.0, 0.0], dtype=np.float32))
        assert not term, info["episode_status"]
        if info["position"] == 1:
            break
    assert info["position"] == 1 and info["overtakes"] == 1
    env.close()
