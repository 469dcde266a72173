"""Stable-Baselines3 takes the envs as they are: its env checker, PPO, its vector envs."""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.env_checker import check_env
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

from racing import make_env

SMALL = {"width": 64, "height": 48}


@pytest.mark.parametrize(
    "options",
    [
        {"observation": "state"},
        {"observation": "camera", "camera": SMALL},
        {"observation": "camera_state", "camera": SMALL},
        {"observation": "camera_lidar", "camera": SMALL},
        {"observation": "lidar", "action_space": "discrete"},
    ],
    ids=["state", "camera", "dict", "camera-lidar", "lidar-discrete"],
)
def test_sb3_check_env_passes(options: dict) -> None:
    env = make_env("time_trial", track="oval", **options)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # SB3's advice (e.g. an unnormalised Box) counts
        check_env(env, warn=True)
    env.close()


@pytest.mark.slow
def test_sb3_ppo_runs_on_the_env_and_its_vector_envs() -> None:
    torch.set_num_threads(1)
    env = make_env("time_trial", track="oval", observation="state", max_steps=100)
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=128)
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(action)
    env.close()
    # Subprocess workers receive the envs by pickling them (each rebuilds its own client).
    for cls in (DummyVecEnv, SubprocVecEnv):
        vec = make_vec_env(
            lambda: make_env("time_trial", track="oval", observation="state", max_steps=50),
            n_envs=2,
            vec_env_cls=cls,
            seed=0,
        )
        first = vec.reset()
        assert first.shape == (2, env.observation_space.shape[0])
        ended = False
        for _ in range(60):  # past max_steps: the vector env resets them itself
            obs, rewards, dones, _ = vec.step(np.zeros((2, 2), dtype=np.float32))
            ended |= bool(dones.any())
        assert ended and np.isfinite(rewards).all() and obs.shape == first.shape
        vec.close()


def two_padded_copies(env: Any) -> Any:
    """The README's recipe: two copies of a multi-car env as one SB3 vector env of its
    cars (DepartedAgentPadding, MarkovVectorEnv, then concat_vec_envs_v1)."""
    import supersuit as ss
    from supersuit.vector.markov_vector_wrapper import MarkovVectorEnv

    from racing.envs.padding import DepartedAgentPadding

    return ss.concat_vec_envs_v1(
        MarkovVectorEnv(DepartedAgentPadding(env)), 2, num_cpus=1, base_class="stable_baselines3"
    )


def test_supersuit_vector_path_over_the_multicar_env() -> None:
    """The README's recipe: DepartedAgentPadding, MarkovVectorEnv, then concat_vec_envs_v1."""

    from racing.envs.multicar_env import MultiCarRaceEnv

    env = MultiCarRaceEnv("oval", num_cars=2, observation="state", max_steps=40)
    # concat_vec_envs_v1 copies the env by pickling it: each copy gets its own client.
    vec = two_padded_copies(env)
    obs = vec.reset()
    assert obs.shape == (4, env.observation_space("car_0").shape[0])
    done = 0
    for _ in range(50):  # cars leave the race (off the road, then the step limit) and come back
        obs, rewards, dones, _ = vec.step(np.zeros((4, 2), dtype=np.float32))
        done += int(dones.sum())
    assert done >= 4 and obs.shape[0] == 4 and np.isfinite(rewards).all()
    vec.close()


def test_supersuit_vector_path_on_a_real_track_where_cars_leave_one_by_one() -> None:
    """On reInvent2019_track the two cars leave the race at different steps: SuperSuit
    3.11.0's MarkovVectorEnv then needs the departed slot padded (DepartedAgentPadding)."""

    from racing.envs.multicar_env import MultiCarRaceEnv
    from racing.envs.padding import DepartedAgentPadding

    env = MultiCarRaceEnv("reInvent2019_track", num_cars=2, observation="state", max_steps=60)
    padded = DepartedAgentPadding(env)
    # Unvectorised first: car_0 drives straight off at the first bend, car_1 circles on
    # the road; car_0's slot is padded with zeros while car_1 races on.
    padded.reset(seed=0)
    one_left = False
    for _ in range(60):
        actions = {"car_0": np.zeros(2, np.float32), "car_1": np.array([1.0, 0.5], np.float32)}
        obs, rewards, terms, truncs, _ = padded.step(actions)
        assert set(obs) == {"car_0", "car_1"}
        if env.agents == ["car_1"] and not terms["car_0"]:  # car_0 left at an earlier step
            one_left = True
            assert not obs["car_0"].any() and rewards["car_0"] == 0.0 and not truncs["car_0"]
        if not padded.agents:
            break
    assert one_left and not padded.agents
    padded.close()
    env = MultiCarRaceEnv("reInvent2019_track", num_cars=2, observation="state", max_steps=60)
    vec = two_padded_copies(env)
    obs = vec.reset()
    assert obs.shape == (4, env.observation_space("car_0").shape[0])
    done = 0
    steer = np.tile(np.array([[0.0, 0.0], [1.0, 0.5]], np.float32), (2, 1))
    for _ in range(150):  # past the step where one car leaves, and two whole races
        obs, rewards, dones, _ = vec.step(steer)
        done += int(dones.sum())
    assert done >= 8 and obs.shape[0] == 4 and np.isfinite(rewards).all()
    vec.close()
