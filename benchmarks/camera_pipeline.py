"""A benchmark of a camera preset's one ``race train`` (stage1_camera by default), from nothing.

The preset is the whole pipeline (state teacher with a validated early stop,
DAgger camera student, random-start evaluation: racing/experiment/distill/pipeline.py);
this script runs it once per training seed, then ``race eval`` on random starts
(an episode seed set of its own), and times each command (wall clock and the CPU
time of the child processes: the machine may be shared, and CPU time does not
grow with the load) with the load average around it; prints one JSON object
(also written to ``OUT/pipeline_bench.json``) with each run's phases from its
run.json::

    race train --preset PRESET --out OUT/seedS --seed S
    race eval OUT/seedS --episodes 60 --random-start --seed 30000
    race eval OUT/seedS --episodes 60 --random-start --seed 30000 --set env.camera.renderer=tiny

    .venv/bin/python -m benchmarks.camera_pipeline --out runs/s1cam_bench --seeds 0 1 2
    .venv/bin/python -m benchmarks.camera_pipeline --preset stage2_camera --episodes 20 --out runs/s2cam_bench
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]


def run(cmd: list[str], stdout: Path | None = None) -> dict[str, Any]:
    """Run ``cmd``; its wall clock, children's CPU seconds and load averages."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    with stdout.open("w") if stdout else open(os.devnull, "w") as out:
        rc = subprocess.run(cmd, cwd=REPO, stdout=out, stderr=subprocess.STDOUT).returncode
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if rc != 0:
        raise SystemExit(f"failed ({rc}): {' '.join(cmd)}")
    return {
        "command": " ".join(cmd),
        "wall_s": round(wall, 1),
        "cpu_s": round(cpu, 1),
        "load_average_1min": [round(load0, 2), round(os.getloadavg()[0], 2)],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="stage1_camera", help="the camera preset to time")
    parser.add_argument("--out", type=Path, default=Path("runs/s1cam_bench"))
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--episodes", type=int, default=60)
    parser.add_argument("--eval-seed", type=int, default=30_000,
                        help="the benchmark's episode seeds (not the preset's eval.seed)")  # fmt: skip
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="KEY=VALUE", help="passed to race train (e.g. a smoke budget)")  # fmt: skip
    args = parser.parse_args()
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    race = [sys.executable, "-m", "racing.experiment.cli"]
    sets = [x for o in args.overrides for x in ("--set", o)]
    runs: dict[str, Any] = {}
    for seed in args.seeds:
        run_dir = out / f"seed{seed}"
        train = run([*race, "train", "--preset", args.preset, "--out", str(run_dir),
                     "--seed", str(seed), "--no-progress", "--overwrite", *sets],
                    out / f"seed{seed}_train.log")  # fmt: skip
        eval_json = out / f"seed{seed}_eval.json"
        ev = run([*race, "eval", str(run_dir), "--episodes", str(args.episodes), "--random-start",
                  "--seed", str(args.eval_seed), "--json", str(eval_json)],
                 out / f"seed{seed}_eval.log")  # fmt: skip
        # The same episodes through PyBullet's TinyRenderer: does the student transfer?
        tiny_json = out / f"seed{seed}_eval_tiny.json"
        ev_tiny = run([*race, "eval", str(run_dir), "--episodes", str(args.episodes),
                       "--random-start", "--seed", str(args.eval_seed), "--json", str(tiny_json),
                       "--set", "env.camera.renderer=tiny"],
                      out / f"seed{seed}_eval_tiny.log")  # fmt: skip
        record = json.loads((run_dir / "run.json").read_text())
        runs[str(seed)] = {
            "train": train,
            "phases": record.get("phases", {}),  # a pipeline preset's teacher / student / eval
            "eval": ev,
            "eval_summary": json.loads(eval_json.read_text())["summary"],  # one entry per car
            "eval_tiny": ev_tiny,
            "eval_tiny_summary": json.loads(tiny_json.read_text())["summary"],
        }
    text = json.dumps({"runs": runs}, indent=2)
    (out / "pipeline_bench.json").write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
