"""`race distill` end to end with tiny budgets: the student is a normal run directory."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pytest

from racing.experiment.cli.main import main
from robust_marl.common.checkpoint import load_checkpoint
from tests.budgets import TINY_PPO, fine_tune, read_csv, sets

# Every test here trains a teacher (and distils a student from it).
pytestmark = pytest.mark.slow

OVAL = ["env.track=oval", "env.max_steps=80"]


@pytest.fixture(scope="module")
def teacher(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("runs") / "teacher"
    args = ["train", "--preset", "stage1_camera_teacher", "--out", str(out), "--no-progress"]
    assert main([*args, *sets([*TINY_PPO, *OVAL])]) == 0
    return out


def test_distill_writes_a_run_that_eval_and_init_from_accept(
    teacher: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    student = tmp_path / "student"
    args = [
        "distill",
        "--teacher",
        str(teacher),
        "--preset",
        "stage1_camera",
        "--out",
        str(student),
    ]
    tiny = [*OVAL, "learner.num_envs=2", "train.eval_episodes=1", "eval.max_steps=30"]
    assert main([*args, "--steps", "192", "--iterations", "2", *sets(tiny)]) == 0
    config = tomllib.loads((student / "config.toml").read_text())
    assert config["env"]["observation"] == "camera" and config["learner"]["critic_obs"] == "state"
    status = json.loads((student / "run.json").read_text())
    assert status["status"] == "finished" and status["global_step"] == 192
    assert status["dataset_size"] == 192 and status["dataset_bytes"] < 192 * 64 * 48 * 1.1
    rows = read_csv(student / "metrics.csv")
    assert [float(r["distill/beta"]) for r in rows] == [1.0, 0.5]
    assert all(r["eval/completion_pct"] for r in rows)
    assert load_checkpoint(student / "checkpoints" / "best.pt")["state"]["global_step"] > 0
    # `race eval` drives it from the camera alone, and PPO fine-tunes it (--init-from).
    assert main(["eval", str(student), "--episodes", "1", "--random-start"]) == 0
    assert json.loads((student / "eval" / "eval.json").read_text())["global_step"] == 192
    assert fine_tune(student, tmp_path / "tuned", TINY_PPO) == 0
    assert "warm start from" in capsys.readouterr().out
    # DAgger can continue from a student (its network, a fresh dataset).
    again = tmp_path / "again"
    more = ["--steps", "64", "--iterations", "1", "--beta0", "0", "--init-from", str(student)]
    assert main([*args[:-1], str(again), *more, *sets(tiny)]) == 0
    assert f"network from {student / 'checkpoints' / 'best.pt'}" in capsys.readouterr().out


def test_a_camera_teacher_is_refused_in_one_line(
    teacher: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    student = tmp_path / "student"
    assert main(["distill", "--teacher", str(teacher), "--preset", "stage1_camera",
                 "--out", str(student), "--steps", "64"]) == 2  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert err.startswith("race: error: race distill: env.track differs") and "\n" not in err
    camera_run = tmp_path / "cam"
    (camera_run / "checkpoints").mkdir(parents=True)
    (camera_run / "config.toml").write_text(
        (teacher / "config.toml")
        .read_text()
        .replace('observation = "state"', 'observation = "camera"')
        .replace("object_features = 2", "object_features = 0")
    )
    (camera_run / "checkpoints" / "last.pt").write_bytes(
        (teacher / "checkpoints" / "last.pt").read_bytes()
    )
    assert main(["distill", "--teacher", str(camera_run), "--out", str(student)]) == 2
    assert "must have learned from the state vector" in capsys.readouterr().err


def test_a_teacher_of_another_state_view_is_refused_in_one_line(
    teacher: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # The teacher learned on the camera's view of the state (its preset's); a student
    # env of the full view would feed it features it never saw.
    args = ["distill", "--teacher", str(teacher), "--preset", "stage1_camera", "--steps", "64"]
    more = sets([*OVAL, "env.state_view=full"])
    assert main([*args, "--out", str(tmp_path / "s"), *more]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("race: error: race distill: env.state_view differs") and "\n" not in err
    assert not (tmp_path / "s").exists()
