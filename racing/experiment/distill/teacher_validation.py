"""When a camera pipeline's teacher is ready: validations on random starts of their own.

Every ``teacher.check_every`` steps the teacher being trained drives
``teacher.check_episodes`` random-start episodes (validation ``k`` from episode seed
``teacher.check_seed + k * teacher.check_episodes``); once ``teacher.check_times``
validations in a row pass (:func:`validation_passed`), its policy at that step is
saved as ``validated.pt`` and training stops. Until then the policy of the best
validation so far (:func:`validation_rank`) is kept as ``best_validated.pt``: a
teacher whose validations never pass twice in a row (PPO's policy swings between
checks) is distilled from its best validated policy, chosen on 20 starts of its own
each, not on the few episodes of the run's periodic evaluation. The validations run inside the
teacher's one training session, on the live policy, so the envs, the learner and the
evaluation env are built once, not once per validation.

Each check is written to the pipeline's state (``pipeline.json``) as it is made, so a
resume after kill -9 knows them: a check made after the checkpoint it resumes from is
dropped (the bit-exact resume makes it again, alike), and one due at the very step it
resumes from is made before training goes on.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from racing.experiment.runs.env_factory import make_eval_env
from racing.experiment.runs.eval_episodes import EvalResult, eval_scalars, run_evaluation
from robust_marl.common.training import Callback, StepReport, TrainContext, crossed


def validation_seed(table: Mapping[str, Any], k: int) -> int:
    """The first episode seed of the teacher's validation ``k`` (from 0). Each validation
    plays starts of its own: "passed three times in a row" on one fixed set of 20 starts
    selects a teacher for those 20, and such a teacher lapped 52 of 60 other starts."""
    return int(table["check_seed"]) + k * int(table["check_episodes"])


def validation_passed(scalars: Mapping[str, Any], table: Mapping[str, Any]) -> bool:
    """Whether one teacher validation passes: laps on at least ``check_laps_pct`` percent
    of its random starts, at most ``check_crashes`` crashes and, in a race against bots,
    wins in at least ``check_wins_pct`` percent. The crash bound is its own rule because
    a student copies a teacher's near misses and hits what its teacher grazed: a teacher
    that laps 19 of 20 starts and crashes on the 20th is not ready. The wins bound is
    because a student wins less often than its teacher, never more: a teacher that laps
    behind the bots teaches a student to lap behind them."""
    laps_ok = float(scalars["laps_completed_pct"]) >= float(table["check_laps_pct"])
    wins_ok = float(scalars.get("win_rate_pct") or 0.0) >= float(table.get("check_wins_pct", 0.0))
    return laps_ok and wins_ok and float(scalars["crashes"]) <= int(table["check_crashes"])


def validation_scalars(result: EvalResult) -> dict[str, float]:
    """The numbers a validation is judged on. One car: its own. Several learner cars
    (stage 3): the weakest car's laps and completion, and every car's crashes and
    excursions added up, with no win rate (one of two learner cars always wins, so
    their mean win rate says nothing). A two-car teacher passes only when both cars
    lap, and a crash by either counts, since each car's student copies its own car."""
    scalars = eval_scalars(result)
    summary = result.summary()
    if len(summary) == 1:
        return scalars
    rows = list(summary.values())
    scalars.pop("win_rate_pct", None)
    for key in ("laps_completed_pct", "completion_pct"):
        scalars[key] = min(float(r[key]) for r in rows)
    for key in ("crashes", "offtrack"):
        scalars[key] = sum(float(r[key]) for r in rows)
    return scalars


def validation_rank(scalars: Mapping[str, Any]) -> tuple[float, float, float, float]:
    """How good a validation is (higher is better): wins (racing bots), laps, fewest
    crashes, completion."""
    return (
        float(scalars.get("win_rate_pct") or 0.0),
        float(scalars["laps_completed_pct"]),
        -float(scalars["crashes"]),
        float(scalars["completion_pct"]),
    )


