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
import math
import signal
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from racing.errors import RacingError, StopRequested
from racing.experiment.config.learner_registry import LEARNERS
from racing.experiment.config.presets import dump_toml
from racing.experiment.runs.callbacks import GracefulStop, PeriodicEval, RunLogger
from racing.experiment.runs.env_factory import (
    make_eval_env,
    make_train_env,
    reward_label,
)
from racing.experiment.runs.eval_episodes import (
    EvalResult,
    eval_scalars,
    eval_score,
    run_evaluation,
)
from racing.experiment.runs.learner_factory import build_learner
from racing.experiment.runs.plots import plot_curve
from racing.experiment.runs.run_dir import (
    BestEval,
    CsvLog,
    RunLock,
    RunPaths,
    RunStart,
    check_run_dir,
    check_warm_start_observation,
    check_writable_path,
    checkpoint_step,
    read_best,
    recover_aside,
    tensorboard_writer,
    tidy_checkpoints,
    warm_start_checkpoint,
    write_best,
    write_text,
)
from racing.experiment.runs.setup_progress import SetupProgress
from robust_marl.common.checkpoint import load_checkpoint
from robust_marl.common.training import (
    Callback,
    CheckpointCallback,
    StepReport,
    TrainContext,
    train,
)

if TYPE_CHECKING:
    from racing.experiment.runs.ray_launch import RaySettings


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
    setup: SetupProgress | None = None,
    callbacks: Sequence[Callback] = (),
) -> TrainSummary:
    """Train the learner of ``config`` into ``run_dir`` (see the module docstring);
    ``ray``: with its env steps on a Ray cluster (:mod:`racing.experiment.runs.ray_launch`);
    without it, ``train.rollout_workers`` > 0 puts them in that many forked processes;
    ``callbacks``: more of them, after the run's own (its checkpoint is saved first), one
    of which may stop the run early (a stopped run is finished at the step it reached).

    Everything that can be checked is checked before the directory changes: the
    ``--out`` path, the run there, the warm-start checkpoint, the envs (track,
    reward file, camera) and the learner. The run directory is locked
    (:class:`RunLock`) for the whole session. The start itself (:class:`RunStart`)
    writes the config and a first checkpoint at the starting step, and is committed
    only when the first training step is through (the first reset and reward calls):
    if it fails before, the directory is left as it was (an overwritten run is put
    back, a new directory removed). ``setup``: the bar that names each step before
    training (:mod:`racing.experiment.runs.setup_progress`); closed when training starts.
    """
    if setup is None:
        setup = SetupProgress(enabled=False)
    say = setup.say(say)
    run = RunPaths(run_dir)
    if resume and overwrite:
        raise RacingError("--resume and --overwrite contradict each other: give one")
    check_writable_path(run.root, "--out", is_dir=True)
    with RunLock(run.root):  # one writer at a time; released however the process ends
        recover_aside(run, say)
        check_run_dir(run, resume, overwrite)
        entry = LEARNERS[config["learner"]["name"]]
        warm: Path | None = None
        if init_from is not None:
            warm = warm_start_checkpoint(init_from)
            check_warm_start_observation(init_from, config)
            load_checkpoint(warm)  # a missing or corrupt file fails here, before any work
        config_text = dump_toml(config)
        workers = int(config["train"].get("rollout_workers", 0))
        if ray is None and workers:
            from racing.experiment.runs.ray_launch import RaySettings

            ray = RaySettings(workers=workers, local=True)
        episodes: list[dict[str, float]] = []
        stopper = GracefulStop(discard=episodes)
        # From here a signal stops cleanly: before training nothing is kept (a start in
        # progress is undone), during training the run stops within a step and saves.
        with stopper:
            return _session(config, run, resume, warm, entry, config_text, episodes, stopper,
                            progress, say, ray, setup, callbacks)  # fmt: skip


