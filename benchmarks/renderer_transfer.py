"""Does a camera policy trained on the fast camera drive with PyBullet's renderer?

A thin call of ``race eval`` twice, on the same seeded episodes, once with the fast
camera and once with ``--set env.camera.renderer=tiny`` (PyBullet's TinyRenderer,
the reference); it prints both summaries and, per car, the TinyRenderer figure minus
the fast-camera one (laps completed %, completion %, win rate %) as JSON::

    .venv/bin/python -m benchmarks.renderer_transfer runs/stage3_camera_mappo --best \\
        --episodes 20 --random-start

The same without this tool: ``race eval RUN --set env.camera.renderer=tiny``.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import sys
import tempfile
from pathlib import Path
from typing import Any

from racing.experiment.cli.main import main as race

KEYS = ("laps_completed_pct", "completion_pct", "win_rate_pct")


def transfer(args: argparse.Namespace) -> dict[str, Any]:
    """Both renderers' ``race eval`` JSON on a run, and their difference."""
    flags = ["--episodes", str(args.episodes)]
    flags += ["--best"] * args.best + ["--random-start"] * args.random_start
    if args.seed is not None:
        flags += ["--seed", str(args.seed)]
    runs: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for renderer in ("fast", "tiny"):
            out = Path(tmp) / f"{renderer}.json"
            argv = ["eval", args.run, *flags, "--json", str(out)]
            argv += ["--set", f"env.camera.renderer={renderer}"]
            with contextlib.redirect_stdout(io.StringIO()):  # stdout is this tool's JSON
                status = race(argv)
            if status != 0:
                raise SystemExit(status)
            runs[renderer] = json.loads(out.read_text())
    fast, tiny = runs["fast"]["summary"], runs["tiny"]["summary"]
    return {
        "run": args.run,
        "checkpoint": runs["fast"]["checkpoint"],
        "global_step": runs["fast"]["global_step"],
        "episodes": args.episodes,
        "seed": runs["fast"]["seed"],
        "random_start": runs["fast"]["random_start"],
        "fast": fast,
        "tiny": tiny,
        "tiny_minus_fast": {
            agent: {k: (tiny[agent][k] or 0.0) - (fast[agent][k] or 0.0) for k in KEYS if k in row}
            for agent, row in fast.items()
        },
    }


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("run", help="a race run directory or a checkpoint inside one")
    parser.add_argument("--best", action="store_true", help="the run's best checkpoint")
    parser.add_argument("--random-start", action="store_true", help="seeded random starts")
    parser.add_argument("--seed", type=int, default=None, help="first episode seed (eval.seed)")
    parser.add_argument("--episodes", type=int, default=3)
    args = parser.parse_args()
    json.dump(transfer(args), sys.stdout, indent=2)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
