"""Env throughput benchmark: prints JSON with control steps per second.

Each configuration runs in this one process (one core; pin it with
``taskset -c 0`` for a clean figure). A pure-pursuit driver keeps the cars on
the road, and only the time spent inside ``env.step`` / ``env.reset`` counts,
so the figures are the env's own cost. The TinyRenderer rows are the
reference ("before") camera path, measured in the same run as the fast one.

    .venv/bin/python -m benchmarks.bench_env [--steps N] [--track NAME] [--repeats R] [--skip-reference]
        [--only-state-lidar]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections.abc import Callable
from typing import Any

import cv2

from benchmarks.machine import machine_reference
from racing.drivers.pure_pursuit import pure_pursuit
from racing.envs.multicar_env import MultiCarRaceEnv
from racing.envs.race_env import RaceEnv


def bench_single(steps: int, track: str, **env_kwargs: Any) -> float:
    """Env steps per second of the single-car Gymnasium env."""
    env = RaceEnv(track, max_steps=10_000, **env_kwargs)
    env.reset(seed=0)
    core = env.core
    assert core is not None
    inside = 0.0
    for _ in range(steps):
        st = core.world.car_state(0)
        action = env.action_map.encode(*pure_pursuit(env.track, st.x, st.y, st.yaw, speed=1.5))
        t0 = time.perf_counter()
        _, _, term, trunc, _ = env.step(action)
        if term or trunc:
            env.reset()
        inside += time.perf_counter() - t0
    env.close()
    return steps / inside


def bench_multi(steps: int, track: str, num_cars: int, **env_kwargs: Any) -> float:
    """Joint steps per second of the stage 3 env, every car driven by pure pursuit."""
    env = MultiCarRaceEnv(track, num_cars=num_cars, max_steps=10_000, **env_kwargs)
    env.reset(seed=0)
    core = env.core
    assert core is not None
    inside = 0.0
    for _ in range(steps):
        actions = {}
        for a in env.agents:
            st = core.world.car_state(env.possible_agents.index(a))
            actions[a] = env.action_map.encode(
                *pure_pursuit(env.track, st.x, st.y, st.yaw, speed=1.5)
            )
        t0 = time.perf_counter()
        env.step(actions)
        if not env.agents:
            env.reset()
        inside += time.perf_counter() - t0
    env.close()
    return steps / inside


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--track", default="reinvent2018")
    parser.add_argument("--skip-reference", action="store_true", help="skip the TinyRenderer rows")
    parser.add_argument(
        "--only-state-lidar", action="store_true", help="only the state and lidar rows"
    )
    parser.add_argument(
        "--repeats",
        type=int,
        default=3,
        help="runs per row; the median is reported (a shared machine's speed drifts)",
    )
    args = parser.parse_args()
    reps = max(1, args.repeats)

    def median_of(fn: Callable[..., float], *a: Any, **k: Any) -> float:
        return round(statistics.median(fn(*a, **k) for _ in range(reps)), 1)

    # One core means one OpenCV thread too (the fast camera's warps are multi-threaded).
    cv2.setNumThreads(1)
    n, track = args.steps, args.track
    out: dict[str, Any] = {
        "track": track,
        "steps": n,
        "unit": "env steps per second (joint steps for stage 3)",
        "repeats": reps,
        "machine_before": machine_reference(),
    }
    out["state_1car"] = median_of(bench_single, n, track, observation="state")
    # DeepRacer's lidar (64 beams, noise, 1 cm steps) alone, and its sector output.
    out["lidar_1car"] = median_of(bench_single, n, track, observation="lidar")
    out["sector_lidar_1car"] = median_of(
        bench_single, n, track, observation="lidar", lidar={"output": "SECTOR_LIDAR"}
    )
    if args.only_state_lidar:
        out["machine_after"] = machine_reference()
        print(json.dumps(out, indent=2))
        return
    for renderer in ("fast", "tiny"):
        if renderer == "tiny" and args.skip_reference:
            continue
        k = n if renderer == "fast" else max(n // 10, 50)
        cam160 = {"renderer": renderer}
        cam84 = {"renderer": renderer, "width": 84, "height": 84}
        out[f"camera_160x120_gray_1car_{renderer}"] = median_of(
            bench_single, k, track, observation="camera", camera=cam160
        )
        out[f"camera_84x84_gray_1car_{renderer}"] = median_of(
            bench_single, k, track, observation="camera", camera=cam84
        )
        for cars in (2, 4):
            out[f"stage3_{cars}cars_camera_160x120_gray_{renderer}"] = median_of(
                bench_multi, k // 2, track, cars, observation="camera", camera=cam160
            )
    out["stage3_4cars_state"] = median_of(bench_multi, n // 2, track, 4, observation="state")
    out["machine_after"] = machine_reference()
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
