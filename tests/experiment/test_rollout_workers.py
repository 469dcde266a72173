"""``train.rollout_workers``: a preset's rollouts in forked processes, no Ray."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from racing.experiment.cli.main import main
from racing.experiment.config.presets import PresetError, load_preset
from tests.budgets import TINY_PPO, sets


def test_race_train_with_local_rollout_workers_trains_and_resumes_without_them(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "demo"
    args = ["train", "--preset", "demo", "--out", str(out), "--no-progress"]
    assert main([*args, *sets([*TINY_PPO, "train.rollout_workers=2"])]) == 0
    status = json.loads((out / "run.json").read_text())
    assert status["status"] == "finished" and status["global_step"] == 256
    assert "2 rollout workers in processes of their own" in capsys.readouterr().out
    header = (out / "metrics.csv").read_text().splitlines()[0]
    assert "ray/rollout_s" in header  # the workers' costs are logged
    more = ["--set", "train.total_steps=384", "--set", "train.rollout_workers=0"]
    assert main(["train", "--resume", "--out", str(out), *more, "--no-progress"]) == 0
    assert json.loads((out / "run.json").read_text())["global_step"] == 384


@pytest.mark.parametrize(
    ("overrides", "needle"),
    [
        (["train.rollout_workers=3", "learner.num_envs=2"], "at most 2"),
        (["train.rollout_workers=2", "train.env_processes=true"], "set one"),
        (["train.rollout_workers=-1"], "train.rollout_workers must be"),
    ],
)
def test_unusable_rollout_workers_are_one_line(overrides: list[str], needle: str) -> None:
    with pytest.raises(PresetError, match=needle) as info:
        load_preset("demo", overrides)
    assert len(str(info.value).splitlines()) == 1


def test_a_learner_without_rollout_workers_is_one_line() -> None:
    with pytest.raises(PresetError, match="has no rollout workers") as info:
        load_preset("stage3_camera_mappo", ["train.rollout_workers=2"])
    assert len(str(info.value).splitlines()) == 1
