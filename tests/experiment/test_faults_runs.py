"""Faults around a run directory: nothing lost (--overwrite, --resume keeps
the best), a failed start leaves nothing behind, a stop signal ends a slow step at
once, bad output paths fail before the work. Tiny budgets, driven in-process."""

from __future__ import annotations

import csv
import json
import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from racing.experiment.cli.main import main
from racing.sim.track import get_track
from robust_marl.common.checkpoint import load_checkpoint
from tests.budgets import TINY_DEMO as TINY
from tests.budgets import run_files as files
from tests.budgets import train_demo as train

# Every test here trains a run (to damage, overwrite, resume or stop).
pytestmark = pytest.mark.slow


def eval_steps(run: Path) -> list[int]:
    with (run / "metrics.csv").open(newline="") as fh:
        return [
            int(float(r["global_step"])) for r in csv.DictReader(fh) if r.get("eval/completion_pct")
        ]


def test_overwrite_with_a_bad_track_keeps_the_old_run(
    run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    before = files(run)
    bad = get_track("oval").to_array()
    bad[3, 0] = np.nan
    np.save(tmp_path / "nan.npy", bad)
    assert train(run, "--overwrite", overrides=[*TINY, f"env.track={tmp_path / 'nan.npy'}"]) == 2
    assert "non-finite value" in capsys.readouterr().err
    assert files(run) == before


def test_overwrite_init_from_the_same_directory(run: Path) -> None:
    assert train(run, "--overwrite", "--init-from", str(run)) == 0
    assert not (run / ".replaced").exists()
    assert load_checkpoint(run / "checkpoints" / "last.pt")["state"]["global_step"] == 64


def test_a_failed_start_leaves_nothing_and_a_retry_needs_no_overwrite(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    reward = tmp_path / "broken.py"
    reward.write_text("raise ImportError('nope')\n")
    out = tmp_path / "new" / "run"
    assert train(out, overrides=[*TINY, f"env.reward={reward}"]) == 2
    assert "importing failed: ImportError: nope" in capsys.readouterr().err
    assert not (tmp_path / "new").exists()
    # A directory an older crash left with only config.toml does not block a start.
    out.mkdir(parents=True)
    (out / "config.toml").write_text("name = 'stale'\n")
    assert train(out, overrides=[*TINY, "train.total_steps=32"]) == 0


def test_resume_keeps_the_best_and_adds_no_duplicate_evaluation(run: Path) -> None:
    best = run / "checkpoints" / "best.pt"
    record = json.loads((run / "checkpoints" / "best.json").read_text())
    assert record["step"] == load_checkpoint(best)["state"]["global_step"]
    # A best no later evaluation can beat: best.pt must survive the resume untouched.
    record["score"] = [1000.0, 1000.0, 0.0]
    (run / "checkpoints" / "best.json").write_text(json.dumps(record))
    saved = best.read_bytes()
    evals = eval_steps(run)
    # total_steps below the steps done: no new evaluation row, best.pt untouched.
    assert main(["train", "--resume", "--out", str(run), "--no-progress",
                 "--set", "train.total_steps=32"]) == 0  # fmt: skip
    assert eval_steps(run) == evals and best.read_bytes() == saved
    assert main(["train", "--resume", "--out", str(run), "--no-progress",
                 "--set", "train.total_steps=128"]) == 0  # fmt: skip
    assert eval_steps(run) == [*evals, 96, 128]
    status = json.loads((run / "run.json").read_text())
    assert best.read_bytes() == saved and status["best_eval_step"] == record["step"]


def test_resume_rescores_a_best_whose_record_was_lost_and_drops_stale_temporaries(
    run: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (run / "checkpoints" / "best.json").unlink()
    stale = run / "checkpoints" / ".last.pt.x1y2.tmp"
    stale.write_bytes(b"")
    assert main(["train", "--resume", "--out", str(run), "--no-progress"]) == 0
    said = capsys.readouterr().out
    assert "re-scored" in said and "removed 1 temporary file" in said
    assert not stale.exists() and (run / "checkpoints" / "best.json").is_file()


def test_sigterm_ends_a_slow_reward_step_at_once(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    marker = tmp_path / "called"
    reward = tmp_path / "slow.py"
    reward.write_text(
        "import time\n"
        "def reward_function(params):\n"
        f"    with open({str(marker)!r}, 'a') as f:\n"
        "        f.write('x')\n"
        "    time.sleep(0.6)\n"
        "    return 1.0\n"
    )
    out = tmp_path / "run"
    last = out / "checkpoints" / "last.pt"
    saved_after: list[float] = []

    def kill_when_called() -> None:
        deadline = time.monotonic() + 60
        # Signal during the second call: the first one has completed and been timed.
        while time.monotonic() < deadline and (not marker.exists() or len(marker.read_text()) < 2):
            time.sleep(0.05)
        before = last.stat().st_mtime_ns  # the start's checkpoint, at step 0
        t0 = time.monotonic()
        os.kill(os.getpid(), signal.SIGTERM)
        while time.monotonic() - t0 < 30:
            if last.stat().st_mtime_ns != before:
                saved_after.append(time.monotonic() - t0)
                return
            time.sleep(0.01)

    thread = threading.Thread(target=kill_when_called, daemon=True)
    thread.start()
    rc = train(out, overrides=[*TINY, f"env.reward={reward}"])
    thread.join(timeout=30)
    assert rc == 128 + signal.SIGTERM
    captured = capsys.readouterr()
    # The first call (in the first reset) is cut short, before it could be timed as slow.
    assert "Traceback" not in captured.err
    # Saved within about one slow call, well before the rollout's 32 calls would end.
    assert saved_after and saved_after[0] < 3.0
    status = json.loads((out / "run.json").read_text())
    assert status["status"] == "interrupted"
    assert load_checkpoint(out / "checkpoints" / "last.pt")["state"]["global_step"] == 0


def test_eval_output_paths_fail_before_the_evaluation(
    base_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    afile = tmp_path / "afile"
    afile.write_text("x")
    for flag in ("--json", "--video"):
        t0 = time.perf_counter()
        assert main(["eval", str(base_run), flag, str(afile / "out")]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and f"{flag} {afile / 'out'}: {afile} is a file" in err
        assert time.perf_counter() - t0 < 5.0


@pytest.mark.skipif(not Path("/dev/full").is_char_device(), reason="needs /dev/full")
def test_the_table_is_printed_when_the_json_cannot_be_written(
    base_run: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["eval", str(base_run), "--json", "/dev/full"]) == 2
    captured = capsys.readouterr()
    assert "completion %" in captured.out
    assert captured.err.strip() == "race: error: /dev/full: cannot write (No space left on device)"
