"""The shape both kinds of distillation pair hand to the DAgger loop."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from robust_marl.algos.distill import Regressor, Teacher


@dataclass
class DistillSetup:
    """What the DAgger loop (:func:`~racing.experiment.distill.student_run.distill_run`)
    needs for one kind of pair.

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
