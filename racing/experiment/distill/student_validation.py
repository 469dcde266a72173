"""Which DAgger round is the student: validations on random starts of their own.

A DAgger round's student is fitted to more data than the round before it, yet it is
not always the better driver, and the few episodes of a run's periodic evaluation
(three at stage 1) cannot tell the rounds apart: most of them lap all three
(docs/results/stage1_student_crashes.md).
With ``distill.check_episodes = n`` every round from ``distill.check_from`` on
drives the same ``n`` random starts (episode seeds from ``distill.check_seed``;
the same starts for every round, so two rounds are compared on equal terms), and
the run's student is the round whose validation ranks best
(:func:`~racing.experiment.distill.teacher_validation.validation_rank`: wins when
racing bots, then laps, fewest crashes, completion; a tie goes to the later
round, fitted to more of its own states). The seeds never meet the final
evaluation's, so the starts that chose the round do not score it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from racing.experiment.distill.teacher_validation import validation_rank, validation_scalars
from racing.experiment.runs.eval_episodes import run_evaluation


@dataclass
class StudentValidation:
    """Validates DAgger rounds from ``from_round`` on ``episodes`` random starts of
    ``seed``; :attr:`best_round` is the round chosen so far (None: none validated)."""

    episodes: int
    seed: int
    from_round: int = 0
    checks: list[dict[str, Any]] = field(default_factory=list)

    @classmethod
    def from_table(cls, table: Mapping[str, Any]) -> StudentValidation | None:
        """The validations a ``[distill]`` table asks for (None: ``check_episodes = 0``)."""
        if not int(table.get("check_episodes", 0)):
            return None
        return cls(int(table["check_episodes"]), int(table["check_seed"]),
                   int(table["check_from"]))  # fmt: skip

    def due(self, round_index: int) -> bool:
        """Whether round ``round_index`` (from 0) is validated."""
        return round_index >= self.from_round

    def check(self, learner: Any, env: Any, observation: str, round_index: int, step: int) -> bool:
        """Validate ``learner`` (round ``round_index``, at ``step`` env steps) on ``env``;
        True when it ranks at least as well as every round validated before it."""
        result = run_evaluation(learner, env, self.episodes, self.seed, observation)
        scalars = validation_scalars(result)
        best = self.checks[self.best_index]["rank"] if self.checks else None
        rank = list(validation_rank(scalars))
        self.checks.append({"round": round_index, "step": step, "seed": self.seed,
                            "rank": rank, **scalars})  # fmt: skip
        return best is None or rank >= best

    @property
    def best_index(self) -> int:
        """Index in :attr:`checks` of the best validation (the later one of a tie)."""
        return max(range(len(self.checks)), key=lambda i: (self.checks[i]["rank"], i))

    @property
    def best_round(self) -> int | None:
        """The round the validations chose."""
        return int(self.checks[self.best_index]["round"]) if self.checks else None

    def record(self) -> dict[str, Any]:
        """What run.json keeps: the settings, every round's validation, the round chosen."""
        return {
            "episodes": self.episodes,
            "seed": self.seed,
            "from_round": self.from_round,
            "chosen_round": self.best_round,
            "rounds": [{k: v for k, v in c.items() if k != "rank"} for c in self.checks],
        }
