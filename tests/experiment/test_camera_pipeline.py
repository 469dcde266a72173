"""``race train`` of a camera preset with a [teacher]: teacher, student and evaluation
in one run directory, resumable after kill -9 in either phase, a bad teacher refused
before anything is written."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import pytest

from racing.experiment.cli.main import main
from racing.experiment.config.presets import PresetError, load_preset
from robust_marl.common.checkpoint import load_checkpoint
from tests.budgets import TINY_MADDPG, TINY_MAPPO, TINY_PPO, sets
from tests.paths import REPO

pytestmark = pytest.mark.slow

OVAL = ["env.track=oval", "env.max_steps=80"]
TEACHER_SETS = [*OVAL, "learner.num_envs=2", "learner.num_steps=64", "learner.update_epochs=1",
                "train.log_every=128", "train.eval_every=0", "train.checkpoint_every=128",
                "train.eval_episodes=1", "eval.max_steps=30"]  # fmt: skip


def tiny(teacher_steps: int = 512, distill_steps: int = 128, iterations: int = 2) -> list[str]:
    """A stage1_camera pipeline in seconds: oval track, short episodes, tiny budgets."""
    return [
        *OVAL,
        "learner.num_envs=2",
        "train.eval_episodes=1",
        "eval.max_steps=30",
        "eval.episodes=2",
        f"distill.steps={distill_steps}",
        f"distill.iterations={iterations}",
        "distill.batch_size=32",
        f"teacher.total_steps={teacher_steps}",
        "teacher.check_every=256",
        "teacher.check_episodes=1",
        "teacher.set=" + json.dumps(TEACHER_SETS),
    ]


def test_one_command_gives_a_student_run_with_both_phases_timed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    args = ["train", "--preset", "stage1_camera", "--out", str(out), "--no-progress"]
    assert main([*args, *sets(tiny())]) == 0
    printed = capsys.readouterr().out
    assert "[1/3 teacher]" in printed and "[2/3 student]" in printed and "[3/3 eval]" in printed
    status = json.loads((out / "run.json").read_text())
    assert status["status"] == "finished" and status["made_by"] == "camera_pipeline"
    for phase in ("teacher", "student", "eval"):
        rec = status["phases"][phase]
        assert rec["wall_s"] > 0 and rec["cpu_s"] > 0 and rec["sessions"] == 1, phase
    # Two validations (256 and 512 steps), none passed: the teacher ran its budget.
    checks = status["phases"]["teacher"]["checks"]
    assert [c["step"] for c in checks] == [256, 512]
    assert [c["seed"] for c in checks] == [20_000, 20_001]  # each on starts of its own
    assert (
        load_checkpoint(out / "teacher" / "checkpoints" / "last.pt")["state"]["global_step"] == 512
    )
    # RUN is the student: a plain camera run (no [teacher]) that race eval drives.
    config = tomllib.loads((out / "config.toml").read_text())
    assert "teacher" not in config and config["env"]["observation"] == "camera"
    assert status["global_step"] == 128 and status["dataset_size"] == 128
    final = json.loads((out / "eval" / "eval.json").read_text())
    assert final["random_start"] is True and final["seed"] == 10_000
    assert final["summary"]["car_0"]["episodes"] == 2
    assert (
        status["final_eval"]["laps_completed_pct"]
        == final["summary"]["car_0"]["laps_completed_pct"]
    )
    assert main(["eval", str(out), "--episodes", "1", "--random-start", "--json",
                 str(tmp_path / "again.json")]) == 0  # fmt: skip
    # --init-from RUN fine-tunes the student by PPO, as from any run.
    tuned = tmp_path / "tuned"
    assert main(["train", "--preset", str(out / "config.toml"), "--init-from", str(out),
                 "--out", str(tuned), "--no-progress", *sets(TINY_PPO)]) == 0  # fmt: skip
    # A second start on the same directory is refused; --resume of a finished one is a no-op.
    assert main([*args, *sets(tiny())]) == 2
    assert "already holds a run" in capsys.readouterr().err
    assert main(["train", "--resume", "--out", str(out), "--no-progress"]) == 0


@pytest.mark.parametrize(
    ("preset", "learner", "teacher_budget", "steps"),
    [
        ("stage3_camera", "maddpg", TINY_MAPPO, 64),  # a MAPPO teacher, MATD3 students
        ("stage3_robust_camera", "robust_maddpg", TINY_MADDPG, 80),
    ],
)
def test_a_two_car_teacher_gives_one_camera_student_per_car_in_one_command(
    preset: str,
    learner: str,
    teacher_budget: list[str],
    steps: int,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    """A two-car state teacher (MAPPO, or robust MATD3), validated on two-car races, then
    a camera actor per car distilled from the teacher's actions on that car's state,
    then the evaluation."""
    out = tmp_path / "run"
    teacher = [*teacher_budget, "env.track=oval", "train.eval_every=0"]
    tiny3 = ["env.track=oval", "env.max_steps=60", "eval.max_steps=30", "eval.episodes=2",
             "train.eval_episodes=1", "learner.buffer_size=1000", "distill.steps=128",
             "distill.iterations=2", "distill.batch_size=32", f"teacher.total_steps={2 * steps}",
             f"teacher.check_every={steps}", "teacher.check_episodes=1",
             "teacher.set=" + json.dumps(teacher)]  # fmt: skip
    args = ["train", "--preset", preset, "--out", str(out), "--no-progress"]
    assert main([*args, *sets(tiny3)]) == 0
    printed = capsys.readouterr().out
    assert "[1/3 teacher]" in printed and "[3/3 eval]" in printed
    status = json.loads((out / "run.json").read_text())
    assert status["status"] == "finished" and status["made_by"] == "camera_pipeline"
    assert [c["step"] for c in status["phases"]["teacher"]["checks"]] == [steps, 2 * steps]
    config = tomllib.loads((out / "config.toml").read_text())
    assert config["learner"]["name"] == learner and config["env"]["observation"] == "camera"
    mods = load_checkpoint(out / "checkpoints" / "last.pt")["state"]["modules"]
    assert {"actor/car_0", "actor/car_1"} <= set(mods)
    final = json.loads((out / "eval" / "eval.json").read_text())
    assert set(final["summary"]) == {"car_0", "car_1"} and final["random_start"] is True
    assert final["summary"]["car_1"]["episodes"] == 2


def _start(out: Path, extra: list[str]) -> subprocess.Popen[bytes]:
    cmd = [sys.executable, "-m", "racing.experiment.cli", "train", "--preset", "stage1_camera",
           "--out", str(out), "--no-progress", *sets(extra)]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.Popen(cmd, cwd=REPO, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)  # fmt: skip


def _kill_when(proc: subprocess.Popen[bytes], path: Path, timeout: float = 240.0) -> None:
    """SIGKILL ``proc`` as soon as ``path`` exists (it must not have finished by then)."""
    t0 = time.monotonic()
    while not path.is_file():
        assert proc.poll() is None, "the run finished before it could be killed"
        assert time.monotonic() - t0 < timeout, f"{path} never appeared"
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()


def test_kill_9_in_the_teacher_phase_then_resume_finishes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    proc = _start(out, tiny(teacher_steps=4096))
    _kill_when(proc, out / "teacher" / "checkpoints" / "last.pt")
    state = json.loads((out / "pipeline.json").read_text())
    assert state["phases"]["teacher"]["status"] == "running"
    assert main(["train", "--resume", "--out", str(out), "--no-progress"]) == 0
    assert "resuming" in capsys.readouterr().out
    status = json.loads((out / "run.json").read_text())
    assert status["phases"]["teacher"]["steps"] == 4096
    assert (out / "eval" / "eval.json").is_file() and status["global_step"] == 128


def test_kill_9_in_the_student_phase_then_resume_keeps_the_teacher(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    proc = _start(out, tiny(distill_steps=2048, iterations=8))
    _kill_when(proc, out / "checkpoints" / "last.pt")  # the student's first round
    state = json.loads((out / "pipeline.json").read_text())
    assert state["phases"]["teacher"]["status"] == "finished"
    assert state["phases"]["student"]["status"] == "running"
    teacher_ckpt = out / "teacher" / "checkpoints" / "last.pt"
    before = teacher_ckpt.stat().st_mtime_ns
    assert main(["train", "--resume", "--out", str(out), "--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert "restarting DAgger" in printed and "training the teacher" not in printed
    assert teacher_ckpt.stat().st_mtime_ns == before  # the finished teacher is kept
    status = json.loads((out / "run.json").read_text())
    assert status["status"] == "finished" and status["global_step"] == 2048
    assert status["phases"]["student"]["sessions"] == 1  # the killed session recorded nothing


def refused(preset: str, extra: list[str], out: Path, capsys: pytest.CaptureFixture[str]) -> str:
    """``race train --preset PRESET EXTRA`` into ``out``: exit code 2, nothing written;
    returns its one-line error."""
    capsys.readouterr()
    args = ["train", "--preset", preset, "--out", str(out), "--no-progress", *extra]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert not out.exists()
    return err


@pytest.fixture(scope="module")
def other_stage_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A trained state run of another stage (demo: a time trial)."""
    out = tmp_path_factory.mktemp("runs") / "demo"
    assert main(["train", "--preset", "demo", "--out", str(out), "--no-progress",
                 *sets([*TINY_PPO, *OVAL])]) == 0  # fmt: skip
    return out


