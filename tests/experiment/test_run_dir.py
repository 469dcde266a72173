"""Which checkpoint a run directory stands for, when a command is given one."""

from pathlib import Path

import pytest

from racing.experiment.config.presets import PresetError
from racing.experiment.distill.student_run import teacher_checkpoint
from racing.experiment.runs.run_dir import find_run, warm_start_checkpoint


def _run(root: Path, *checkpoints: str) -> Path:
    (root / "checkpoints").mkdir(parents=True)
    (root / "config.toml").write_text("")
    for name in checkpoints:
        (root / "checkpoints" / name).write_bytes(b"")
    return root


def test_init_from_and_the_teacher_pick_the_best_evaluated_checkpoint_else_the_last(
    tmp_path: Path,
) -> None:
    last_only = _run(tmp_path / "a", "last.pt")
    both = _run(tmp_path / "b", "last.pt", "best.pt")
    assert warm_start_checkpoint(last_only) == last_only / "checkpoints" / "last.pt"
    assert warm_start_checkpoint(both) == both / "checkpoints" / "best.pt"
    # `race train --init-from` and `race distill --init-from` share warm_start_checkpoint;
    # the distill teacher follows the same rule.
    assert teacher_checkpoint(both)[1] == warm_start_checkpoint(both)
    assert teacher_checkpoint(last_only)[1] == warm_start_checkpoint(last_only)
    # A checkpoint file is itself, wherever it lies (its config is not needed to warm-start).
    loose = tmp_path / "loose.pt"
    loose.write_bytes(b"")
    assert warm_start_checkpoint(loose) == loose


def test_a_pipeline_teacher_run_stands_for_the_teacher_its_validations_chose(
    tmp_path: Path,
) -> None:
    """`--teacher RUN/teacher` reuses the policy a pipeline distilled, not the best of
    its few-episode periodic evaluations."""
    passed = _run(tmp_path / "p", "last.pt", "best.pt", "best_validated.pt", "validated.pt")
    never = _run(tmp_path / "n", "last.pt", "best.pt", "best_validated.pt")
    assert teacher_checkpoint(passed)[1] == passed / "checkpoints" / "validated.pt"
    assert teacher_checkpoint(never)[1] == never / "checkpoints" / "best_validated.pt"
    assert teacher_checkpoint(passed)[0] == passed / "config.toml"
    # --init-from keeps the run's best evaluated checkpoint.
    assert warm_start_checkpoint(passed) == passed / "checkpoints" / "best.pt"


def test_find_run_says_what_a_run_lacks(tmp_path: Path) -> None:
    run = _run(tmp_path / "r", "last.pt")
    with pytest.raises(PresetError, match="no evaluated checkpoint"):
        find_run(run, best=True)
    with pytest.raises(PresetError, match="not a run directory"):
        find_run(tmp_path)


def test_resume_may_change_where_the_learner_runs_and_nothing_else(tmp_path: Path) -> None:
    from racing.experiment.config.presets import dump_toml, load_preset
    from racing.experiment.runs.run_dir import RunPaths, resumed_config

    run = RunPaths(tmp_path / "run")
    run.root.mkdir()
    run.config.write_text(dump_toml(load_preset("stage3_multicar_maddpg")))
    config = resumed_config(run, ['learner.device="auto"'])
    assert config["learner"]["device"] == "auto"
    with pytest.raises(PresetError, match=r"only train\.\* settings and learner\.device"):
        resumed_config(run, ["learner.gamma=0.5"])
    with pytest.raises(PresetError, match="device must be one of"):
        load_preset("stage3_multicar_maddpg", ['learner.device="gpu"'])
