"""The camera pipeline's teacher validation: when it checks, when it stops, what a
resume keeps. The evaluation is scripted (laps per validation seed) so each rule is
tested on its own; the whole pipeline runs in test_camera_pipeline.py."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from racing.experiment.distill import teacher_validation as tv
from robust_marl.common.training import StepReport, TrainContext

TABLE = {"check_every": 100, "check_episodes": 10, "check_seed": 500, "check_times": 2,
         "check_laps_pct": 95.0, "check_crashes": 0}  # fmt: skip
CONFIG = {"env": {"observation": "state"}, "eval": {"random_start": False}}


class _Learner:
    def __init__(self, step: int) -> None:
        self.global_step = step
        self.saved: list[tuple[Path, int]] = []

    def save(self, path: Path) -> None:
        self.saved.append((Path(path), self.global_step))


class _Env:
    closed = False

    def close(self) -> None:
        self.closed = True


@pytest.fixture
def laps(monkeypatch: pytest.MonkeyPatch) -> dict[int, float]:
    """Laps % that the validation of each episode seed scores (default 0)."""
    table: dict[int, float] = {}
    monkeypatch.setattr(tv, "make_eval_env", lambda config: _Env())
    monkeypatch.setattr(tv, "run_evaluation", lambda learner, env, n, seed, obs: seed)
    monkeypatch.setattr(
        tv,
        "validation_scalars",
        lambda seed: {
            "laps_completed_pct": table.get(seed, 0.0),
            "crashes": 0.0,
            "completion_pct": 50.0,
        },
    )
    return table


def _train(cb: tv.TeacherValidation, learner: _Learner, total: int, per_report: int = 50) -> None:
    """The training loop's calls, as robust_marl.common.training.train makes them."""
    ctx = TrainContext(learner=learner, env=None, total_steps=total, start_time=0.0)  # type: ignore[arg-type]
    cb.on_start(ctx)
    while learner.global_step < total and not ctx.stop:
        learner.global_step += per_report
        cb.on_report(ctx, StepReport(steps=per_report, metrics={}))
    cb.on_end(ctx)


def _callback(checks: list[dict[str, Any]], tmp_path: Path) -> tv.TeacherValidation:
    return tv.TeacherValidation(
        CONFIG, TABLE, checks, lambda: None, tmp_path / "v.pt", tmp_path / "b.pt", lambda s: None
    )


def test_it_stops_at_the_second_pass_in_a_row_and_saves_that_policy(
    laps: dict[int, float], tmp_path: Path
) -> None:
    laps.update({510: 100.0, 530: 100.0, 540: 100.0})  # validations 1, 3 and 4 pass
    checks: list[dict[str, Any]] = []
    cb, learner = _callback(checks, tmp_path), _Learner(0)
    _train(cb, learner, total=1000)
    assert [c["step"] for c in checks] == [100, 200, 300, 400, 500]
    assert [c["seed"] for c in checks] == [500, 510, 520, 530, 540]  # starts of their own
    assert cb.passed_at == 500 and learner.global_step == 500
    assert (tmp_path / "v.pt", 500) in learner.saved


def test_without_passes_it_trains_its_budget_and_validates_at_the_end(
    laps: dict[int, float], tmp_path: Path
) -> None:
    checks: list[dict[str, Any]] = []
    cb, learner = _callback(checks, tmp_path), _Learner(0)
    _train(cb, learner, total=250)
    assert [c["step"] for c in checks] == [100, 200, 250]
    assert cb.passed_at is None and (tmp_path / "v.pt") not in {p for p, _ in learner.saved}


