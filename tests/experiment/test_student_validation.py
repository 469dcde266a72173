"""A camera pipeline's student is the DAgger round its validations chose
(``distill.check_episodes``): the same random starts for every round, the best
ranked round saved as the run's checkpoint, bad settings one line."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from racing.experiment.cli.main import main
from racing.experiment.config.presets import PresetError, load_preset
from racing.experiment.distill.student_validation import StudentValidation
from robust_marl.common.checkpoint import load_checkpoint
from tests.budgets import sets
from tests.experiment.test_camera_pipeline import tiny


def _scored(laps: float, crashes: float, completion: float = 50.0) -> dict[str, float]:
    return {"laps_completed_pct": laps, "crashes": crashes, "completion_pct": completion}


def test_the_best_ranked_round_is_chosen_and_a_tie_goes_to_the_later_round() -> None:
    from racing.experiment.distill.teacher_validation import validation_rank

    v = StudentValidation(episodes=20, seed=50_000, from_round=2)
    assert not v.due(1) and v.due(2) and v.best_round is None
    for rnd, scores in ((2, _scored(90.0, 2.0)), (3, _scored(95.0, 1.0)), (4, _scored(95.0, 1.0)),
                        (5, _scored(90.0, 0.0, 99.0))):  # fmt: skip
        v.checks.append({"round": rnd, "step": 1000 * rnd, "seed": 50_000,
                         "rank": list(validation_rank(scores)), **scores})  # fmt: skip
    # Laps first, then fewest crashes: rounds 3 and 4 tie, the later one is chosen.
    assert v.best_round == 4
    record = v.record()
    assert record["chosen_round"] == 4 and [r["round"] for r in record["rounds"]] == [2, 3, 4, 5]
    assert "rank" not in record["rounds"][0]


def test_no_validation_episodes_means_no_validation() -> None:
    assert StudentValidation.from_table(load_preset("stage1_camera")["distill"]) is None
    table = load_preset("stage1_camera", ["distill.check_episodes=30", "distill.check_from=5"])
    v = StudentValidation.from_table(table["distill"])
    assert v is not None and (v.episodes, v.seed, v.from_round) == (30, 50_000, 5)


@pytest.mark.parametrize(
    ("sets_", "needle"),
    [
        (["distill.check_episodes=20", "distill.check_seed=9990"], r"seeds 9990-10009\) meet"),
        (
            ["distill.check_episodes=20", "distill.check_from=8"],
            r"check_from \(8\) must be a round",
        ),
        (["distill.check_episodes=-1"], r"distill\.check_episodes must be >= 0"),
    ],
)
def test_bad_student_validation_settings_are_one_line(sets_: list[str], needle: str) -> None:
    with pytest.raises(PresetError, match=needle) as info:
        load_preset("stage1_camera", sets_)
    assert len(str(info.value).splitlines()) == 1


@pytest.mark.slow
def test_the_pipelines_student_is_the_round_its_validations_chose(tmp_path: Path) -> None:
    out = tmp_path / "run"
    extra = ["distill.check_episodes=2", "distill.check_from=0", "distill.check_seed=777"]
    args = ["train", "--preset", "stage1_camera", "--out", str(out), "--no-progress"]
    assert main([*args, *sets([*tiny(distill_steps=192, iterations=3), *extra])]) == 0
    status = json.loads((out / "run.json").read_text())
    record = status["phases"]["student"]["validation"]
    assert [r["round"] for r in record["rounds"]] == [0, 1, 2]
    assert all(r["seed"] == 777 for r in record["rounds"])  # the same starts every round
    chosen = record["chosen_round"]
    assert chosen in (0, 1, 2) and status["validation"]["chosen_round"] == chosen
    # The run's student (what race eval, export and --init-from take) is that round.
    ckpts = out / "checkpoints"
    assert (ckpts / "last.pt").read_bytes() == (ckpts / "best.pt").read_bytes()
    step = load_checkpoint(ckpts / "last.pt")["state"]["global_step"]
    assert step == record["rounds"][chosen]["step"] == 64 * (chosen + 1)
    metrics = (out / "metrics.csv").read_text().splitlines()
    assert "validation/laps_completed_pct" in metrics[0] and len(metrics) == 4
