"""`race distill` of a multi-car teacher, tiny budgets: one camera student per car, and
the student is a normal multi-car run directory."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pytest

from racing.experiment.cli.main import main
from robust_marl.common.checkpoint import load_checkpoint
from tests.budgets import TINY_MADDPG, TINY_MAPPO, fine_tune, read_csv, sets

# Every test here trains a multi-car teacher (and distils students from it).
pytestmark = pytest.mark.slow

OVAL = ["env.track=oval", "env.max_steps=60"]
TINY = [*OVAL, "train.eval_episodes=1", "eval.max_steps=30"]


@pytest.fixture(scope="module")
def teacher(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("runs") / "teacher"
    args = ["train", "--preset", "stage3_multicar_maddpg", "--out", str(out), "--no-progress"]
    assert main([*args, *sets([*TINY_MADDPG, "env.track=oval"])]) == 0
    return out


def test_multicar_distill_writes_a_run_that_eval_and_init_from_accept(
    teacher: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    student = tmp_path / "student"
    args = ["distill", "--teacher", str(teacher), "--out", str(student)]
    assert main([*args, "--steps", "160", "--iterations", "2", *sets(TINY)]) == 0
    config = tomllib.loads((student / "config.toml").read_text())
    # The default student: MAPPO, one camera actor per car (the teacher has one per car).
    assert config["env"]["observation"] == "camera" and config["env"]["num_cars"] == 2
    assert config["learner"]["name"] == "mappo" and config["learner"]["share_actor"] is False
    status = json.loads((student / "run.json").read_text())
    # 160 car-steps: 80 joint steps of 2 cars; only racing cars' frames are labelled.
    assert status["status"] == "finished" and status["global_step"] == 80
    assert status["car_steps"] == 160 and 0 < status["dataset_size"] <= 160
    rows = read_csv(student / "metrics.csv")
    assert [float(r["distill/beta"]) for r in rows] == [1.0, 0.5]
    assert all(r["eval/completion_pct"] for r in rows)
    ckpt = load_checkpoint(student / "checkpoints" / "best.pt")
    assert ckpt["kind"] == "MAPPO" and {"actor/car_0", "actor/car_1"} <= set(
        ckpt["state"]["modules"]
    )
    # `race eval` drives both cars from their cameras; MAPPO fine-tunes (--init-from).
    assert main(["eval", str(student), "--best", "--episodes", "1", "--random-start"]) == 0
    summary = json.loads((student / "eval" / "eval.json").read_text())["summary"]
    assert set(summary) == {"car_0", "car_1"}
    short = [*TINY_MAPPO, "train.total_steps=64", "train.eval_every=64"]
    assert fine_tune(student, tmp_path / "tuned", short) == 0
    assert "warm start from" in capsys.readouterr().out


def test_a_matd3_camera_student_and_refused_pairs(
    teacher: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    student = tmp_path / "matd3"
    args = ["distill", "--teacher", str(teacher), "--preset", "stage3_camera_matd3"]
    tiny = ["--steps", "64", "--iterations", "1", *sets([*TINY, "learner.buffer_size=1000"])]
    assert main([*args, "--out", str(student), *tiny]) == 0
    # The camera actors were distilled; their targets follow them (ready for RL).
    mods = load_checkpoint(student / "checkpoints" / "last.pt")["state"]["modules"]
    for car in ("car_0", "car_1"):
        for k, v in mods[f"actor/{car}"].items():
            assert v.equal(mods[f"target_actor/{car}"][k])
    assert main(["eval", str(student), "--episodes", "1"]) == 0
    # DAgger continues from a student's actors (a fresh dataset).
    again = ["--out", str(tmp_path / "again"), "--init-from", str(student), "--beta0", "0"]
    assert main([*args, *again, *tiny]) == 0
    assert f"network from {student / 'checkpoints' / 'best.pt'}" in capsys.readouterr().out
    bad = tmp_path / "bad"
    refused = {
        "env.num_cars=3": "race distill: env.num_cars differs between teacher (2) and student (3)",
        "env.track=reinvent2018": "race distill: env.track differs",
        "env.speed_range=[0.5, 2.0]": "race distill: env.speed_range differs",
    }
    for override, message in refused.items():
        extra = ["--set", override] if override.startswith("env.track") else sets([*OVAL, override])
        assert main([*args, "--out", str(bad), "--steps", "64", *extra]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith(f"race: error: {message}") and "\n" not in err, err
    assert not bad.exists()
    assert main([*args[:-1], "stage1_camera", "--out", str(bad), *sets(OVAL)]) == 2
    err = capsys.readouterr().err.strip()
    assert "stage differs: teacher 'multicar', student 'object_avoidance'" in err
    assert "\n" not in err
