"""Camera students of the arena experiment's policies, scored in every arena.

The arena experiment (``experiments/robust_experiment.py``) trains its cars on the
state vector. A car on a real track drives from its camera, so the question
carries over: does a camera student of the robust cars keep their worst case
over the arenas? For each chosen (method, seed) job this tool

1. writes the job's ``config.toml`` beside its checkpoint (the resolved preset
   the job trained with: ``stage3_multicar_robust`` for the robust learner,
   ``stage3_multicar_maddpg`` with the robust preset's env for the MADDPGs, the
   arena's reward for an arena MADDPG, the experiment's episode length and
   widths), so ``race distill`` can read the job as a teacher;
2. runs ``race distill --teacher JOB/CKPT`` (DAgger, one camera student per car,
   the default MAPPO student) into ``OUT/<method>_s<seed>``;
3. scores the student's best checkpoint exactly as the experiment scores its
   state policies (:func:`robust_marl.robust.robust_scores.robust_evaluate` over the
   robust preset's hull: every arena, the worst fixed arena, the exact
   state-wise worst, a trained nature; the same evaluation seeds and start poses), and writes
   ``OUT/results.json`` with the teacher's own scores beside the student's.

    python -m experiments.arena_camera_students runs/arena_select --seeds 0 1 \
        --methods maddpg robust --steps 16384 --iterations 4 --out runs/arena_camera

Run again with the same ``--out`` to skip the students already scored.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path
from types import ModuleType
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np
import torch

from experiments import robust_experiment
from racing.envs.stages import make_parallel_env
from racing.experiment.cli.main import main as race_main
from racing.experiment.config.presets import dump_toml, load_preset
from racing.experiment.runs.env_factory import env_spec, make_eval_env
from racing.experiment.runs.eval_episodes import _policy_obs
from racing.experiment.runs.learner_factory import restore_learner
from racing.experiment.runs.run_dir import find_run
from racing.sim.quiet import quiet_native_output


class CameraView:
    """A learner acting on the part of each car's observation it was trained on."""

    def __init__(self, learner: Any, observation: str) -> None:
        self.learner = learner
        self.observation = observation

    def act(self, obs: dict[str, Any], explore: bool = False) -> dict[str, np.ndarray]:
        return dict(
            self.learner.act({a: _policy_obs(o, self.observation) for a, o in obs.items()}, explore)
        )


def teacher_config(rx: ModuleType, s: Any, method: str) -> dict[str, Any]:
    """The resolved preset a job of the experiment trained with."""
    env = rx.env_options(s, method)
    hidden = [s.hidden, s.hidden]
    sets = [
        f"env.max_steps={s.episode_steps}",
        f"learner.actor_hidden={hidden}",
        f"learner.critic_hidden={hidden}",
        f"learner.batch_size={s.batch_size}",
        f"learner.learning_starts={s.learning_starts}",
    ]
    if method == "robust":
        config = load_preset("stage3_multicar_robust", sets)
    else:
        # The MADDPGs trained with the robust preset's learner table minus its reward model.
        config = load_preset("stage3_multicar_maddpg", sets)
        robust_learner = s.preset["learner"]
        for key in ("actor_lr", "critic_lr", "noise_std", "gamma", "tau", "critic_input"):
            config["learner"][key] = robust_learner[key]
    config["env"]["reward"] = dict(env["reward"])
    config["name"] = f"arena_{method}"
    config["description"] = (
        f"the arena experiment's {method} job (experiments/robust_experiment.py)"
    )
    return config


