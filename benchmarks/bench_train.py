"""Learner throughput on this machine; prints one JSON object.

MADDPG updates per second (2 agents, batch 256) for three set-ups:

* ``camera_obs_critic``: actors on 84x84 grayscale with 2 stacked frames,
  critics on both cameras (choice a);
* ``camera_state_critic``: the same actors, critics on a state vector (choice b);
* ``vector_state_critic``: vector observations, state-vector critics.

The replay buffer is filled with random transitions first, so only the update
is timed (wall clock, and CPU time of this process). Also: MADDPG joint action-selection latency for the camera actors,
replay bytes per transition for 2 cars at 84x84x2, and PPO samples per second
(rollout plus update) on a vector toy task and on 84x84x2 frames.

    .venv/bin/python -m benchmarks.bench_train [--threads N] [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from typing import Any

import numpy as np
import torch
from gymnasium import spaces

from robust_marl.algos.maddpg import MADDPG, MADDPGConfig
from robust_marl.algos.ppo import PPO, PPOConfig, make_vector_env
from robust_marl.common.toy_envs import DotEnv, ReachTargetEnv
from robust_marl.common.training import train

AGENTS = ["car_0", "car_1"]
CAMERA = spaces.Box(0, 255, (84, 84, 2), np.uint8)
VECTOR = spaces.Box(-1.0, 1.0, (24,), np.float32)
STATE = spaces.Box(-1.0, 1.0, (32,), np.float32)
ACTION = spaces.Box(np.array([-30.0, 0.1], np.float32), np.array([30.0, 4.0], np.float32))


def _random_obs(space: spaces.Space, rng: np.random.Generator) -> np.ndarray:
    if isinstance(space, spaces.Box) and space.dtype == np.uint8:
        return rng.integers(0, 256, size=space.shape, dtype=np.uint8)
    assert isinstance(space, spaces.Box)
    return rng.uniform(-1.0, 1.0, size=space.shape).astype(np.float32)


def _filled_maddpg(obs_space: spaces.Space, critic_input: str, n: int) -> MADDPG:
    cfg = MADDPGConfig(batch_size=256, buffer_size=n + 10, critic_input=critic_input, seed=0)
    learner = MADDPG(
        AGENTS, dict.fromkeys(AGENTS, obs_space), dict.fromkeys(AGENTS, ACTION), cfg, STATE
    )
    rng = np.random.default_rng(0)
    obs = {a: _random_obs(obs_space, rng) for a in AGENTS}
    state = _random_obs(STATE, rng)
    for t in range(n):
        nxt = {a: _random_obs(obs_space, rng) for a in AGENTS}
        nstate = _random_obs(STATE, rng)
        learner.buffer.add(
            obs,
            {a: rng.uniform(-1, 1, 2).astype(np.float32) for a in AGENTS},
            {a: float(rng.normal()) for a in AGENTS},
            nxt,
            dict.fromkeys(AGENTS, False),
            dict.fromkeys(AGENTS, t % 200 == 199),
            state,
            nstate,
        )
        obs, state = nxt, nstate
    return learner


def bench_maddpg(obs_space: spaces.Space, critic_input: str, updates: int) -> dict[str, float]:
    learner = _filled_maddpg(obs_space, critic_input, 2_000)
    for _ in range(2):
        learner.update()
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(updates):
        learner.update()
    dt, cpu = time.perf_counter() - t0, time.process_time() - c0
    return {
        "updates_per_s": updates / dt,
        "ms_per_update": 1000 * dt / updates,
        "cpu_ms_per_update": 1000 * cpu / updates,
    }


def bench_act_latency(reps: int) -> float:
    learner = MADDPG(AGENTS, dict.fromkeys(AGENTS, CAMERA), dict.fromkeys(AGENTS, ACTION))
    rng = np.random.default_rng(0)
    obs = {a: _random_obs(CAMERA, rng) for a in AGENTS}
    learner.act(obs, explore=True)
    t0 = time.perf_counter()
    for _ in range(reps):
        learner.act(obs, explore=True)
    return 1000 * (time.perf_counter() - t0) / reps


def bytes_per_transition() -> float:
    learner = MADDPG(AGENTS, dict.fromkeys(AGENTS, CAMERA), dict.fromkeys(AGENTS, ACTION),
                     MADDPGConfig(buffer_size=1_000))  # fmt: skip
    return learner.buffer.bytes_per_transition


def bench_ppo(case: str, steps: int) -> dict[str, Any]:
    if case == "vector":
        env = make_vector_env([ReachTargetEnv] * 8)
        cfg = PPOConfig(num_steps=128, seed=0)
    else:
        env = make_vector_env([lambda: DotEnv(size=(84, 84), channels=2)] * 8)
        cfg = PPOConfig(num_steps=32, seed=0, update_epochs=4, shared_encoder=True)
    learner = PPO.from_env(env, cfg)
    train(learner, env, learner.batch_size)  # warm-up rollout
    start = learner.global_step
    t0, c0 = time.perf_counter(), time.process_time()
    train(learner, env, start + steps)
    total, cpu = time.perf_counter() - t0, time.process_time() - c0
    # Collection alone (policy inference + env steps), without the update.
    t1 = time.perf_counter()
    learner.collect(env)
    collect = time.perf_counter() - t1
    return {
        "samples_per_s": (learner.global_step - start - learner.batch_size) / total,
        "samples_per_cpu_s": (learner.global_step - start - learner.batch_size) / cpu,
        "collect_samples_per_s": learner.batch_size / collect,
        "num_envs": env.num_envs,
        "num_steps": cfg.num_steps,
        "update_epochs": cfg.update_epochs,
        "num_minibatches": cfg.num_minibatches,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0: torch default)")
    parser.add_argument("--quick", action="store_true", help="fewer repetitions")
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    q = 0.25 if args.quick else 1.0
    out: dict[str, Any] = {
        "machine": {
            "cpus": os.cpu_count(),
            "torch_threads": torch.get_num_threads(),
            # Other work on the machine slows wall-clock rates; CPU-time rates less so.
            "load_average_1min_at_start": os.getloadavg()[0],
        },
        "maddpg": {
            "agents": 2,
            "batch_size": 256,
            "camera_obs_critic": bench_maddpg(CAMERA, "obs", max(2, int(20 * q))),
            "camera_state_critic": bench_maddpg(CAMERA, "state", max(2, int(40 * q))),
            "vector_state_critic": bench_maddpg(VECTOR, "state", max(10, int(300 * q))),
            "camera_act_ms_2_agents": bench_act_latency(max(10, int(200 * q))),
            "replay_bytes_per_transition_2cars_84x84x2": bytes_per_transition(),
        },
        "ppo": {
            "vector": bench_ppo("vector", int(8 * 1024 * q)),
            "camera_84x84x2": bench_ppo("camera", int(8 * 256 * q)),
        },
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