class _CommitAfterFirstStep(Callback):
    """Commits the run's start (:class:`RunStart`) once the first training step is
    through: the first reset and reward calls, where a bad reward, track or box
    placement first fails, are behind it, so an overwritten run is no longer needed."""

    def __init__(self, begun: RunStart) -> None:
        self.begun = begun

    def on_report(self, ctx: TrainContext, report: StepReport) -> None:
        self.begun.commit()


class _FiniteLosses(Callback):
    """Stops the run in one line when a loss is not finite (the nets would fill with
    NaN): the checkpoint on disk, from before, is the last good one."""

    def __init__(self, reward: str) -> None:
        self.reward = reward

    def on_report(self, ctx: TrainContext, report: StepReport) -> None:
        bad = {k: v for k, v in report.metrics.items() if k.startswith("losses/")
               and not math.isfinite(v)}  # fmt: skip
        if bad:
            key = sorted(bad)[0]
            raise RacingError(
                f"step {ctx.step:,}: {key} is {bad[key]} ({self.reward}); training stopped, "
                "the last checkpoint saved before it is kept"
            )


def _session(
    config: dict[str, Any],
    run: RunPaths,
    resume: bool,
    warm: Path | None,
    entry: Any,
    config_text: str,
    episodes: list[dict[str, float]],
    stopper: GracefulStop,
    progress: bool,
    say: Callable[[str], None],
    ray: RaySettings | None,
    setup: SetupProgress,
    extra: Sequence[Callback],
) -> TrainSummary:
    """The part of :func:`train_run` under the stop-signal handlers."""
    setup.step("building the training envs")
    with stopper.interruptible():  # building envs can take long: a signal ends it
        env = make_train_env(config, episodes, guard=stopper.interruptible)
    setup.step("building the evaluation env")
    try:
        with stopper.interruptible():
            eval_env = make_eval_env(config, training=True)
    except BaseException:
        env.close()
        raise
    started_ray = False
    learner: Any = None
    try:
        setup.step("building the learner")
        with stopper.interruptible():
            learner = build_learner(entry, config, env)
        obs_kind = str(config["env"]["observation"])
        n_eval = int(config["train"]["eval_episodes"])
        seed = int(config["eval"]["seed"])

        def evaluate(lrn: Any) -> EvalResult:
            with stopper.interruptible():
                return run_evaluation(lrn, eval_env, n_eval, seed, obs_kind)

        start = 0
        best: BestEval | None = None
        if resume:
            removed = tidy_checkpoints(run)
            if removed:
                say(f"removed {len(removed)} temporary file(s) an interrupted write left")
            setup.step("loading the checkpoint")
            with stopper.interruptible():
                best = _resumed_best(run, learner, evaluate, say)
                learner.load(run.checkpoint)
            start = int(learner.global_step)
            say(f"resuming {run.root} from step {start:,}")
        elif warm is not None:
            with stopper.interruptible():
                loaded = entry.warm_start(learner, warm)
            say(f"warm start from {warm}: {', '.join(loaded)}")
        if ray is not None:
            from racing.experiment.runs.ray_launch import connect, ray_learner

            started_ray = connect(ray)
            learner = ray_learner(config, learner, ray, episodes)
            if ray.local:
                say(f"{len(learner.pool)} rollout workers in processes of their own")
            else:
                nodes = len(set(learner.pool.nodes()))
                say(f"ray: {len(learner.pool)} rollout workers on {nodes} "
                    f"node{'s' * (nodes > 1)}")  # fmt: skip
        with RunStart(run, resume) as begun:
            write_text(run.config, config_text)
            if not resume:
                setup.step("writing the first checkpoint")
                # The first checkpoint, at the starting step: a signal during the first
                # step leaves a resumable run (unless it replaces one, see below).
                learner.save(run.checkpoint)
            log = CsvLog(run.metrics, keep_until=start if resume else None)
            if log.damaged is not None:
                say(
                    f"{run.metrics}: {log.dropped} unreadable row(s) dropped, "
                    f"{len(log.rows)} kept (the file as it was: {log.damaged})"
                )
            tb = tensorboard_writer(run.root)
            try:
                ev = PeriodicEval(
                    evaluate,
                    int(config["train"]["eval_every"]),
                    log,
                    stopper,
                    tb,
                    run.best_checkpoint,
                    record=best,
                    on_best=lambda b: write_best(run, b),
                    last_step=log.last_step("eval/"),
                )
                run_callbacks: list[Callback] = [
                    stopper,
                    _FiniteLosses(reward_label(config)),
                    _CommitAfterFirstStep(begun),
                    RunLogger(int(config["train"]["log_every"]), log, episodes, tb, progress),
                    ev,
                    CheckpointCallback(run.checkpoint, int(config["train"]["checkpoint_every"])),
                    *extra,
                ]
                setup.close()  # the training bar takes over
                t0 = time.perf_counter()
                result = train(
                    learner,
                    env,
                    int(config["train"]["total_steps"]),
                    run_callbacks,
                    interrupts=(StopRequested,),
                    should_stop=lambda: stopper.signum is not None,
                    setup_guard=stopper.interruptible,
                )
            finally:
                tb.close()
            if begun.replacing:
                # Stopped by a signal before the first step was through: the run it was
                # to replace is put back, as if this start had not happened.
                begun.undo()
                raise StopRequested(stopper.signum or signal.SIGTERM)
            begun.commit()
        seconds = time.perf_counter() - t0
        total = int(config["train"]["total_steps"])
        stopped = stopper.signum is not None and (result.global_step < total or result.mid_update)
        status = "interrupted" if stopped else "finished"
        # Stopped mid-update, the learner was not saved: the checkpoint on disk is the
        # last complete one, and its step is where a resume continues.
        saved_step = checkpoint_step(run.checkpoint) if stopped else None
        global_step = result.global_step if saved_step is None else saved_step
        # A stop signal asks to end now: drawing the curve (matplotlib, most of a second)
        # waits for the run that finishes; metrics.csv already holds every row.
        if not stopped:
            try:
                plot_curve(
                    log.rows, run.curve, f"{config['name']} ({entry.name}, seed {config['seed']})"
                )
            except OSError as exc:
                raise RacingError(f"{run.curve}: cannot write ({exc.strerror or exc})") from exc
        previous = _read_status(run) if resume else {}
        if resume and not previous:
            say(f"{run.status}: missing or unreadable; seconds count this session only")
        record = {
            "status": status,
            "global_step": global_step,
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
        write_text(run.status, json.dumps(record, indent=2) + "\n")
        signum = stopper.signum if stopped else None
        return TrainSummary(run.root, status, global_step, seconds, ev.last, signum)
    finally:
        if ray is not None:
            from racing.experiment.runs.ray_launch import disconnect

            disconnect(learner, started_ray)
        env.close()
        eval_env.close()


def _read_status(run: RunPaths) -> dict[str, Any]:
    try:
        data = json.loads(run.status.read_text())
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def _resumed_best(
    run: RunPaths, learner: Any, evaluate: Callable[[Any], EvalResult], say: Callable[[str], None]
) -> BestEval | None:
    """The best evaluation a resumed run has to beat.

    ``best.json`` is written after ``best.pt``; when its step is not the step stored
    in ``best.pt`` (a kill between the two writes, or a run from before the record
    existed), ``best.pt`` is evaluated again (evaluations are seeded, so this is
    the score it had). Call before loading the checkpoint to resume from.
    """
    if not run.best_checkpoint.is_file():
        return None
    best = read_best(run)
    step = checkpoint_step(run.best_checkpoint)
    if step is None:
        say(f"{run.best_checkpoint}: unreadable; a new best evaluation will replace it")
        return None
    if best is not None and best.step == step:
        return best
    learner.load(run.best_checkpoint)
    result = evaluate(learner)
    best = BestEval(tuple(eval_score(result)), eval_scalars(result), step)
    write_best(run, best)
    say(f"re-scored {run.best_checkpoint} (step {step:,}): its record was missing or unreadable")
    return best
