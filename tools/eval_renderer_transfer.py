"""Does a camera policy trained on the fast camera drive with PyBullet's renderer?

Loads a camera PPO checkpoint written by ``tools/train_racing.py`` (trained on
the default fast camera) and drives deterministic episodes from the start line
with each renderer: the fast camera and PyBullet's TinyRenderer (the
reference). Prints JSON: completion %, episode status and lap time per episode.

    .venv/bin/python tools/train_racing.py --algo ppo --obs camera --width 64 --height 48 \\
        --frame-stack 2 --track oval --budget 1000000 --seed 0 --out runs/racing/ppo_camera_oval
    .venv/bin/python tools/eval_renderer_transfer.py runs/racing/ppo_camera_oval/checkpoint.pt \\
        --track oval --width 64 --height 48 --frame-stack 2
"""

from __future__ import annotations

import argparse
import json
from typing import Any

import torch

from racing import make_env
from racing.sim.quiet import quiet_native_output
from robust_marl.algos.ppo import PPO, make_vector_env


def episode(learner: PPO, env: Any, seed: int) -> dict[str, Any]:
    obs, info = env.reset(seed=seed)
    done = False
    while not done:
        obs, _, term, trunc, info = env.step(learner.act(obs, explore=False))
        done = bool(term or trunc)
    return {
        "completion_pct": round(float(info["completion_pct"]), 2),
        "episode_status": info["episode_status"],
        "lap_time": info["lap_time"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("checkpoint")
    parser.add_argument("--track", default="oval")
    parser.add_argument("--width", type=int, default=64)
    parser.add_argument("--height", type=int, default=48)
    parser.add_argument("--frame-stack", type=int, default=2)
    parser.add_argument("--num-envs", type=int, default=8, help="the training run's PPO width")
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--speed-range", type=float, nargs=2, default=(0.5, 3.0))
    args = parser.parse_args()
    torch.set_num_threads(1)

    def options(renderer: str) -> dict[str, Any]:
        return {
            "track": args.track,
            "observation": "camera",
            "camera": {"width": args.width, "height": args.height, "renderer": renderer},
            "frame_stack": args.frame_stack,
            "speed_range": tuple(args.speed_range),
            "random_start": False,
            "max_steps": 3000,
        }

    with quiet_native_output():
        venv = make_vector_env(
            [lambda: make_env("time_trial", **options("fast")) for _ in range(args.num_envs)]
        )
        learner = PPO.from_checkpoint(args.checkpoint, venv)
        venv.close()
        results: dict[str, Any] = {"checkpoint": args.checkpoint, "track": args.track}
        for renderer in ("fast", "tiny"):
            env = make_env("time_trial", **options(renderer))
            results[renderer] = [episode(learner, env, seed=k) for k in range(args.episodes)]
            env.close()
    print(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
