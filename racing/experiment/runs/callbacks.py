"""Training callbacks of a run: logging and the progress bar, periodic evaluation with
the best checkpoint, and a graceful stop on SIGINT / SIGTERM."""

from __future__ import annotations

import math
import signal
import time
from collections import deque
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np
from tqdm import tqdm

from racing.errors import StopRequested
from racing.experiment.runs.eval_episodes import EvalResult, eval_scalars, eval_score
from racing.experiment.runs.run_dir import BestEval, CsvLog
from robust_marl.common.training import (
    Callback,
    StepReport,
    TrainContext,
)


@dataclass(eq=False)
class RunLogger(Callback):
    """Progress bar (steps, episodes, mean return, completion %, steps/s, ETA) and
    metrics rows every ``every`` steps."""

    every: int
    log: CsvLog
    episodes: list[dict[str, float]]
    tb: Any = None
    progress: bool = True
    bar: tqdm[Any] | None = field(default=None, init=False)
    count: int = field(default=0, init=False)
    recent: deque[dict[str, float]] = field(default_factory=lambda: deque(maxlen=20), init=False)
    _sums: dict[str, float] = field(default_factory=dict, init=False)
    _n: dict[str, int] = field(default_factory=dict, init=False)
    _window: list[dict[str, float]] = field(default_factory=list, init=False)
    _t0: float = field(default_factory=time.perf_counter, init=False)
    _step0: int = field(default=0, init=False)
    #: The step of the last report: a rollout's progress counts from it.
    _base: int = field(default=0, init=False)
    _postfix: dict[str, Any] = field(default_factory=dict, init=False)

    def on_start(self, ctx: TrainContext) -> None:
        """Open the progress bar and start the clock for steps per second (from a resumed step)."""
        self._t0 = time.perf_counter()
        self._step0 = self._base = ctx.step
        self.bar = tqdm(
            total=ctx.total_steps,
            initial=ctx.step,
            unit="step",
            disable=not self.progress,
            mininterval=0.5,
            dynamic_ncols=True,
        )

    def on_report(self, ctx: TrainContext, report: StepReport) -> None:
        """Accumulate the learner's metrics and finished episodes; a CSV row every ``every``."""
        for k, v in report.metrics.items():
            if math.isfinite(v):
                self._sums[k] = self._sums.get(k, 0.0) + v
                self._n[k] = self._n.get(k, 0) + 1
        new, self.episodes[:] = list(self.episodes), []
        self.count += len(new)
        self.recent.extend(new)
        self._window.extend(new)
        self._base = ctx.step
        if self.bar is not None:
            self._move_to(ctx.step)
            self._postfix.pop("update", None)
            if self.recent:
                self._postfix.update(
                    ep=self.count,
                    ret=f"{np.mean([e['return'] for e in self.recent]):.1f}",
                    done=f"{np.mean([e['completion_pct'] for e in self.recent]):.0f}%",
                )
            self.bar.set_postfix(self._postfix, refresh=False)
        if ctx.step // self.every > (ctx.step - report.steps) // self.every:
            self.flush(ctx)

    def on_progress(self, ctx: TrainContext, phase: str, done: int, total: int) -> None:
        """Within a long rollout and update: the bar at the last report's step plus the
        rollout's steps so far, and ``update k/n`` once the update runs."""
        if self.bar is None:
            return
        if phase == "collect":
            self._move_to(self._base + done)
        else:
            self._postfix["update"] = f"{done}/{total}"
            self.bar.set_postfix(self._postfix, refresh=False)
            # The bar does not move during an update: redraw it, at most every mininterval.
            if not self.bar.disable and time.time() - self.bar.last_print_t >= self.bar.mininterval:
                self.bar.refresh()

    def _move_to(self, step: int) -> None:
        """Move the bar forward to ``step`` (it never moves back)."""
        assert self.bar is not None
        if step > self.bar.n:
            self.bar.update(step - self.bar.n)

    def flush(self, ctx: TrainContext) -> None:
        """Write one row: metric and episode means since the last row, and steps per second."""
        row: dict[str, float] = {"global_step": float(ctx.step), "time": ctx.elapsed}
        row.update({k: self._sums[k] / self._n[k] for k in sorted(self._sums)})
        if self._window:
            for key in ("return", "completion_pct", "lap_complete", "crashes", "offtrack"):
                row[f"train/{key}"] = float(np.mean([e[key] for e in self._window]))
            row["train/episodes"] = float(self.count)
        row["train/steps_per_s"] = (ctx.step - self._step0) / max(
            time.perf_counter() - self._t0, 1e-9
        )
        self._sums, self._n, self._window = {}, {}, []
        self.log.write(row)
        if self.tb is not None:
            for k, v in row.items():
                if k not in ("global_step", "time"):
                    self.tb.add_scalar(k, v, int(ctx.step))

    def on_end(self, ctx: TrainContext) -> None:
        """Write what is left since the last row and close the progress bar."""
        if self._n or self._window:
            self.flush(ctx)
        if self.bar is not None:
            self.bar.close()


