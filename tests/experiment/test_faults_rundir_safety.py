"""Run directories lose nothing: an --overwrite whose start fails at the first reset
keeps the old run, a distill --out onto its teacher is refused, a run directory has
one writer at a time, a stop signal mid-update ends the run at once with a true
run.json, and rewards beyond the bound stop in one line. Tiny budgets, in-process."""

from __future__ import annotations

import fcntl
import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from racing.experiment.cli.main import main
from robust_marl.algos.ppo import PPO
from robust_marl.common.checkpoint import load_checkpoint
from tests.budgets import TINY_DEMO as TINY
from tests.budgets import run_files as files
from tests.budgets import train_demo as train
from tests.budgets import train_demo_process

pytestmark = pytest.mark.slow


def one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("race: error: "), err
    return lines[0]


def reward_file(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "reward.py"
    path.write_text(f"def reward_function(params):\n    {body}\n")
    return path


# ---------------------------------------------------------------- --overwrite and failed starts
@pytest.mark.parametrize(
    ("body", "said"),
    [("return None", "reward"), ("return 1e308", "beyond the bound"), ("return -1e200", "bound")],
)
def test_overwrite_that_fails_at_the_first_reward_keeps_the_old_run(
    run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], body: str, said: str
) -> None:
    before = files(run)
    reward = reward_file(tmp_path, body)
    capsys.readouterr()
    assert train(run, "--overwrite", overrides=[*TINY, f"env.reward={reward}"]) == 2
    assert said in one_error_line(capsys.readouterr().err)
    assert files(run) == before
    assert not (run / ".replaced").exists() and not (run / ".replaced.done").exists()


