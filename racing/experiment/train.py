"""Training runs: a preset's envs and learner, a run directory, logging, stop and resume.

A run directory (``runs/<name>`` by default) holds::

    config.toml            the resolved preset (itself a valid preset file)
    metrics.csv            one row per log interval and per evaluation
    checkpoints/last.pt    the latest checkpoint (atomic writes)
    checkpoints/best.pt    the policy of the best evaluation so far (`race eval RUN --best`)
    learning_curve.png     training return / completion % and evaluation completion %
    run.json               status (finished | interrupted), steps, wall-clock, last evaluation
    tensorboard/           TensorBoard event files (tensorboard --logdir runs/)

:func:`train_run` drives :func:`robust_marl.common.training.train` with a progress
bar, periodic evaluation and checkpoints. SIGINT or SIGTERM ends the current
rollout, saves a checkpoint and returns; ``resume=True`` continues from the
run's checkpoint to its budget.
"""

from __future__ import annotations

import json
import signal
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from racing.experiment.callbacks import GracefulStop, PeriodicEval, RunLogger
from racing.experiment.envs import (
    make_eval_env,
    make_train_env,
)
from racing.experiment.evaluate import EvalResult, run_evaluation
from racing.experiment.learners import build_learner
from racing.experiment.plots import plot_curve
from racing.experiment.presets import dump_toml
from racing.experiment.registry import LEARNERS
from racing.experiment.run_dir import (
    CsvLog,
    RunPaths,
    find_run,
    prepare_run_dir,
    tensorboard_writer,
)
from robust_marl.common.checkpoint import load_checkpoint
from robust_marl.common.training import (
    Callback,
    CheckpointCallback,
    train,
)

if TYPE_CHECKING:
    from racing.experiment.distributed import RaySettings


@dataclass
class TrainSummary:
    run_dir: Path
    status: str
    global_step: int
    seconds: float
    last_eval: dict[str, float]
    signum: int | None


def train_run(
    config: dict[str, Any],
    run_dir: Path,
    *,
    resume: bool = False,
    init_from: str | Path | None = None,
    overwrite: bool = False,
    progress: bool = True,
    say: Callable[[str], None] = print,
    ray: RaySettings | None = None,
) -> TrainSummary:
    """Train the learner of ``config`` into ``run_dir`` (see the module docstring);
    ``ray``: with its env steps on a Ray cluster (:mod:`racing.experiment.distributed`)."""
    run = RunPaths(run_dir)
    prepare_run_dir(run, resume, overwrite)
    entry = LEARNERS[config["learner"]["name"]]
    warm: Path | None = None
    if init_from is not None:
        warm = find_run(init_from)[1] if Path(init_from).is_dir() else Path(init_from)
        load_checkpoint(warm)  # a missing or corrupt file fails here, before any work
    run.config.write_text(dump_toml(config))
    episodes: list[dict[str, float]] = []
    env = make_train_env(config, episodes)
    eval_env = make_eval_env(config, training=True)
    started_ray = False
    learner: Any = None
    try:
        learner = build_learner(entry, config, env)
        start = 0
        if resume:
            learner.load(run.checkpoint)
            start = int(learner.global_step)
            say(f"resuming {run.root} from step {start:,}")
        elif warm is not None:
            loaded = entry.warm_start(learner, warm)
            say(f"warm start from {warm}: {', '.join(loaded)}")
        if ray is not None:
            from racing.experiment.distributed import connect, ray_learner

            started_ray = connect(ray)
            learner = ray_learner(config, learner, ray, episodes)
            say(f"ray: {len(learner.pool)} rollout workers")
        log = CsvLog(run.metrics, keep_until=start if resume else None)
        tb = tensorboard_writer(run.root)
        obs_kind = str(config["env"]["observation"])
        n_eval = int(config["train"]["eval_episodes"])
        seed = int(config["eval"]["seed"])

        def evaluate(lrn: Any) -> EvalResult:
            return run_evaluation(lrn, eval_env, n_eval, seed, obs_kind)

        stopper = GracefulStop()
        ev = PeriodicEval(
            evaluate, int(config["train"]["eval_every"]), log, stopper, tb, run.best_checkpoint
        )
        callbacks: list[Callback] = [
            stopper,
            RunLogger(int(config["train"]["log_every"]), log, episodes, tb, progress),
            ev,
            CheckpointCallback(run.checkpoint, int(config["train"]["checkpoint_every"])),
        ]
        t0 = time.perf_counter()
        with stopper:
            result = train(learner, env, int(config["train"]["total_steps"]), callbacks)
        seconds = time.perf_counter() - t0
        total = int(config["train"]["total_steps"])
        stopped = stopper.signum is not None and result.global_step < total
        status = "interrupted" if stopped else "finished"
        plot_curve(log.rows, run.curve, f"{config['name']} ({entry.name}, seed {config['seed']})")
        previous = json.loads(run.status.read_text()) if resume and run.status.is_file() else {}
        record = {
            "status": status,
            "global_step": result.global_step,
            "total_steps": int(config["train"]["total_steps"]),
            "seconds": round(float(previous.get("seconds", 0.0)) + seconds, 2),
            "seconds_this_session": round(seconds, 2),
            "last_eval": ev.last,
            "last_eval_step": ev.last_step,
            "best_eval": ev.best,
            "best_eval_step": ev.best_step,
            "best_checkpoint": str(run.best_checkpoint) if ev.best_step >= 0 else None,
            "checkpoint": str(run.checkpoint),
            "signal": signal.Signals(stopper.signum).name if stopped and stopper.signum else None,
        }
        run.status.write_text(json.dumps(record, indent=2) + "\n")
        if tb is not None:
            tb.close()
        signum = stopper.signum if stopped else None
        return TrainSummary(run.root, status, result.global_step, seconds, ev.last, signum)
    finally:
        if ray is not None:
            from racing.experiment.distributed import disconnect

            disconnect(learner, started_ray)
        env.close()
        eval_env.close()