def student_job(
    rx: ModuleType, s: Any, method: str, seed: int, args: argparse.Namespace, out: Path
) -> dict[str, Any]:
    job = rx.job_dir(s.out, method, seed)
    ckpt = job / rx.checkpoint_name(s)
    (job / "config.toml").write_text(dump_toml(teacher_config(rx, s, method)))
    student_dir = out / f"{method}_s{seed}"
    t0 = time.perf_counter()
    code = race_main(
        [
            "distill", "--teacher", str(ckpt), "--out", str(student_dir), "--overwrite",
            "--steps", str(args.steps), "--iterations", str(args.iterations),
            "--updates-per-sample", str(args.updates_per_sample),
            "--batch-size", str(args.distill_batch_size), "--seed", str(seed),
        ]
    )  # fmt: skip
    if code != 0:
        raise SystemExit(f"race distill failed for {method} seed {seed} (exit {code})")
    distill_s = time.perf_counter() - t0
    cfg_path, student_ckpt = find_run(student_dir, best=True)
    config = load_preset(cfg_path)
    env = make_eval_env(config)
    try:
        learner = restore_learner(config, student_ckpt, env)
    finally:
        env.close()
    torch.set_num_threads(1)
    view = CameraView(learner, str(config["env"]["observation"]))
    # The student's race (its camera, the teacher's cars and reward) for as long as
    # the experiment's episodes, from the same starts as the teacher's evaluation.
    stage, opts = env_spec(config, evaluation=True)
    opts["max_steps"] = s.episode_steps
    opts["random_start"] = s.random_start
    with quiet_native_output():
        cam_env = make_parallel_env(stage, **opts)
    t1 = time.perf_counter()
    result = rx.evaluate(view, s, seed, None, nature=s.nature_episodes > 0, env=cam_env)
    result["eval_seed"] = result.pop("seed")
    result.update(
        method=method, seed=seed, student=str(student_ckpt), teacher=str(ckpt),
        distill_seconds=distill_s, eval_seconds=time.perf_counter() - t1,
        student_step=int(learner.global_step),
    )  # fmt: skip
    return result


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("experiment", help="an arena experiment's --out directory")
    p.add_argument("--methods", nargs="+", default=["maddpg", "robust"])
    p.add_argument("--seeds", nargs="+", type=int, default=[0])
    p.add_argument("--steps", type=int, default=16_384, help="DAgger car-steps")
    p.add_argument("--iterations", type=int, default=4)
    p.add_argument("--updates-per-sample", type=int, default=16)
    p.add_argument("--distill-batch-size", type=int, default=128)
    p.add_argument("--out", default=None)
    args = p.parse_args()
    rx = robust_experiment
    exp = Path(args.experiment)
    settings_path = exp / "settings.json"
    if not settings_path.is_file():
        raise SystemExit(f"{exp}: no settings.json (run experiments/robust_experiment.py first)")
    meta = json.loads(settings_path.read_text())
    st = dict(meta["settings"], out=str(exp))
    # An experiment whose settings do not name random_start evaluated from the fixed grid.
    st.setdefault("random_start", False)
    s = rx.Settings(meta["preset"], **st)
    out = Path(args.out or exp / "camera_students")
    out.mkdir(parents=True, exist_ok=True)
    results = []
    for seed in args.seeds:
        for method in args.methods:
            if not (rx.job_dir(exp, method, seed) / "result.json").is_file():
                raise SystemExit(f"{exp}: job {method} seed {seed} has not finished")
            path = out / f"{method}_s{seed}" / "arena_result.json"
            if path.is_file():
                results.append(json.loads(path.read_text()))
                continue
            r = student_job(rx, s, method, seed, args, out)
            path.write_text(json.dumps(r, indent=1))
            results.append(r)
            print(f"done {method} seed {seed}", flush=True)
    labels = rx.labels_for(s, nature=s.nature_episodes > 0)
    rows = []
    for r in results:
        teacher = json.loads((rx.job_dir(exp, r["method"], r["seed"]) / "result.json").read_text())
        rows.append(
            {
                "method": r["method"],
                "seed": r["seed"],
                "student": {k: rx.per_seed(r, k) for k in labels},
                "teacher": {k: rx.per_seed(teacher, k) for k in labels},
                "distill_seconds": r["distill_seconds"],
            }
        )
    (out / "results.json").write_text(json.dumps({"rows": rows, "labels": labels}, indent=1))
    for row in rows:
        print(row["method"], row["seed"])
        for k, name in labels.items():
            print(
                f"  {name:28s} teacher {row['teacher'][k]:8.2f}  student {row['student'][k]:8.2f}"
            )


if __name__ == "__main__":
    main()