def test_a_start_failing_at_the_first_reward_leaves_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    reward = reward_file(tmp_path, "return 1e308")
    out = tmp_path / "new" / "run"
    assert train(out, overrides=[*TINY, f"env.reward={reward}"]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert "episode step 1" in line and str(reward) in line
    assert not (tmp_path / "new").exists()
    # The corrected retry needs no --overwrite.
    assert train(out, overrides=[*TINY, "train.total_steps=32"]) == 0


def test_a_killed_overwrite_start_is_undone_by_the_next_start(
    run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """What a kill -9 before the first step leaves: the old run aside, the new start's
    config and step-0 checkpoint in place. The next start puts the old run back."""
    before = files(run)
    aside = run / ".replaced"
    aside.mkdir()
    for name in ("config.toml", "metrics.csv", "run.json", "checkpoints", "learning_curve.png"):
        (run / name).replace(aside / name)
    (run / "checkpoints").mkdir()
    (run / "checkpoints" / "last.pt").write_bytes(b"step-0 checkpoint of the killed start")
    (run / "config.toml").write_text("name = 'killed'\n")
    assert train(run) == 2  # no --overwrite: the restored run is refused as a run
    assert "restored the run" in capsys.readouterr().out
    assert files(run) == before


# ---------------------------------------------------------------- distill onto the teacher
@pytest.mark.parametrize("where", ["same", "inside", "parent"])
def test_distill_out_onto_its_teacher_is_refused(
    run: Path, capsys: pytest.CaptureFixture[str], where: str
) -> None:
    before = files(run)
    out = {"same": run, "inside": run / "student", "parent": run.parent}[where]
    rc = main(["distill", "--teacher", str(run), "--out", str(out), "--overwrite",
               "--steps", "8", "--iterations", "1"])  # fmt: skip
    assert rc == 2
    assert "teacher" in one_error_line(capsys.readouterr().err)
    assert files(run) == before


@pytest.mark.parametrize(
    ("flags", "said"),
    [
        (["--iterations", "0"], "--iterations must be >= 1"),
        (["--updates-per-sample", "nan"], "--updates-per-sample must be a finite number"),
        (["--lr", "inf"], "--lr must be a finite number"),
        (["--beta0", "nan"], "--beta0 must lie in [0, 1]"),
        (["--seed", str(2**80)], "--seed must lie in [0,"),
    ],
)
def test_distill_numbers_in_one_line(
    base_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], flags: list[str], said: str
) -> None:
    out = tmp_path / "student"
    assert main(["distill", "--teacher", str(base_run), "--out", str(out), *flags]) == 2
    assert said in one_error_line(capsys.readouterr().err)
    assert not out.exists()


# ---------------------------------------------------------------- one writer at a time
@pytest.fixture
def held(run: Path) -> Iterator[Path]:
    """The run's lock held as another process would (flock is per open file)."""
    fd = os.open(run / ".lock", os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    try:
        yield run
    finally:
        os.close(fd)


@pytest.mark.parametrize("extra", [[], ["--resume"], ["--overwrite"]])
def test_a_second_writer_is_refused(
    held: Path, capsys: pytest.CaptureFixture[str], extra: list[str]
) -> None:
    stale = held / "checkpoints" / ".last.pt.inprogress.tmp"
    stale.write_bytes(b"a save in progress by the writer")
    before = files(held)
    if extra == ["--resume"]:
        rc = main(["train", "--resume", "--out", str(held), "--no-progress"])
    else:
        rc = train(held, *extra)
    assert rc == 2
    assert "another process is writing this run" in one_error_line(capsys.readouterr().err)
    assert files(held) == before


def test_two_concurrent_trains_the_second_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A real second process: the first train holds the lock while it runs."""
    out = tmp_path / "run"
    slow = reward_file(tmp_path, "import time; time.sleep(0.05); return 1.0")
    first = train_demo_process(out, [*TINY, f"env.reward={slow}"])
    try:
        deadline = time.monotonic() + 60
        while not (out / "checkpoints" / "last.pt").exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert first.poll() is None, first.communicate()
        assert train(out, "--overwrite") == 2
        assert "another process" in one_error_line(capsys.readouterr().err)
    finally:
        _stdout, stderr = first.communicate(timeout=120)
    assert first.returncode == 0, stderr
    assert json.loads((out / "run.json").read_text())["status"] == "finished"


def test_a_lock_dies_with_a_killed_holder(tmp_path: Path, run: Path) -> None:
    holder = subprocess.Popen(
        [sys.executable, "-c", "import fcntl, os, sys, time; "
         f"fd = os.open({str(run / '.lock')!r}, os.O_RDWR | os.O_CREAT); "
         "fcntl.flock(fd, fcntl.LOCK_EX); print('held', flush=True); time.sleep(60)"],
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
    assert main(["train", "--resume", "--out", str(run), "--no-progress"]) == 2
    holder.kill()
    holder.wait()
    assert main(["train", "--resume", "--out", str(run), "--no-progress",
                 "--set", "train.total_steps=96"]) == 0  # fmt: skip


# ---------------------------------------------------------------- signals mid-update
def test_sigterm_mid_update_stops_within_a_second_and_resume_continues(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    in_update = threading.Event()
    original = PPO.update

    def update(self: PPO, data: Any) -> dict[str, float]:
        in_update.set()
        return original(self, data)

    monkeypatch.setattr(PPO, "update", update)
    # 32 minibatches x 2000 epochs: tens of seconds of update after a 32-step rollout.
    long_update = [*TINY, "learner.num_minibatches=32", "learner.update_epochs=2000",
                   "train.total_steps=32"]  # fmt: skip
    out = tmp_path / "run"
    sent: list[float] = []

    def kill_mid_update() -> None:
        if in_update.wait(timeout=120):
            time.sleep(0.5)
            sent.append(time.monotonic())
            os.kill(os.getpid(), signal.SIGTERM)

    thread = threading.Thread(target=kill_mid_update, daemon=True)
    thread.start()
    rc = train(out, overrides=long_update)
    ended = time.monotonic()
    thread.join(timeout=5)
    assert rc == 128 + signal.SIGTERM and sent
    assert ended - sent[0] < 1.0, f"stopped {ended - sent[0]:.1f} s after SIGTERM"
    assert "Traceback" not in capsys.readouterr().err
    status = json.loads((out / "run.json").read_text())
    assert status["status"] == "interrupted" and status["signal"] == "SIGTERM"
    # The half-updated learner was not saved: the checkpoint is the start's, at step 0.
    assert status["global_step"] == 0
    assert load_checkpoint(out / "checkpoints" / "last.pt")["state"]["global_step"] == 0
    monkeypatch.setattr(PPO, "update", original)
    # Resume continues (only train.* may change on resume: the same long update, so a
    # budget the checkpoint has not reached, reached by one more rollout).
    in_update.clear()
    thread = threading.Thread(target=kill_mid_update, daemon=True)
    monkeypatch.setattr(PPO, "update", update)
    thread.start()
    rc = main(["train", "--resume", "--out", str(out), "--no-progress"])
    thread.join(timeout=5)
    assert rc == 128 + signal.SIGTERM
    assert "resuming" in capsys.readouterr().out
    assert json.loads((out / "run.json").read_text())["status"] == "interrupted"


def test_first_signal_ends_a_reward_that_loops_in_the_first_reset(tmp_path: Path) -> None:
    marker = tmp_path / "calling"
    reward = tmp_path / "reward.py"
    reward.write_text(
        "import pathlib, time\n"
        "def reward_function(params):\n"
        f"    pathlib.Path({str(marker)!r}).touch()\n"
        "    while True:\n"
        "        time.sleep(0.01)\n"
    )
    out = tmp_path / "run"
    proc = train_demo_process(out, [*TINY, f"env.reward={reward}"])
    deadline = time.monotonic() + 60
    while not marker.exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert marker.exists()
    proc.send_signal(signal.SIGTERM)
    try:
        # One signal is enough (before, the loop went on until a second one). The
        # exit itself (the learning-curve plot, imports, teardown) takes seconds on a
        # loaded machine, hence the generous wait.
        proc.communicate(timeout=90)
    finally:
        proc.kill()
    assert proc.returncode == 128 + signal.SIGTERM
    status = json.loads((out / "run.json").read_text())
    assert status["status"] == "interrupted" and status["global_step"] == 0


# ---------------------------------------------------------------- numbers and names
@pytest.mark.parametrize(
    ("setting", "said"),
    [
        ("learner.hidden=[-1]", "learner.hidden = [-1] must be 1 to 8 layer widths"),
        ("learner.hidden=[]", "learner.hidden = [] must be"),
        ("learner.hidden=[0]", "in [1, 4096]"),
        ("learner.hidden=[100000, 100000]", "in [1, 4096]"),
        ("train.total_steps=0", "train.total_steps must be >= 1"),
        ("train.log_every=0", "train.log_every must be >= 1"),
        ("train.eval_every=-1", "train.eval_every must be >= 0"),
        ("name='/tmp/elsewhere'", "must be a plain folder name"),
        ("name='..'", "must be a plain folder name"),
    ],
)
def test_values_out_of_range_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], setting: str, said: str
) -> None:
    out = tmp_path / "run"
    assert train(out, overrides=[*TINY, setting]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert said in line and f"--set {setting}" in line
    assert not out.exists()


def test_zero_intervals_mean_at_the_end_only(tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert train(out, overrides=[*TINY, "train.eval_every=0", "train.checkpoint_every=0"]) == 0
    status = json.loads((out / "run.json").read_text())
    assert status["status"] == "finished" and status["last_eval_step"] == 64
    assert load_checkpoint(out / "checkpoints" / "last.pt")["state"]["global_step"] == 64


@pytest.mark.parametrize(
    ("argv", "said"),
    [
        (["--seed", str(2**80)], "--seed must lie in [0, 4294967295]"),
        (["--seed", "-1"], "--seed must lie in [0,"),
        (["--threads", "100000"], "--threads must lie in [1,"),
        (["--resume", "--overwrite"], "--resume and --overwrite"),
    ],
)
def test_train_options_in_one_line(
    run: Path, capsys: pytest.CaptureFixture[str], argv: list[str], said: str
) -> None:
    before = files(run)
    if "--resume" in argv:
        rc = main(["train", "--out", str(run), "--no-progress", *argv])
    else:
        rc = train(run / "fresh", *argv)
    assert rc == 2
    assert said in one_error_line(capsys.readouterr().err)
    assert files(run) == before


def test_resume_with_garbage_metrics_and_records_says_what_it_kept(
    run: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    garbage = bytes(range(256)) * 4
    (run / "metrics.csv").write_bytes(garbage)
    (run / "run.json").write_bytes(garbage)
    (run / "checkpoints" / "best.json").write_bytes(garbage)
    rc = main(["train", "--resume", "--out", str(run), "--no-progress",
               "--set", "train.total_steps=96"])  # fmt: skip
    assert rc == 0
    said = capsys.readouterr().out
    assert "unreadable row(s) dropped" in said and "metrics.csv.damaged" in said
    assert "re-scored" in said and "run.json: missing or unreadable" in said
    assert (run / "metrics.csv.damaged").read_bytes() == garbage
    assert json.loads((run / "run.json").read_text())["status"] == "finished"