def test_a_resume_drops_later_checks_and_makes_the_one_due_at_its_step(
    laps: dict[int, float], tmp_path: Path
) -> None:
    # Killed after the check at 300, resumed from the checkpoint at 200 (whose check
    # was recorded) and, separately, from one at 300 whose check was not.
    laps.update({510: 100.0, 520: 100.0})
    checks = [{"step": 100, "seed": 500, "laps_completed_pct": 0.0, "crashes": 0.0, "completion_pct": 50.0},
              {"step": 200, "seed": 510, "laps_completed_pct": 100.0, "crashes": 0.0, "completion_pct": 50.0},
              {"step": 300, "seed": 520, "laps_completed_pct": 100.0, "crashes": 0.0, "completion_pct": 100.0}]  # fmt: skip
    cb, learner = _callback(checks, tmp_path), _Learner(200)
    _train(cb, learner, total=1000)
    assert [c["step"] for c in checks] == [100, 200, 300]  # made again, alike
    assert cb.passed_at == 300 and (tmp_path / "v.pt", 300) in learner.saved

    resumed = checks[:2]
    cb, learner = _callback(resumed, tmp_path), _Learner(300)
    _train(cb, learner, total=1000)
    assert [c["step"] for c in resumed] == [100, 200, 300]  # due at the resumed step
    assert cb.passed_at == 300 and learner.global_step == 300  # and no step trained


def test_a_resume_of_a_teacher_that_had_passed_stops_at_once(
    laps: dict[int, float], tmp_path: Path
) -> None:
    passed = {"laps_completed_pct": 100.0, "crashes": 0.0, "completion_pct": 100.0}
    checks = [{"step": 100, "seed": 500, **passed}, {"step": 200, "seed": 510, **passed}]
    cb, learner = _callback(checks, tmp_path), _Learner(200)
    _train(cb, learner, total=1000)
    assert len(checks) == 2 and cb.passed_at == 200 and learner.global_step == 200


def test_without_a_run_of_passes_the_best_validation_is_kept(
    laps: dict[int, float], tmp_path: Path
) -> None:
    # Laps swing between checks and never pass twice in a row: 60, 90, 40, 90, 20.
    laps.update({500: 60.0, 510: 90.0, 520: 40.0, 530: 90.0, 540: 20.0})
    checks: list[dict[str, Any]] = []
    cb, learner = _callback(checks, tmp_path), _Learner(0)
    _train(cb, learner, total=500)
    assert cb.passed_at is None
    best = [step for path, step in learner.saved if path == tmp_path / "b.pt"]
    assert best == [100, 200, 400]  # each new best; a tie goes to the later policy
    assert cb.best_step == 400


def _outcome(finished: bool, crashes: int, completion: float, position: int = 1) -> Any:
    from racing.experiment.runs.eval_episodes import EpisodeOutcome

    return EpisodeOutcome(completion_pct=completion, race_finished=finished,
                          race_time=6.0 if finished else None, offtrack=0, crashes=crashes,
                          status="lap_complete" if finished else "crashed", position=position,
                          overtakes=0, num_cars=2, ret=1.0, steps=90)  # fmt: skip


def test_two_learner_cars_are_judged_by_the_weakest_car_and_every_crash() -> None:
    from racing.experiment.runs.eval_episodes import EvalResult

    # car_0 laps both starts; car_1 laps one and crashes on the other.
    result = EvalResult(
        episodes={
            "car_0": [_outcome(True, 0, 100.0, 1), _outcome(True, 0, 100.0, 1)],
            "car_1": [_outcome(True, 0, 100.0, 2), _outcome(False, 1, 40.0, 2)],
        },
        race=True,
    )
    scalars = tv.validation_scalars(result)
    assert scalars["laps_completed_pct"] == 50.0  # the weakest car's, not the mean 75
    assert scalars["completion_pct"] == 70.0
    assert scalars["crashes"] == 1.0  # every car's crashes (the mean would be 0.5)
    assert "win_rate_pct" not in scalars  # one of two learner cars always wins
    table = {"check_laps_pct": 50.0, "check_crashes": 0, "check_wins_pct": 0.0}
    assert not tv.validation_passed(scalars, table)  # car_1 crashed
    # One car: its own numbers, win rate and all.
    one = EvalResult(episodes={"car_0": [_outcome(True, 0, 100.0), _outcome(False, 1, 40.0)]},
                     race=True)  # fmt: skip
    alone = tv.validation_scalars(one)
    assert alone["laps_completed_pct"] == 50.0 and alone["win_rate_pct"] == 50.0
    assert alone["crashes"] == 1.0