def test_a_teacher_run_of_another_stage_is_one_line_before_anything_is_written(
    other_stage_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    extra = ["--teacher", str(other_stage_run), *sets(OVAL)]
    err = refused("stage1_camera", extra, tmp_path / "run", capsys)
    assert "cannot teach this student" in err and "stage differs" in err


def test_a_teacher_that_cannot_see_what_the_student_needs_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # stage1_object_avoidance's teacher reads the full state, the student's critic the
    # camera's view of it: the teacher would label states it never learned from.
    extra = ["--set", "teacher.preset=stage1_object_avoidance"]
    assert "state_view differs" in refused("stage1_camera", extra, tmp_path / "run", capsys)


@pytest.mark.parametrize(
    ("sets_", "needle"),
    [
        (['teacher.run="runs/x"'], "exactly one of teacher.preset"),
        (["teacher.check_seed=10000"], "must differ from eval.seed"),
        (["distill.steps=4", "distill.iterations=8"], "at least distill.iterations"),
        (["distill.batch_size=0"], "distill.batch_size must be >= 1"),
        (["teacher.check_laps_pct=101"], "teacher.check_laps_pct must be"),
        (["teacher.check_crashes=-1"], "teacher.check_crashes must be"),
        (["teacher.check_wins_pct=120"], "teacher.check_wins_pct must be"),
        (["distill.average_rounds=9"], "must be at most distill.iterations"),
        (["distill.average_rounds=2", "distill.check_episodes=20"], "set one of them"),
        (["distill.action_noise=1.5"], "distill.action_noise must be"),
        (["distill.aux_weight=-1"], "distill.aux_weight must be"),
    ],
)
def test_bad_pipeline_tables_are_one_line(sets_: list[str], needle: str) -> None:
    with pytest.raises(PresetError, match=needle.replace(".", r"\.")) as info:
        load_preset("stage1_camera", sets_)
    assert len(str(info.value).splitlines()) == 1


def test_a_validation_passes_on_enough_laps_and_few_enough_crashes() -> None:
    from racing.experiment.distill.teacher_validation import validation_passed

    table = {"check_laps_pct": 95.0, "check_crashes": 0}
    assert validation_passed({"laps_completed_pct": 95.0, "crashes": 0.0}, table)
    # 19 of 20 laps is enough, but not when the 20th start ended in a box.
    assert not validation_passed({"laps_completed_pct": 95.0, "crashes": 1.0}, table)
    assert not validation_passed({"laps_completed_pct": 90.0, "crashes": 0.0}, table)
    assert validation_passed({"laps_completed_pct": 95.0, "crashes": 1.0},
                             {**table, "check_crashes": 1})  # fmt: skip
    # Racing bots: lapping behind them is not enough where wins are asked for.
    behind = {"laps_completed_pct": 100.0, "crashes": 0.0, "win_rate_pct": 80.0}
    assert validation_passed(behind, table)
    assert not validation_passed(behind, {**table, "check_wins_pct": 90.0})
    assert validation_passed({**behind, "win_rate_pct": 90.0}, {**table, "check_wins_pct": 90.0})


def test_a_wins_check_on_a_race_without_bots_is_one_line() -> None:
    from racing.experiment.distill.pipeline import check_teacher

    with pytest.raises(
        PresetError, match=r"check_wins_pct = 90\.0 needs a race against bots"
    ) as info:
        check_teacher(load_preset("stage1_camera", ["teacher.check_wins_pct=90"]))
    assert len(str(info.value).splitlines()) == 1


def test_validation_episodes_that_reach_the_final_evaluations_are_one_line() -> None:
    from racing.experiment.distill.pipeline import check_teacher

    # 12 validations of 20 episodes from seed 9,800 would play seeds 9,800-10,039.
    config = load_preset("stage1_camera", ["teacher.check_seed=9800"])
    with pytest.raises(PresetError, match=r"seeds 9800-10039.*overlap.*10000-10019") as info:
        check_teacher(config)
    assert len(str(info.value).splitlines()) == 1
    check_teacher(load_preset("stage1_camera", ["teacher.check_seed=9760"]))  # ends at 9,999


def test_every_camera_preset_that_distils_names_a_teacher_that_can_teach_it() -> None:
    from racing.experiment.distill.pipeline import check_teacher

    for name in (
        "stage1_camera",
        "stage1_camera_pool",
        "stage2_camera",
        "stage3_camera",
        "stage3_robust_camera",
    ):
        config = load_preset(name)
        assert config["teacher"]["preset"] and config["distill"]["steps"] > 0
        check_teacher(config)  # raises on a pair check_pair refuses


def test_the_pipelines_seed_seeds_its_teacher_too() -> None:
    from racing.experiment.distill.pipeline import teacher_config

    assert teacher_config(load_preset("stage1_camera", seed=3))["seed"] == 3
    assert teacher_config(load_preset("stage1_camera"))["seed"] == 0


def test_a_camera_view_teacher_with_another_camera_is_one_line() -> None:
    from racing.experiment.distill.pipeline import check_teacher

    config = load_preset("stage2_camera", ["teacher.set=" + json.dumps(["env.camera.width=80"])])
    with pytest.raises(PresetError, match=r"env\.camera differs") as info:
        check_teacher(config)
    assert len(str(info.value).splitlines()) == 1


def test_a_teacher_run_replaces_the_presets_teacher_training_settings() -> None:
    """stage2_camera sets teacher.total_steps for the teacher it trains; `--teacher RUN`
    reuses a trained one, so those settings go (before, the preset itself was refused),
    and the same settings given beside --teacher are one line."""
    from racing.experiment.cli.train import reuse_teacher

    config = load_preset("stage2_camera", reuse_teacher("runs/t", []))
    assert config["teacher"]["run"] == "runs/t" and config["teacher"]["preset"] == ""
    assert config["teacher"]["total_steps"] == 0 and config["teacher"]["set"] == []
    with pytest.raises(PresetError, match="reuses a trained one") as info:
        reuse_teacher("runs/t", ["teacher.total_steps=100"])
    assert len(str(info.value).splitlines()) == 1


def test_distill_fit_every_reaches_dagger_and_a_negative_one_is_one_line() -> None:
    from racing.experiment.distill.pipeline import dagger_config

    assert dagger_config(load_preset("stage1_camera")).fit_every == 1024
    assert dagger_config(load_preset("stage1_camera", ["distill.fit_every=0"])).fit_every == 0
    assert (
        dagger_config(load_preset("stage1_camera", ["distill.average_rounds=3"])).average_rounds
        == 3
    )
    assert dagger_config(load_preset("stage1_camera")).action_noise == 0.0
    noisy = load_preset("stage1_camera", ["distill.action_noise=0.1"])
    assert dagger_config(noisy).action_noise == 0.1
    with pytest.raises(PresetError, match=r"distill\.fit_every must be >= 0"):
        load_preset("stage1_camera", ["distill.fit_every=-1"])
    assert dagger_config(load_preset("stage1_camera", ["distill.aux_weight=0.5"])).aux_weight == 0.5


def test_an_auxiliary_loss_on_a_two_car_student_is_one_line_before_anything_is_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    err = refused("stage3_camera", ["--set", "distill.aux_weight=0.5"], tmp_path / "run", capsys)
    assert "a multi-car student has no auxiliary head" in err


def test_the_auxiliary_head_reads_the_students_image_features_and_predicts_the_state() -> None:
    """The head of ``distill.aux_weight`` sits on the camera actor's own features (the
    policy split there is the policy) and has the teacher's state vector's width."""
    import numpy as np
    import torch

    from racing.experiment.distill.single_car import (
        build_student,
        make_distill_env,
        teacher_state_head,
    )

    config = load_preset("stage1_camera", ["learner.num_envs=1"])
    venv = make_distill_env(config, int(config["env"]["object_features"]), [])
    try:
        obs, _ = venv.reset(seed=0)
        net = build_student(config, venv).net
        state = venv.single_observation_space.spaces["state"]
        aux = teacher_state_head(net, state)
        x = torch.as_tensor(obs["camera"])
        with torch.no_grad():
            assert torch.equal(aux.act(aux.encode(x)), net.mean_action(x))
            guess = aux.head(aux.encode(x))
        assert guess.shape == (1, int(np.prod(state.shape))) and not guess.any()
        assert aux.key == "state"
    finally:
        venv.close()


def test_a_teacher_whose_box_features_look_further_is_one_line() -> None:
    """The student's value function reads the teacher's box features and starts from its
    value head: both must list the boxes within the same distance."""
    from racing.experiment.distill.pipeline import check_teacher

    far = ["train.eval_every=0", "env.object_features_horizon=8.0"]
    config = load_preset("stage1_camera", ["teacher.set=" + json.dumps(far)])
    with pytest.raises(PresetError, match=r"object_features_horizon differs") as info:
        check_teacher(config)
    assert len(str(info.value).splitlines()) == 1
    check_teacher(load_preset("stage1_camera", ["teacher.set=" + json.dumps(far),
                                                "env.object_features_horizon=8.0"]))  # fmt: skip