class TeacherValidation(Callback):
    """Validates the teacher every ``table["check_every"]`` steps and at its budget;
    stops training once ``check_times`` validations in a row pass.

    ``checks``: the list of checks so far (kept in the pipeline's state, appended to
    here); ``save_state`` writes that state; ``validated``: where the passing policy
    is saved, ``best``: where the best validated policy is. After training,
    :attr:`passed_at` is the step of the validated policy (None: no run of passes, the
    budget was spent) and :attr:`best_step` that of the best validated one."""

    def __init__(
        self,
        t_config: Mapping[str, Any],
        table: Mapping[str, Any],
        checks: list[dict[str, Any]],
        save_state: Callable[[], None],
        validated: Path,
        best: Path,
        say: Callable[[str], None],
    ) -> None:
        self.config = {**t_config, "eval": {**t_config["eval"], "random_start": True}}
        self.table = table
        self.every = int(table["check_every"])
        self.need = int(table["check_times"])
        self.checks = checks
        self.save_state = save_state
        self.validated = Path(validated)
        self.best = Path(best)
        self.say = say
        self.passed_at: int | None = None
        self._saved_step: int | None = None
        self._env: Any = None

    def on_start(self, ctx: TrainContext) -> None:
        """Forget checks beyond the resumed step; make one due at it; stop if passed."""
        kept = [c for c in self.checks if int(c["step"]) <= ctx.step]
        if len(kept) != len(self.checks):
            self.checks[:] = kept
            self.save_state()
        due = ctx.step > 0 and (ctx.step % self.every == 0 or ctx.step >= ctx.total_steps)
        if due and not any(int(c["step"]) == ctx.step for c in self.checks):
            self._check(ctx)
        elif self._passed():
            self._accept(ctx)

    def on_report(self, ctx: TrainContext, report: StepReport) -> None:
        """Validate when this report crossed a multiple of ``check_every`` (or the budget)."""
        at_budget = ctx.step >= ctx.total_steps
        if crossed(ctx.step - report.steps, ctx.step, self.every) or at_budget:
            self._check(ctx)

    def on_end(self, ctx: TrainContext) -> None:
        """Close the validation env."""
        if self._env is not None:
            self._env.close()
            self._env = None

    @property
    def best_step(self) -> int | None:
        """The step of the best validation so far (the later one of a tie)."""
        if not self.checks:
            return None
        ranked = max(enumerate(self.checks), key=lambda ic: (validation_rank(ic[1]), ic[0]))
        return int(ranked[1]["step"])

    def _streak(self) -> int:
        """Passes in a row at the end of the checks so far (at most ``check_times``)."""
        n = 0
        for c in reversed(self.checks[-self.need :]):
            if not validation_passed(c, self.table):
                break
            n += 1
        return n

    def _passed(self) -> bool:
        return self._streak() == self.need

    def _check(self, ctx: TrainContext) -> None:
        if self._env is None:
            self._env = make_eval_env(self.config)
        seed = validation_seed(self.table, len(self.checks))
        result = run_evaluation(ctx.learner, self._env, int(self.table["check_episodes"]), seed,
                                str(self.config["env"]["observation"]))  # fmt: skip
        scalars = validation_scalars(result)
        if self._passed_with(scalars):
            # Saved before the check is recorded: a recorded run of passes always has
            # its policy on disk.
            self._save(ctx)
        if not self.checks or validation_rank(scalars) >= max(map(validation_rank, self.checks)):
            ctx.learner.save(self.best)  # a tie goes to the later, more trained policy
        self.checks.append({"step": ctx.step, "seed": seed, **scalars})
        self.save_state()
        wins = f", wins {scalars['win_rate_pct']:.0f}%" if "win_rate_pct" in scalars else ""
        self.say(
            f"validation at {ctx.step:,} steps: laps {scalars['laps_completed_pct']:.0f}% of "
            f"{self.table['check_episodes']} random starts{wins}, crashes "
            f"{scalars['crashes']:.0f} ({self._streak()}/{self.need} in a row)"
        )
        if self._passed():
            self._accept(ctx)

    def _passed_with(self, scalars: Mapping[str, Any]) -> bool:
        tail = [*self.checks[-(self.need - 1) :], scalars] if self.need > 1 else [scalars]
        return len(tail) == self.need and all(validation_passed(c, self.table) for c in tail)

    def _save(self, ctx: TrainContext) -> None:
        ctx.learner.save(self.validated)
        self._saved_step = ctx.step

    def _accept(self, ctx: TrainContext) -> None:
        if self._saved_step != ctx.step:
            self._save(ctx)
        self.passed_at = ctx.step
        ctx.stop = True
