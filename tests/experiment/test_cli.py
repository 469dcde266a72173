"""The `race` command end to end, with tiny budgets."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import cv2
import pytest
import torch

from racing.experiment.cli.main import main
from robust_marl.common.checkpoint import load_checkpoint
from tests.budgets import (
    TINY_MADDPG,
    TINY_MAPPO,
    TINY_PPO,
    read_csv,
    sets,
    train_demo,
    train_demo_process,
)
from tests.paths import REPO

PRESETS = {
    "demo": TINY_PPO,
    "stage1_object_avoidance": TINY_PPO,
    "stage1_camera_ppo": TINY_PPO,
    "stage2_fixed_opponent": TINY_PPO,
    "stage2_camera_ppo": TINY_PPO,
    "stage3_multicar_maddpg": TINY_MADDPG,
    "stage3_multicar_robust": TINY_MADDPG,
    "stage3_multicar_mappo": TINY_MAPPO,
    "stage3_camera_matd3": TINY_MADDPG,
    "stage3_camera_mappo": TINY_MAPPO,
}


@pytest.mark.slow
@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_train_runs_end_to_end_for_every_preset(
    preset: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / preset
    rc = main(
        ["train", "--preset", preset, "--out", str(out), "--no-progress", *sets(PRESETS[preset])]
    )
    assert rc == 0
    for name in (
        "config.toml",
        "metrics.csv",
        "checkpoints/last.pt",
        "learning_curve.png",
        "run.json",
    ):
        assert (out / name).is_file(), name
    status = json.loads((out / "run.json").read_text())
    total = int(
        PRESETS[preset][
            [o.split("=")[0] for o in PRESETS[preset]].index("train.total_steps")
        ].split("=")[1]
    )
    assert status["status"] == "finished" and status["global_step"] == total
    assert 0.0 <= status["last_eval"]["completion_pct"] <= 100.0
    rows = read_csv(out / "metrics.csv")
    assert any(r["train/completion_pct"] for r in rows)
    assert any(r["eval/completion_pct"] for r in rows)
    assert load_checkpoint(out / "checkpoints" / "last.pt")["state"]["global_step"] == total
    assert cv2.imread(str(out / "learning_curve.png")) is not None
    # TensorBoard is a dependency, so every run logs to it.
    assert list((out / "tensorboard").glob("events.out.tfevents.*"))
    # The best evaluation's policy is kept beside the last checkpoint, without replay.
    best = load_checkpoint(out / "checkpoints" / "best.pt")
    assert best["state"]["global_step"] == status["best_eval_step"] >= 0
    assert best["state"].get("buffer") is None
    evals = [float(r["eval/completion_pct"]) for r in rows if r["eval/completion_pct"]]
    if preset in (
        "demo",
        "stage1_object_avoidance",
        "stage1_camera_ppo",
    ):  # one car: the best is the highest
        assert status["best_eval"]["completion_pct"] == pytest.approx(max(evals))
        assert main(["eval", str(out), "--best", "--episodes", "1"]) == 0
    if preset in ("stage3_camera_mappo", "stage3_multicar_mappo"):  # from its directory
        assert main(["eval", str(out), "--best", "--episodes", "1"]) == 0
    if preset == "stage3_multicar_robust":
        # Robust runs also report returns under the set: nominal equals the env's return.
        # One robust evaluation everywhere: the same scores as robust_marl's (mean, 95%, n).
        assert main(["eval", str(out), "--episodes", "2", "--nature-episodes", "1"]) == 0
        printed = capsys.readouterr().out
        for label in ("worst fixed weighting", "exact state-wise worst", "trained-nature worst"):
            assert label in printed
        data = json.loads((out / "eval" / "eval.json").read_text())
        for agent, rob in data["robust"].items():
            nominal = rob["nominal"]["mean"]
            assert nominal == pytest.approx(data["summary"][agent]["return"], abs=1e-6)
            assert rob["nominal"]["n"] == 2 and rob["nature"]["n"] == 2
            points = [v["mean"] for v in rob["points"].values()]
            assert rob["stepwise_worst"]["mean"] <= rob["worst_fixed"]["mean"] + 1e-9
            assert rob["worst_fixed"]["mean"] <= min(points) + 1e-9
            assert rob["stepwise_worst"]["mean"] <= rob["nature"]["mean"] + 1e-9
            assert set(rob["points"]) == {
                "progress_heavy",
                "center_heavy",
                "collision_averse",
                "nominal",
            }


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("runs") / "demo"
    assert (
        main(["train", "--preset", "demo", "--out", str(out), "--no-progress", *sets(TINY_PPO)])
        == 0
    )
    return out


@pytest.mark.slow
def test_eval_films_a_track_pool_episode_on_the_race_it_drew(
    demo_run: Path, tmp_path: Path
) -> None:
    # A pool env builds its race at reset: the video must follow it, not the race
    # the env was made with.
    video = tmp_path / "pool.mp4"
    pool = 'env.track=["oval", "hairpins", "reinvent2018"]'
    args = ["eval", str(demo_run), "--episodes", "1", "--seed", "5", "--random-start",
            "--video", str(video), "--json", str(tmp_path / "pool.json"), "--set", pool]  # fmt: skip
    assert main(args) == 0
    assert video.stat().st_size > 0


@pytest.mark.slow
def test_eval_prints_a_table_writes_json_and_an_mp4(
    demo_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    video = tmp_path / "eval.mp4"
    report = tmp_path / "eval.json"
    rc = main(
        ["eval", str(demo_run), "--episodes", "2", "--video", str(video), "--json", str(report)]
    )
    assert rc == 0
    text = capsys.readouterr().out
    for label in ("completion %", "lap time (s)", "off-track", "crashes", "resets"):
        assert label in text
    data = json.loads(report.read_text())
    assert data["summary"]["car_0"]["episodes"] == 2
    steps = data["episodes"]["car_0"][0]["steps"]
    assert 1 <= steps <= 30  # eval.max_steps
    cap = cv2.VideoCapture(str(video))
    assert cap.isOpened()
    frames, shape = 0, None
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        frames += 1
        shape = frame.shape
    cap.release()
    assert frames == steps + 1 == data["video_frames"]  # the start frame, then one per step
    assert shape == (480, 960, 3)


@pytest.mark.slow
def test_eval_from_random_starts(demo_run: Path, tmp_path: Path) -> None:
    """From the line a deterministic policy drives one episode however many are asked
    for; --random-start gives seeded random starts (the same ones on every call)."""
    returns = {}
    for flag in ([], ["--random-start"], ["--random-start"]):
        report = tmp_path / f"eval{len(returns)}.json"
        assert main(["eval", str(demo_run), "--episodes", "3", "--json", str(report), *flag]) == 0
        data = json.loads(report.read_text())
        assert data["random_start"] == bool(flag)
        returns[len(returns)] = [e["ret"] for e in data["episodes"]["car_0"]]
    assert len(set(returns[0])) == 1
    assert len(set(returns[1])) == 3 and returns[1] == returns[2]


@pytest.mark.slow
def test_eval_of_a_checkpoint_file_and_a_race_with_other_opponents(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "s2"
    overrides = [o for o in TINY_PPO if not o.startswith("train.eval")] + ["train.eval_every=0"]
    assert (
        main(
            [
                "train",
                "--preset",
                "stage2_fixed_opponent",
                "--out",
                str(out),
                "--no-progress",
                *sets(overrides),
            ]
        )
        == 0
    )
    capsys.readouterr()
    ckpt = out / "checkpoints" / "last.pt"
    assert main(["eval", str(ckpt), "--opponent", "bot:1.5", "--opponent", "bot:0.5:steady"]) == 0
    text = capsys.readouterr().out
    for label in ("finishing position", "overtakes", "win rate %"):
        assert label in text
    data = json.loads((out / "eval" / "eval.json").read_text())
    assert data["episodes"]["car_0"][0]["num_cars"] == 3
    assert data["opponents"] == ["bot:1.5", "bot:0.5:steady"]
    assert main(["eval", str(ckpt), "--opponent", "car:2"]) == 2


@pytest.mark.slow
def test_init_from_copies_the_model_and_a_mismatch_is_one_line(
    demo_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "warm"
    # One rollout at a learning rate of 1e-30: the weights stay, to 1e-12, the loaded ones.
    warm = [*TINY_PPO, "env.track=reinvent2018", "train.total_steps=1", "learner.lr=1e-30"]
    assert train_demo(out, "--init-from", str(demo_run), overrides=warm) == 0
    # A run directory warm-starts from its best evaluated checkpoint (the demo run has one).
    assert (demo_run / "checkpoints" / "best.pt").is_file()
    src = load_checkpoint(demo_run / "checkpoints" / "best.pt")["state"]["modules"]["net"]
    dst = load_checkpoint(out / "checkpoints" / "last.pt")["state"]["modules"]["net"]
    assert all(torch.allclose(src[k], dst[k], rtol=0, atol=1e-12) for k in src)
    capsys.readouterr()
    # Stage 1 with box features reads a longer state vector: the shapes differ.
    bad = [
        "train",
        "--preset",
        "stage1_object_avoidance",
        "--out",
        str(tmp_path / "bad"),
        "--init-from",
        str(demo_run),
    ]
    assert main([*bad, *sets(TINY_PPO)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "shape" in err[0]


@pytest.mark.slow
def test_an_existing_run_is_not_overwritten_by_accident(
    demo_run: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    before = (demo_run / "checkpoints" / "last.pt").read_bytes()
    assert main(["train", "--preset", "demo", "--out", str(demo_run)]) == 2
    assert "already holds a run" in capsys.readouterr().err
    assert (demo_run / "checkpoints" / "last.pt").read_bytes() == before


@pytest.mark.slow
@pytest.mark.parametrize("env_processes", [False, True], ids=["envs_here", "env_processes"])
def test_sigterm_saves_a_checkpoint_and_resume_continues_from_it(
    tmp_path: Path, env_processes: bool
) -> None:
    out = tmp_path / "stopped"
    overrides = [
        f"train.env_processes={str(env_processes).lower()}",
        "learner.num_envs=1",
        "learner.num_steps=64",
        "learner.update_epochs=1",
        "train.total_steps=1000000",
        "train.log_every=64",
        "train.eval_every=0",
        "train.checkpoint_every=64",
        "eval.max_steps=30",
    ]
    proc = train_demo_process(out, overrides)
    ckpt = out / "checkpoints" / "last.pt"
    deadline = time.monotonic() + 90

    def trained() -> bool:
        # The start writes a checkpoint at step 0; wait for one from training.
        try:
            return bool(load_checkpoint(ckpt)["state"]["global_step"] >= 64)
        except ValueError:
            return False

    while not trained() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.2)
    assert trained(), proc.communicate()[1]
    proc.send_signal(signal.SIGTERM)
    try:
        stdout, stderr = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()  # a hung stop must fail the test, not outlive it
        proc.communicate()
        raise
    assert proc.returncode == 128 + signal.SIGTERM, stderr
    assert "Traceback" not in stderr
    assert "--resume" in stdout
    status = json.loads((out / "run.json").read_text())
    saved = status["global_step"]
    assert status["status"] == "interrupted" and status["signal"] == "SIGTERM"
    assert saved >= 64 and saved % 64 == 0
    assert load_checkpoint(ckpt)["state"]["global_step"] == saved

    # Resume (with a budget just past the saved step): it starts at the saved step.
    rc = main(
        [
            "train",
            "--resume",
            "--out",
            str(out),
            "--no-progress",
            "--set",
            f"train.total_steps={saved + 128}",
        ]
    )
    assert rc == 0
    status = json.loads((out / "run.json").read_text())
    assert status["status"] == "finished" and status["global_step"] == saved + 128
    steps = [
        float(r["global_step"]) for r in read_csv(out / "metrics.csv") if r["train/steps_per_s"]
    ]
    assert steps == sorted(steps) and steps[-1] == saved + 128
    assert saved + 64 in steps  # the first row after resuming: one rollout past the checkpoint
    # Only train.* may change on resume.
    assert main(["train", "--resume", "--out", str(out), "--set", "env.track=reinvent2018"]) == 2


def test_listings_and_help(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["presets"]) == 0
    text = capsys.readouterr().out
    assert all(name in text for name in PRESETS)
    assert main(["tracks"]) == 0
    listing = capsys.readouterr().out.splitlines()
    assert len(listing) == 1 + 3 + 127  # header, the project's tracks, DeepRacer's
    tokyo = next(line for line in listing if line.startswith("Tokyo_Training_track "))
    assert tokyo.split() == [
        "Tokyo_Training_track",
        "22.6",
        "0.65-1.97",
        "169",
        "closed",
        "deepracer",
    ]
    assert any(line.split()[-2:] == ["open", "deepracer"] for line in listing)  # Straight_track
    preview = tmp_path / "tracks.png"
    assert main(["tracks", "reinvent2018", "Tokyo_Training_track", "--preview", str(preview)]) == 0
    out = capsys.readouterr().out
    assert "reinvent2018" in out and "Tokyo_Training_track" in out and "oval" not in out
    assert cv2.imread(str(preview)).shape[:2] == (360, 720)
    assert main(["tracks", "Tokyo"]) == 2
    assert "did you mean 'Tokyo_Training_track'" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    assert "examples:" in capsys.readouterr().out


def test_the_console_script_exits_2_on_a_bad_preset(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text('[env]\ntrak = "oval"\n')
    proc = subprocess.run(
        [sys.executable, "-m", "racing.experiment.cli", "train", "--preset", str(bad)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(REPO)},
    )
    assert proc.returncode == 2
    # PyBullet prints its build banner on import (racing/__init__ imports it); the rest is ours.
    lines = [x for x in proc.stderr.strip().splitlines() if not x.startswith("pybullet build time")]
    assert lines == [f"race: error: {bad}: unknown key 'env.trak'; did you mean 'env.track'?"]


def test_a_closed_pipe_ends_a_listing_quietly() -> None:
    """`race tracks | head -1`: no traceback when the reader stops early."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "racing.experiment.cli", "tracks"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env={**os.environ, "PYTHONPATH": str(REPO)},
    )
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.readline()
    proc.stdout.close()  # the reader goes away after one line
    err = proc.stderr.read().decode()
    proc.wait(timeout=60)
    assert "Traceback" not in err and "BrokenPipeError" not in err


@pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has a GPU")
def test_train_device_cuda_without_a_gpu_is_one_line_and_leaves_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    assert main(["train", "--preset", "demo", "--out", str(out), "--device", "cuda"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "race: error: learner.device = 'cuda' (--device) but torch sees no CUDA GPU on this "
        "machine; use 'cpu' or 'auto'"
    ]
    assert not out.exists()
