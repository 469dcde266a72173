"""Pickled and copied envs get their own physics server (they used to share the original's)."""

from __future__ import annotations

import copy
import gc
import pickle

import numpy as np

from racing.drivers.pure_pursuit import pure_pursuit
from racing.envs.multicar_env import MultiCarRaceEnv
from racing.envs.race_env import RaceEnv


def _rollout(env: RaceEnv, steps: int = 40) -> list[float]:
    env.reset(seed=3)
    rewards = []
    for _ in range(steps):
        st = env.race.car_state(0)
        action = env.action_map.encode(*pure_pursuit(env.track, st.x, st.y, st.yaw, speed=1.5))
        rewards.append(env.step(action)[1])
    return rewards


def test_copies_survive_the_original_and_drive_the_same_episode() -> None:
    env = RaceEnv("oval", observation="state", obstacles=2)
    want = _rollout(env)
    copies = [copy.deepcopy(env), pickle.loads(pickle.dumps(env)), copy.copy(env)]
    env.close()
    del env
    gc.collect()  # the original's client is gone: each copy must have its own
    for c in copies:
        assert _rollout(c) == want
    ids = {c.core.world.client._client for c in copies}  # type: ignore[union-attr]
    assert len(ids) == len(copies)
    for c in copies:
        c.close()


def test_multicar_copies_are_independent() -> None:
    env = MultiCarRaceEnv("oval", num_cars=2, observation="state")
    env.reset(seed=1)
    twin = pickle.loads(pickle.dumps(env))
    env.close()
    gc.collect()
    obs, _ = twin.reset(seed=1)
    fresh = MultiCarRaceEnv("oval", num_cars=2, observation="state")
    want, _ = fresh.reset(seed=1)
    for a in twin.possible_agents:
        np.testing.assert_array_equal(obs[a], want[a])
    actions = {a: np.zeros(2, dtype=np.float32) for a in twin.agents}
    out, want_out = twin.step(actions), fresh.step(actions)
    assert out[1] == want_out[1]
    twin.close()
    fresh.close()
