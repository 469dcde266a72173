"""Which stage 2 random starts can be won at a given lap time; prints one JSON object.

A stage 2 race from a random start puts the learner and the bots at uniform points of
the loop (``random_start``), each bot within half a lap ahead of or behind the learner
(the race order unwraps each car's start relative to car 0's). A race is one lap of
each car's own start, and the order at the end is each car's start offset plus the
distance it drove. So a bot that starts ``lead`` metres ahead and holds its set speed
``v`` is still ahead when the learner completes its lap in ``T`` seconds if
``lead + v * T >= L`` (``L`` the lap): the learner must lap in under ``(L - lead) / v``
to beat it, and under the smallest of those bounds to win the race. Bots that slow
for their lane changes make the bound a little loose, never tighter.

For each start of the episode seeds ``[seed, seed + episodes)`` (the seeds ``race eval
--random-start --seed S`` plays) this reports the bots' leads and the lap time needed
to win, and the share of starts winnable at each lap time of ``--laps``. With
``--eval F.json`` (a ``race eval --json`` of the same seeds) each lost race is listed
with its needed and its driven lap time::

    .venv/bin/python -m experiments.winnable_starts runs/s2cam --episodes 40 --seed 40000 \\
        --eval runs/s2cam/val.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from racing.errors import RacingError
from racing.experiment.config.presets import load_preset
from racing.experiment.runs.env_factory import make_eval_env
from racing.experiment.runs.run_dir import find_run


def needed_lap_times(config: dict[str, Any], seed: int, episodes: int) -> list[dict[str, Any]]:
    """Per start: each bot's lead over car 0 (metres) and the lap time that wins."""
    if config["stage"] != "fixed_opponent":
        raise RacingError(
            f"winnable starts are a stage 2 question; this run is {config['stage']!r}"
        )
    config = {**config, "eval": {**config["eval"], "random_start": True}}  # the caller's stays
    env = make_eval_env(config)
    try:
        core = env.unwrapped.core
        length = float(core.track.length)
        speeds = [float(b["speed"]) for b in config["env"]["bots"]]
        rows = []
        for k in range(episodes):
            env.reset(seed=seed + k)
            offsets = [t.grid_offset for t in core.trackers]
            leads = [offsets[i] - offsets[0] for i in range(1, len(offsets))]
            bounds = [(length - lead) / v for lead, v in zip(leads, speeds, strict=True)]
            rows.append(
                {
                    "seed": seed + k,
                    "leads_m": [round(x, 3) for x in leads],
                    "lap_to_win_s": round(min(bounds), 3),
                }
            )
    finally:
        env.close()
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", help="a stage 2 run directory or checkpoint (its config is used)")
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--seed", type=int, default=40000)
    parser.add_argument("--laps", type=float, nargs="+", default=[7.0, 7.5, 8.0, 8.5, 9.0, 9.5])
    parser.add_argument("--eval", type=Path, help="race eval --json of the same seeds")
    args = parser.parse_args()
    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {args.episodes}")
    try:
        cfg_path, _ = find_run(args.run, best=False)
        rows = needed_lap_times(load_preset(cfg_path, []), args.seed, args.episodes)
    except RacingError as exc:  # a preset error is one too: one line, nothing written
        raise SystemExit(f"winnable_starts: {exc}") from None
    need = np.array([r["lap_to_win_s"] for r in rows])
    out: dict[str, Any] = {
        "run": str(args.run),
        "seeds": [args.seed, args.seed + args.episodes - 1],
        "winnable_pct_at_lap_s": {
            f"{t:g}": round(100.0 * float(np.mean(need > t)), 1) for t in args.laps
        },
        "lap_to_win_s_quantiles": {
            f"{q:g}": round(float(np.quantile(need, q)), 3) for q in (0.05, 0.1, 0.2, 0.5)
        },
        "starts": rows,
    }
    if args.eval is not None:
        try:
            episodes = json.loads(args.eval.read_text())["episodes"]["car_0"]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            parser.error(f"--eval {args.eval}: not a race eval --json of one car ({exc})")
        if len(episodes) != len(rows):
            parser.error(f"--eval: {len(episodes)} episodes where --episodes is {len(rows)}")
        out["lost"] = [
            {
                "seed": r["seed"],
                "status": e["status"],
                "position": e["position"],
                "lap_to_win_s": r["lap_to_win_s"],
                "lap_driven_s": e["race_time"],
            }
            for r, e in zip(rows, episodes, strict=True)
            if not e["win"]
        ]
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