@dataclass(eq=False)
class PeriodicEval(Callback):
    """Evaluates every ``every`` steps and at the end (not after a stop signal); keeps
    the best evaluated policy in ``best_path``.

    ``record`` (a resumed run's best evaluation) is the score to beat: ``best_path`` is
    replaced only by a better evaluation, and ``on_best`` writes the record after it (so
    a kill between the two leaves a record older than the file, which the resume
    notices). ``last_step``: the step of the run's last logged evaluation, so that a
    resumed run does not evaluate that step twice.
    """

    evaluate: Callable[[Any], EvalResult]
    every: int
    log: CsvLog
    stopper: GracefulStop
    tb: Any = None
    best_path: Path | None = None
    record: BestEval | None = None
    on_best: Callable[[BestEval], None] | None = None
    last_step: int = -1
    last: dict[str, float] = field(default_factory=dict, init=False)

    @property
    def best(self) -> dict[str, float]:
        return self.record.scalars if self.record is not None else {}

    @property
    def best_step(self) -> int:
        return self.record.step if self.record is not None else -1

    def run(self, ctx: TrainContext) -> None:
        """Evaluate now; log the scalars and keep the best-scoring checkpoint so far."""
        result = self.evaluate(ctx.learner)
        scalars = eval_scalars(result)
        self.last = scalars
        self.last_step = ctx.step
        score = eval_score(result)
        row = {"global_step": float(ctx.step), "time": ctx.elapsed}
        row.update({f"eval/{k}": v for k, v in scalars.items()})
        self.log.write(row)
        if self.record is None or score > self.record.score:
            # Off-policy learners can fall apart after learning to lap; keep the best.
            self.record = BestEval(tuple(score), scalars, ctx.step)
            if self.best_path is not None:
                ctx.learner.save(self.best_path, include_buffer=False)
            if self.on_best is not None:
                self.on_best(self.record)
        if self.tb is not None:
            for k, v in scalars.items():
                self.tb.add_scalar(f"eval/{k}", v, int(ctx.step))
        tqdm.write(
            f"eval @ {ctx.step:,} steps: completion {scalars['completion_pct']:.1f}%, "
            f"laps {scalars['laps_completed_pct']:.0f}%, crashes {scalars['crashes']:.0f}, "
            f"off-track {scalars['offtrack']:.0f}"
        )

    def on_report(self, ctx: TrainContext, report: StepReport) -> None:
        """Evaluate when this report crossed a multiple of ``every`` steps."""
        if self.every > 0 and ctx.step // self.every > (ctx.step - report.steps) // self.every:
            self.run(ctx)

    def on_end(self, ctx: TrainContext) -> None:
        """A final evaluation, unless a signal stopped the run or this step was just evaluated."""
        if self.stopper.signum is None and self.last_step != ctx.step:
            self.run(ctx)


class GracefulStop(Callback):
    """SIGINT / SIGTERM stop the run within one env step (then the checkpoint callback
    saves); a second signal interrupts at once.

    The first signal sets ``signum``. Inside :meth:`interruptible` (an env step, an
    evaluation: code that changes no learner state) it raises
    :class:`~racing.errors.StopRequested` at once, so a slow reward function cannot
    hold the stop for a whole rollout; elsewhere (an update, a checkpoint write) the
    loop stops after the step. ``discard`` (the training envs' episode sink) is
    cleared when a step was dropped: its episodes belong to no counted step.
    """

    def __init__(self, discard: list[Any] | None = None) -> None:
        self.signum: int | None = None
        self.discard = discard
        self._old: dict[int, Any] = {}
        self._inside = 0

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.signum is not None:
            raise KeyboardInterrupt
        self.signum = signum
        tqdm.write(
            f"{signal.Signals(signum).name}: stopping within this step and saving a checkpoint "
            "(again to abort)"
        )
        if self._inside:
            raise StopRequested(signum)

    @contextmanager
    def interruptible(self) -> Iterator[None]:
        """A stretch of code a stop signal may cut short (raising StopRequested)."""
        if self.signum is not None:
            raise StopRequested(self.signum)
        self._inside += 1
        try:
            yield
        finally:
            self._inside -= 1

    def __enter__(self) -> GracefulStop:
        for s in (signal.SIGINT, signal.SIGTERM):
            self._old[s] = signal.signal(s, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for s, old in self._old.items():
            signal.signal(s, old)

    def on_report(self, ctx: TrainContext, report: StepReport) -> None:
        """Ask the training loop to stop once a signal has arrived (it saves before exiting)."""
        if self.signum is not None:
            ctx.stop = True

    def on_end(self, ctx: TrainContext) -> None:
        if ctx.interrupted is not None and self.discard is not None:
            self.discard.clear()
