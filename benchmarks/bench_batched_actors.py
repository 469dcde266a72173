"""Batched actor inference across cars: one forward pass for all agents; prints JSON.

MAPPO with ``share_actor=True`` stacks every car's camera frame and runs the
shared actor once per step; ``share_actor=False`` (one actor per car, as MADDPG
has) runs one forward pass per car. Both are timed here on the same 64x48x2
grayscale frames (the camera presets' observation) for 2 and 4 cars: per joint
action-selection, wall clock and this process's CPU time (median of ``--repeats``
blocks of ``--calls`` calls), with a reading of the machine's speed beside them.

    .venv/bin/python -m benchmarks.bench_batched_actors [--threads 1] [--calls 300]
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np
import torch
from gymnasium import spaces

from benchmarks.machine import machine_reference
from robust_marl.algos.mappo import MAPPO, MAPPOConfig

CAMERA = spaces.Box(0, 255, (48, 64, 2), np.uint8)
ACTION = spaces.Box(np.array([-30.0, 0.5], np.float32), np.array([30.0, 3.0], np.float32))


def time_act(cars: int, shared: bool, calls: int, repeats: int) -> dict[str, float]:
    agents = [f"car_{i}" for i in range(cars)]
    state = spaces.Box(-50.0, 50.0, (35 * cars,), np.float32)
    learner = MAPPO(
        agents,
        dict.fromkeys(agents, CAMERA),
        dict.fromkeys(agents, ACTION),
        MAPPOConfig(share_actor=shared),
        state,
    )
    rng = np.random.default_rng(0)
    obs = {a: rng.integers(0, 256, CAMERA.shape, dtype=np.uint8) for a in agents}
    for _ in range(20):  # warm-up
        learner.act(obs, explore=True)
    walls, cpus = [], []
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.process_time()
        for _ in range(calls):
            learner.act(obs, explore=True)
        walls.append((time.perf_counter() - w0) / calls * 1e3)
        cpus.append((time.process_time() - c0) / calls * 1e3)
    return {"wall_ms": float(np.median(walls)), "cpu_ms": float(np.median(cpus))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--calls", type=int, default=300)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    out: dict[str, Any] = {"threads": args.threads, "machine": machine_reference()}
    for cars in (2, 4):
        batched = time_act(cars, True, args.calls, args.repeats)
        per_car = time_act(cars, False, args.calls, args.repeats)
        out[f"{cars}_cars"] = {
            "batched_one_pass": batched,
            "one_pass_per_car": per_car,
            "cpu_speedup": per_car["cpu_ms"] / batched["cpu_ms"],
        }
    out["machine_after"] = machine_reference()
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
