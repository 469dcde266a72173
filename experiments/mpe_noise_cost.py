"""What one job of the reward-noise grid costs: CPU milliseconds per env step and per update.

For each scenario, method and (batch size, learning rate) setting, one learner of
:mod:`robust_marl.robust.reward_noise` takes ``--steps`` env steps without updates
(random actions until ``learning_starts``, then its actor), then ``--updates``
updates on that replay. With ``train_every = k`` a job's CPU time per env step is
about ``step + update / k``, which is what decides a grid's budget. Times are CPU
seconds of this process (``time.process_time``), so they hold up better than wall
time on a machine shared with other work; one measurement each, no repeats.

    python -m experiments.mpe_noise_cost --scenarios simple_spread simple_tag --out cost.json
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import torch

from robust_marl.common.training import train
from robust_marl.robust.reward_noise import (
    METHODS,
    SCENARIOS,
    NoiseSettings,
    build_learner,
    make_noisy_env,
)


def measure(scenario: str, method: str, batch: int, lr: float, steps: int, updates: int) -> dict:
    """CPU ms per env step and per update of one fresh learner (seed 0, lambda 1)."""
    learner = dict(
        gamma=0.95, tau=0.01, actor_lr=lr, critic_lr=lr, batch_size=batch,
        buffer_size=max(steps, batch), learning_starts=steps // 2, train_every=10**9,
        noise_std=0.1, actor_hidden=(64, 64), critic_hidden=(64, 64), critic_input="state",
    )  # fmt: skip
    settings = NoiseSettings(steps, 2.0, learner, 0.01, 1, 10**9, 10**9, 1)
    env = make_noisy_env(scenario, 1.0, 2.0, seed=1)
    lrn = build_learner(method, env, 0, settings)
    c0 = time.process_time()
    train(lrn, env, steps)
    step_ms = (time.process_time() - c0) / steps * 1e3
    c0 = time.process_time()
    for _ in range(updates):
        lrn.update()
    update_ms = (time.process_time() - c0) / updates * 1e3
    return {"scenario": scenario, "method": method, "batch_size": batch, "lr": lr,
            "step_ms": step_ms, "update_ms": update_ms}  # fmt: skip


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenarios", nargs="+", choices=sorted(SCENARIOS), default=sorted(SCENARIOS))
    p.add_argument("--methods", nargs="+", choices=METHODS, default=list(METHODS))
    p.add_argument("--settings", nargs="+", default=["256:0.001", "1024:0.01"],
                   help="batch:lr pairs")  # fmt: skip
    p.add_argument("--steps", type=int, default=2_000)
    p.add_argument("--updates", type=int, default=30)
    p.add_argument("--out", default="")
    args = p.parse_args()
    torch.set_num_threads(1)
    rows = []
    for sc in args.scenarios:
        for pair in args.settings:
            batch, lr = pair.split(":")
            for m in args.methods:
                r = measure(sc, m, int(batch), float(lr), args.steps, args.updates)
                rows.append(r)
                print(f"{sc:17s} batch {r['batch_size']:4d} {m:7s} "
                      f"step {r['step_ms']:.2f} ms  update {r['update_ms']:.1f} ms", flush=True)  # fmt: skip
    if args.out:
        Path(args.out).write_text(
            json.dumps({"load_average": os.getloadavg(), "rows": rows}, indent=1)
        )


if __name__ == "__main__":
    main()
