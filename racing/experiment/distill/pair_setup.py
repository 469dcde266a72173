"""What the DAgger loop hands to a distillation pair's setup, and what it gets back:
the same for a single-car pair and a multi-car one."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from racing.experiment.config.learner_registry import LearnerEntry
from racing.experiment.runs.run_dir import warm_start_checkpoint
from robust_marl.algos.distill import DAggerConfig, Regressor, Teacher


@dataclass(frozen=True)
class PairInputs:
    """A pair's setup takes: ``config``, the student run's resolved config;
    ``teacher_config`` and ``teacher_checkpoint``, the teacher run's; ``dagger``, the
    DAgger settings; ``episodes``, the list the student race's finished episodes go
    to; ``init_from``, a student run or checkpoint to continue from (None: the
    student starts from its own fresh networks and what it takes from the teacher)."""

    config: Mapping[str, Any]
    teacher_config: Mapping[str, Any]
    teacher_checkpoint: Path
    dagger: DAggerConfig
    episodes: list[dict[str, float]]
    init_from: str | Path | None = None

    def warm_start(self, entry: LearnerEntry, student: Any, copied: list[str]) -> list[str]:
        """With ``init_from``, load that student's networks into ``student`` and say so;
        without, ``copied`` (what the student took from the teacher) unchanged."""
        if self.init_from is None:
            return copied
        warm = warm_start_checkpoint(self.init_from)
        entry.warm_start(student, warm)
        return [f"network from {warm}"]


@dataclass
class DistillSetup:
    """What the DAgger loop (:func:`~racing.experiment.distill.student_run.distill_run`)
    needs for one pair, single-car or multi-car.

    ``env``: the vector env DAgger drives (the student's race, observation "camera_state");
    ``teacher``: observations -> unit actions; ``student``: the learner saved as the
    student run; ``streams_per_step``: DAgger rows per step of the student's own
    step count (1 for PPO, which counts every sub-env's steps; the number of cars
    for a multi-agent learner, which counts joint steps); ``before_save``: run
    before each checkpoint.
    """

    env: Any
    eval_env: Any
    teacher: Teacher
    regressor: Regressor
    student: Any
    teacher_step: int
    copied: list[str]
    streams_per_step: int = 1
    before_save: Callable[[], None] = field(default=lambda: None)

    def close(self) -> None:
        """Close both envs."""
        self.env.close()
        self.eval_env.close()
