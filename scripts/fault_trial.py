"""The bad-input and fault battery, run as a user would: the `race` command
in subprocesses against bad files, bad paths, signals, a full disk and kill -9.

    python -m scripts.fault_trial                  # every case + 20 kill -9 trials
    python -m scripts.fault_trial --kills 5 --out /tmp/ft --json docs/results/fault_trial.json

Prints one row per case (case, expected, observed, ok) and the count; each kill -9
trial kills a training run at a random moment, resumes it (or, killed before its
first checkpoint, starts it again) and checks that the run finishes, that
metrics.csv is consistent (one row per step and phase, train or eval; the last at
the budget), that no ``.tmp`` file is left and that the best evaluation is never worse after the
resume. Cases that need what the machine lacks (``chattr +i``, a tmpfs mount) are
reported as skipped, with the reason.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import fcntl
import io
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
import traceback
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
TINY = [
    "learner.num_envs=1",
    "learner.num_steps=32",
    "learner.num_minibatches=1",
    "learner.update_epochs=1",
    "train.total_steps=64",
    "train.log_every=32",
    "train.eval_every=32",
    "train.checkpoint_every=32",
    "train.eval_episodes=1",
    "eval.episodes=1",
    "eval.max_steps=20",
]
#: The kill -9 trials' run: long enough to be killed mid-way, short enough for 20.
KILL_RUN = [
    "learner.num_envs=2",
    "learner.num_steps=32",
    "learner.num_minibatches=2",
    "learner.update_epochs=2",
    "train.total_steps=512",
    "train.log_every=64",
    "train.eval_every=128",
    "train.checkpoint_every=64",
    "train.eval_episodes=1",
    "eval.episodes=1",
    "eval.max_steps=40",
]


@dataclass
class Row:
    case: str
    expected: str
    observed: str
    ok: bool | None  # None: skipped

    @property
    def mark(self) -> str:
        return "skip" if self.ok is None else "ok" if self.ok else "FAIL"


@dataclass
class Proc:
    rc: int
    out: str
    err: str
    seconds: float

    @property
    def line(self) -> str:
        lines = [x for x in self.err.strip().splitlines() if not x.startswith("race: warning")]
        return lines[-1] if lines else ""

    def one_line(self, *needles: str) -> bool:
        """Exit 2, exactly one error line on stderr (no traceback), holding every needle."""
        errs = [x for x in self.err.splitlines() if x.startswith("race: error: ")]
        return (
            self.rc == 2
            and len(errs) == 1
            and "Traceback" not in self.err
            and all(n in errs[0] for n in needles)
        )


def sets(overrides: list[str]) -> list[str]:
    out: list[str] = []
    for o in overrides:
        out += ["--set", o]
    return out


def race(*args: str, timeout: float = 300, env: dict[str, str] | None = None) -> Proc:
    """``race ARGS`` in this process (``cli.main``, as the console script runs it),
    with its stdout and stderr captured: one import of torch for the whole battery.
    The cases with signals and kill -9 use :func:`start_race` (a real process)."""
    from racing.experiment.cli.main import main as race_main

    out, err = io.StringIO(), io.StringIO()
    t0 = time.monotonic()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = race_main(list(args))
        except SystemExit as exc:  # argparse errors
            rc = int(exc.code or 0) if not isinstance(exc.code, str) else 2
        except Exception:  # a traceback is what a user would see: keep it as observed
            err.write(traceback.format_exc())
            rc = 1
    return Proc(rc, out.getvalue(), err.getvalue(), time.monotonic() - t0)


def start_race(*args: str, log: Path) -> subprocess.Popen[str]:
    """``race ARGS`` as a real process (for signals and kill -9); stderr goes to ``log``."""
    with log.open("w") as err:
        return subprocess.Popen(
            [sys.executable, "-m", "racing.experiment.cli", *args],
            cwd=REPO,
            stdout=subprocess.DEVNULL,
            stderr=err,
            text=True,
            env={**os.environ, "PYTHONPATH": str(REPO)},
        )


def train(out: Path, *extra: str, overrides: list[str] = TINY, timeout: float = 300) -> Proc:
    return race("train", "--preset", "demo", "--out", str(out), "--no-progress", *extra,
                *sets(overrides), timeout=timeout)  # fmt: skip


def tree(root: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()
    }


def short(p: Proc) -> str:
    """The exit code and the last stderr line (the error), shortened."""
    text = p.line.removeprefix("race: error: ")
    return f"rc {p.rc}: {text[:110]}"


def checkpoint_step(path: Path) -> int | None:
    from robust_marl.common.checkpoint import load_checkpoint

    try:
        return int(load_checkpoint(path)["state"]["global_step"])
    except (ValueError, KeyError):
        return None


def metric_rows(run: Path) -> list[dict[str, str]]:
    if not (run / "metrics.csv").is_file():
        return []
    with (run / "metrics.csv").open(newline="") as fh:
        return list(csv.DictReader(fh))


def metrics_problem(run: Path, total: int) -> str | None:
    """Why metrics.csv is inconsistent, or None: steps never go back, one training row
    and one evaluation row per step at most, the last training row at the budget."""
    rows = metric_rows(run)
    if not rows:
        return "no rows"
    seen: set[tuple[int, str]] = set()
    last = -1
    for r in rows:
        step = int(float(r["global_step"]))
        phase = "eval" if r.get("eval/completion_pct") else "train"
        if (step, phase) in seen:
            return f"duplicate {phase} row at step {step}"
        if step < last:
            return f"step {step} after {last}"
        seen.add((step, phase))
        last = step
    if last != total:
        return f"last row at step {last}, budget {total}"
    return None


def best_score(run: Path) -> tuple[float, ...] | None:
    try:
        d = json.loads((run / "checkpoints" / "best.json").read_text())
        return tuple(-np.inf if v is None else float(v) for v in d["score"])
    except (OSError, ValueError, KeyError):
        return None


def leftovers(run: Path) -> list[str]:
    return [str(p.relative_to(run)) for p in run.rglob("*.tmp")] + [
        str(p.relative_to(run)) for p in run.rglob(".replaced")
    ]


# ---------------------------------------------------------------------- helpers for cases
@contextlib.contextmanager
def immutable(path: Path) -> Iterator[bool]:
    """``chattr +i`` on ``path`` for the block; yields False where it is not supported."""
    ok = shutil.which("chattr") is not None and (
        subprocess.run(["chattr", "+i", str(path)], capture_output=True).returncode == 0
    )
    try:
        yield ok
    finally:
        if ok:
            subprocess.run(["chattr", "-i", str(path)], capture_output=True)


@contextlib.contextmanager
def small_tmpfs(path: Path, size: str = "2m") -> Iterator[str | None]:
    """A tmpfs of ``size`` at ``path``; yields None on success, else why not."""
    path.mkdir(parents=True, exist_ok=True)
    p = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
        capture_output=True,
        text=True,
    )
    if p.returncode != 0:
        yield (p.stderr.strip().splitlines() or ["mount failed"])[-1]
        return
    try:
        yield None
    finally:
        subprocess.run(["umount", str(path)], capture_output=True)


def reward_file(folder: Path, name: str, body: str) -> Path:
    path = folder / f"{name}.py"
    path.write_text("def reward_function(params):\n" + body)
    return path


def track_file(folder: Path, name: str, change: Callable[[np.ndarray], np.ndarray]) -> Path:
    from racing.sim.track import get_track

    path = folder / f"{name}.npy"
    np.save(path, change(get_track("reinvent2018").to_array()))
    return path


# ---------------------------------------------------------------------- the battery
def cases(root: Path, base: Path) -> Iterator[Row]:
    """Every case of the battery; ``base`` is a finished tiny run to damage copies of."""

    def copy_run(name: str) -> Path:
        dst = root / name
        shutil.rmtree(dst, ignore_errors=True)
        shutil.copytree(base, dst)
        return dst

    files = root / "files"
    files.mkdir(exist_ok=True)

    # -- data lost
    run = copy_run("overwrite_bad")
    before = tree(run)
    nan = track_file(
        files, "nan", lambda a: np.where(np.arange(a.size).reshape(a.shape) == 9, np.nan, a)
    )
    p = train(run, "--overwrite", overrides=[*TINY, f"env.track={nan}"])
    yield Row("--overwrite with a NaN track", "exit 2, old run intact",
              f"{short(p)}; run intact: {tree(run) == before}",
              p.one_line("non-finite") and tree(run) == before)  # fmt: skip

    run = copy_run("overwrite_init_same")
    p = train(run, "--overwrite", "--init-from", str(run))
    yield Row("--overwrite --init-from the same run", "exit 0, trained from its checkpoint",
              f"rc {p.rc}; warm start said: {'warm start from' in p.out}; leftovers {leftovers(run)}",
              p.rc == 0 and "warm start from" in p.out and not leftovers(run))  # fmt: skip

    run = copy_run("resume_best")
    best = run / "checkpoints" / "best.pt"
    record = json.loads((run / "checkpoints" / "best.json").read_text())
    record["score"] = [1000.0, 1000.0, 0.0]  # unbeatable: best.pt must not change
    (run / "checkpoints" / "best.json").write_text(json.dumps(record))
    saved, n_rows = best.read_bytes(), len(metric_rows(run))
    p1 = race(
        "train", "--resume", "--out", str(run), "--no-progress", "--set", "train.total_steps=32"
    )
    same = best.read_bytes() == saved and len(metric_rows(run)) == n_rows
    yield Row("--resume with total_steps below the steps done", "exit 0, no new row, best.pt kept",
              f"rc {p1.rc}; rows {n_rows} -> {len(metric_rows(run))}; best.pt kept {same}",
              p1.rc == 0 and same)  # fmt: skip
    p2 = race(
        "train", "--resume", "--out", str(run), "--no-progress", "--set", "train.total_steps=128"
    )
    kept = best.read_bytes() == saved
    status = json.loads((run / "run.json").read_text())
    yield Row("--resume keeps the best", "best.pt replaced only by a better evaluation",
              f"rc {p2.rc}; best.pt kept {kept}; best_eval_step {status['best_eval_step']}",
              p2.rc == 0 and kept and status["best_eval_step"] == record["step"])  # fmt: skip

    # -- hangs and silence
    slow = reward_file(files, "slow", "    import time\n    time.sleep(2.0)\n    return 1.0\n")
    out = root / "slow_sigterm"
    shutil.rmtree(out, ignore_errors=True)
    errlog = root / "slow_sigterm.err"
    proc = start_race("train", "--preset", "demo", "--out", str(out), "--no-progress",
                      *sets([*TINY, f"env.reward={slow}"]), log=errlog)  # fmt: skip
    warned = False
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline and proc.poll() is None:
        if "is slow" in errlog.read_text():
            warned = True
            break
        time.sleep(0.1)
    err = errlog.read_text()
    yield Row("reward function taking 2 s per call", "a warning with the time per call",
              f"warned: {warned}" + (f" ({err.strip().splitlines()[-1][:90]})" if warned else ""),
              warned)  # fmt: skip
    last = out / "checkpoints" / "last.pt"
    mtime = last.stat().st_mtime_ns if last.exists() else 0
    t_sig = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    saved_after = None
    while proc.poll() is None and time.monotonic() - t_sig < 60:
        if saved_after is None and last.exists() and last.stat().st_mtime_ns != mtime:
            saved_after = time.monotonic() - t_sig
        time.sleep(0.02)
    if proc.poll() is None:
        proc.kill()
    proc.wait()
    took = time.monotonic() - t_sig
    if saved_after is None and last.exists() and last.stat().st_mtime_ns != mtime:
        saved_after = took
    err = errlog.read_text()
    step = checkpoint_step(out / "checkpoints" / "last.pt")
    stop = f"{saved_after:.1f} s" if saved_after is not None else "never"
    yield Row("SIGTERM during a 2 s reward call", "checkpoint within one step (< 4 s), exit 143",
              f"checkpoint saved {stop} after the signal (step {step}); rc {proc.returncode} "
              f"after {took:.1f} s; traceback {'Traceback' in err}",
              proc.returncode == 143 and saved_after is not None and saved_after < 4
              and step is not None and "Traceback" not in err)  # fmt: skip

    out = root / "two_signals"
    shutil.rmtree(out, ignore_errors=True)
    errlog = root / "two_signals.err"
    proc = start_race("train", "--preset", "demo", "--out", str(out), "--no-progress",
                      *sets([*TINY, f"env.reward={slow}"]), log=errlog)  # fmt: skip
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline and "is slow" not in errlog.read_text():
        time.sleep(0.1)  # training is under way (the first reward call has returned)
    proc.send_signal(signal.SIGTERM)
    time.sleep(0.02)
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=60)
    e = errlog.read_text()
    step = checkpoint_step(out / "checkpoints" / "last.pt")
    yield Row("two SIGTERMs in a row", "no traceback, a loadable checkpoint",
              f"rc {proc.returncode}; traceback {'Traceback' in e}; checkpoint step {step}; "
              f"{(e.strip().splitlines() or [''])[-1][:60]}",
              "Traceback" not in e and step is not None and proc.returncode in (130, 143))  # fmt: skip

    exits = reward_file(files, "exits", "    import sys\n    sys.exit(3)\n")
    p = train(root / "exits", overrides=[*TINY, f"env.reward={exits}"])
    yield Row("reward calls sys.exit(3)", "exit 2, one line naming file and step", short(p),
              p.one_line(str(exits), "sys.exit(3)", "step"))  # fmt: skip

    log = files / "lengths.txt"
    log.unlink(missing_ok=True)
    mut = reward_file(files, "mutates", f"    open({str(log)!r}, 'a').write(str(len(params['waypoints'])) + '\\n')\n"
                      "    del params['waypoints'][-7:]\n    return 1.0\n")  # fmt: skip
    p = train(root / "mutates", overrides=[*TINY, "train.total_steps=32", f"env.reward={mut}"])
    lengths = sorted(set(log.read_text().split())) if log.exists() else []
    yield Row("reward mutates params['waypoints']", "every call sees the full list",
              f"rc {p.rc}; lengths seen {lengths}", p.rc == 0 and len(lengths) == 1)  # fmt: skip

    text = reward_file(files, "text", "    return '1.0'\n")
    p = train(root / "text", overrides=[*TINY, f"env.reward={text}"])
    yield Row("reward returns the string '1.0'", "exit 2, not a real number", short(p),
              p.one_line(str(text), "not a real number"))  # fmt: skip

    p = train(root / "lr0", overrides=[*TINY, "learner.lr=0"])
    yield Row("learner.lr = 0", "exit 2 naming --set and the key", short(p),
              p.one_line("--set learner.lr=0", "learner.lr must be > 0"))  # fmt: skip

    big = track_file(files, "x10", lambda a: a * 10)
    p = train(root / "camera_big", overrides=[*TINY, f"env.track={big}", "env.observation=camera"])
    yield Row("track x10 with the camera", "exit 2 within seconds (texture bound)",
              f"{short(p)} ({p.seconds:.1f} s)", p.one_line("too large for the camera") and p.seconds < 60)  # fmt: skip
    x100 = track_file(files, "x100", lambda a: a * 100)
    p = train(
        root / "camera_x100", overrides=[*TINY, f"env.track={x100}", "env.observation=camera"]
    )
    yield Row(
        "track x100 with the camera", "exit 2 (width limit)", short(p), p.one_line("track width")
    )

    broken = files / "broken_import.py"
    broken.write_text("raise ImportError('nope')\n")
    out = root / "failed_start" / "run"
    shutil.rmtree(root / "failed_start", ignore_errors=True)
    p = train(out, overrides=[*TINY, f"env.reward={broken}"])
    gone = not (root / "failed_start").exists()
    yield Row("failed start (bad reward file)", "exit 2, nothing left behind",
              f"{short(p)}; left nothing: {gone}", p.one_line("importing failed") and gone)  # fmt: skip
    out.mkdir(parents=True)
    (out / "config.toml").write_text("name = 'left by an old crash'\n")
    p = train(out, overrides=[*TINY, "train.total_steps=32"])
    yield Row("retry into a directory with only config.toml", "starts without --overwrite",
              f"rc {p.rc}", p.rc == 0)  # fmt: skip

    # -- tracebacks before: tracks, paths, disk
    for name, change, needle in (
        ("x1e9", lambda a: a * 1e9, "from the origin"),
        ("x1000", lambda a: a * 1000, "spans"),
        ("x1e5", lambda a: a * 1e5, "from the origin"),
    ):
        path = track_file(files, name, change)
        p = train(root / f"track_{name}", overrides=[*TINY, f"env.track={path}"])
        yield Row(f"track coordinates {name}", "exit 2, one line naming the file", short(p),
                  p.one_line(str(path), needle) and not (root / f"track_{name}").exists())  # fmt: skip

    afile = files / "a_regular_file"
    afile.write_text("x")
    p = train(afile / "run")
    yield Row("--out under a regular file", "exit 2, one line", short(p), p.one_line("is a file"))
    p = train(afile)
    yield Row(
        "--out is a file", "exit 2, one line", short(p), p.one_line("is a file, not a directory")
    )

    frozen = root / "frozen"
    frozen.mkdir(exist_ok=True)
    with immutable(frozen) as ok:
        if not ok:
            reason = "chattr +i not supported here"
            yield Row("--out an immutable directory", "exit 2, one line", reason, None)
            yield Row("--out under an immutable parent", "exit 2, one line", reason, None)
            yield Row(
                "--video into an immutable directory", "exit 2 before the evaluation", reason, None
            )
        else:
            p = train(frozen)
            yield Row(
                "--out an immutable directory",
                "exit 2, one line",
                short(p),
                p.one_line(str(frozen)),
            )
            p = train(frozen / "sub" / "run")
            yield Row(
                "--out under an immutable parent",
                "exit 2, one line",
                short(p),
                p.one_line(str(frozen)),
            )
            p = race("eval", str(base), "--video", str(frozen / "v.mp4"))
            yield Row("--video into an immutable directory", "exit 2 before the evaluation",
                      short(p), p.one_line("--video") and "completion %" not in p.out)  # fmt: skip

    p = race("eval", str(base), "--video", str(afile / "v.mp4"))
    yield Row("--video under a file", "exit 2 before the evaluation", short(p),
              p.one_line("--video", "is a file") and "completion %" not in p.out)  # fmt: skip
    p = race("eval", str(base), "--json", str(afile / "e.json"))
    yield Row("--json under a file", "exit 2 before the evaluation", short(p),
              p.one_line("--json", "is a file") and "completion %" not in p.out)  # fmt: skip
    if Path("/dev/full").is_char_device():
        p = race("eval", str(base), "--json", "/dev/full")
        yield Row("--json that cannot be written (/dev/full)", "table printed, then exit 2",
                  f"{short(p)}; table printed {'completion %' in p.out}",
                  p.one_line("/dev/full", "No space") and "completion %" in p.out)  # fmt: skip
    else:
        yield Row(
            "--json that cannot be written (/dev/full)",
            "table printed, then exit 2",
            "no /dev/full",
            None,
        )

    mnt = root / "tiny_disk"
    with small_tmpfs(mnt) as why:
        if why is not None:
            yield Row("disk full while training (2 MB tmpfs)", "exit 2 naming the file, resumable",
                      f"no tmpfs: {why}", None)  # fmt: skip
        else:
            out = mnt / "run"
            filler = mnt / "filler"
            # Room for the config, the logs and one checkpoint, not for a second one
            # beside it (an atomic save writes the new file before removing the old).
            ckpt = (base / "checkpoints" / "last.pt").stat().st_size
            free = shutil.disk_usage(mnt).free
            filler.write_bytes(b"\0" * max(0, free - int(1.5 * ckpt) - 40_000))
            p = train(out, overrides=[*TINY, "train.total_steps=2048", "train.log_every=32"])
            intact = checkpoint_step(out / "checkpoints" / "last.pt")
            filler.unlink()
            r = race("train", "--resume", "--out", str(out), "--no-progress")
            yield Row("disk full while training (2 MB tmpfs)", "exit 2 naming the file, resumable",
                      f"{short(p)}; checkpoint step {intact}; resume rc {r.rc}",
                      p.one_line("No space left") and intact is not None and r.rc == 0)  # fmt: skip

    # -- misleading lines before
    txt = files / "text.npy"
    txt.write_text("x,y\n0,0\n")
    p = train(root / "txt_npy", overrides=[*TINY, f"env.track={txt}"])
    yield Row(
        "a text file named .npy",
        "exit 2, 'not a .npy file'",
        short(p),
        p.one_line("not a .npy file"),
    )
    one = track_file(
        files, "one_far", lambda a: np.where(np.arange(a.size).reshape(a.shape) == 6 * 17, 1e9, a)
    )
    p = train(root / "one_far", overrides=[*TINY, f"env.track={one}"])
    yield Row("one coordinate at 1e9", "exit 2 naming the row", short(p), p.one_line("row 17"))
    plus = track_file(files, "plus1e9", lambda a: a + 1e9)
    p = train(root / "plus1e9", overrides=[*TINY, f"env.track={plus}"])
    yield Row("all coordinates +1e9", "exit 2, too far from the origin (float32 physics)", short(p),
              p.one_line("from the origin"))  # fmt: skip
    p = train(root / "missing_reward", overrides=[*TINY, "env.reward=missing.py"])
    yield Row("missing reward file by --set", "blames --set", short(p),
              p.one_line("--set env.reward=missing.py", "not found"))  # fmt: skip
    for value, needle in (("-1e-3", "> 0"), ("nan", "finite"), ("1e6", "<= 1")):
        p = train(root / f"lr{value}", overrides=[*TINY, f"learner.lr={value}"])
        yield Row(f"learner.lr = {value}", "exit 2 naming --set and the key, no directory",
                  short(p), p.one_line(f"--set learner.lr={value}", needle)
                  and not (root / f"lr{value}").exists())  # fmt: skip
    p = train(root / "seed", "--seed", "-1")
    yield Row("--seed -1", "exit 2, one line", short(p), p.one_line("--seed must lie in"))
    latin = files / "latin1.toml"
    latin.write_bytes('description = "caf\u00e9"\n'.encode("latin-1"))
    p = race("train", "--preset", str(latin), "--out", str(root / "latin"))
    yield Row(
        "non-UTF-8 preset", "exit 2 naming the file", short(p), p.one_line(str(latin), "UTF-8")
    )
    p = train(root / "speed", overrides=[*TINY, "env.speed_range=[3.0, 1.0]"])
    yield Row("speed_range [3, 1]", "exit 2 naming --set and the key", short(p),
              p.one_line("--set env.speed_range", "env.speed_range"))  # fmt: skip
    p = train(root / "lr_name", overrides=[*TINY, "learner.learning_rate=1e-3"])
    yield Row("learner.learning_rate", "suggests learner.lr", short(p), p.one_line("'learner.lr'"))
    run = copy_run("corrupt_ckpt")
    last = run / "checkpoints" / "last.pt"
    last.write_bytes(last.read_bytes()[: last.stat().st_size // 2])
    p = race("eval", str(run))
    yield Row("a truncated checkpoint", "a short line, no torch advice", f"{short(p)} ({len(p.line)} chars)",
              p.one_line("truncated") and len(p.line) < 200 and "weights_only" not in p.err)  # fmt: skip

    # -- a start that fails at the first reward; run directories, numbers, names
    for body, needle in (("return None", "reward"), ("return 1e308", "beyond the bound")):
        run = copy_run(f"overwrite_reward_{body.split()[-1]}")
        before = tree(run)
        reward = reward_file(files, f"r_{body.split()[-1]}", body)
        p = train(run, "--overwrite", overrides=[*TINY, f"env.reward={reward}"])
        yield Row(f"--overwrite, a reward that does {body!r}", "exit 2, old run intact",
                  f"{short(p)}; run intact: {tree(run) == before}",
                  p.one_line(needle) and tree(run) == before)  # fmt: skip
    run = copy_run("distill_onto_teacher")
    before = tree(run)
    p = race("distill", "--teacher", str(run), "--out", str(run), "--overwrite")
    yield Row("distill --out the teacher --overwrite", "exit 2, teacher intact",
              f"{short(p)}; teacher intact: {tree(run) == before}",
              p.one_line("teacher") and tree(run) == before)  # fmt: skip
    run = copy_run("locked")
    with (run / ".lock").open("a") as held:
        fcntl.flock(held, fcntl.LOCK_EX)
        p = race("train", "--resume", "--out", str(run), "--no-progress")
    yield Row("--resume beside a writer holding the run", "exit 2, one line", short(p),
              p.one_line("another process is writing"))  # fmt: skip
    for setting in ("learner.hidden=[-1]", "learner.hidden=[100000, 100000]",
                    "train.total_steps=0", "name='/tmp/outside'"):  # fmt: skip
        p = train(root / "range", overrides=[*TINY, setting])
        yield Row(f"--set {setting}", "exit 2 naming --set, no directory", short(p),
                  p.one_line(f"--set {setting}") and not (root / "range").exists())  # fmt: skip
    p = train(root / "seed80", "--seed", str(2**80))
    yield Row("--seed 2**80", "exit 2, one line", short(p), p.one_line("--seed must lie in"))
    for flag, value in (("--iterations", "0"), ("--updates-per-sample", "nan")):
        p = race("distill", "--teacher", str(base), "--out", str(root / "st"), flag, value)
        yield Row(f"distill {flag} {value}", "exit 2, one line", short(p), p.one_line(flag))


def kill_trials(root: Path, n: int, seed: int) -> Iterator[Row]:
    """kill -9 at random moments, then --resume (or a fresh start without a checkpoint)."""
    rng = random.Random(seed)
    total = int(next(o for o in KILL_RUN if o.startswith("train.total_steps")).split("=")[1])
    # How long training takes here (after its start): the kill moments spread over it.
    probe = root / "kill_probe"
    shutil.rmtree(probe, ignore_errors=True)
    proc = start_race("train", "--preset", "demo", "--out", str(probe), "--no-progress",
                      *sets(KILL_RUN), log=root / "kill_probe.err")  # fmt: skip
    while proc.poll() is None and not (probe / "checkpoints" / "last.pt").exists():
        time.sleep(0.02)
    t_start = time.monotonic()
    proc.wait()
    train_seconds = max(1.0, time.monotonic() - t_start)
    print(f"(a kill trial's training takes {train_seconds:.1f} s here)", flush=True)
    for k in range(n):
        out = root / f"kill_{k:02d}"
        shutil.rmtree(out, ignore_errors=True)
        # One trial in five kills the start (building envs, the first checkpoint), the
        # others a moment of training: the first checkpoint marks the start of it.
        during_start = k % 5 == 0
        delay = rng.uniform(0.5, 8.0) if during_start else rng.uniform(0.0, train_seconds)
        proc = start_race("train", "--preset", "demo", "--out", str(out), "--no-progress",
                          *sets(KILL_RUN), log=root / f"kill_{k:02d}.err")  # fmt: skip
        t0 = time.monotonic()
        if not during_start:
            while proc.poll() is None and not (out / "checkpoints" / "last.pt").exists():
                time.sleep(0.02)
            t0 = time.monotonic()
        while proc.poll() is None and time.monotonic() - t0 < delay:
            time.sleep(0.02)
        killed_at = checkpoint_step(out / "checkpoints" / "last.pt")
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
        proc.wait()
        before = best_score(out)
        if (out / "checkpoints" / "last.pt").is_file():
            p = race("train", "--resume", "--out", str(out), "--no-progress")
            how = f"resumed from step {killed_at}"
        else:
            p = train(out, overrides=KILL_RUN)
            how = "no checkpoint yet: started again"
        status = json.loads((out / "run.json").read_text()) if (out / "run.json").is_file() else {}
        problem = metrics_problem(out, total)
        after = best_score(out)
        never_worse = before is None or (after is not None and after >= before)
        best_ok = (
            after is not None
            and checkpoint_step(out / "checkpoints" / "best.pt")
            == (json.loads((out / "checkpoints" / "best.json").read_text())["step"])
        )
        left = leftovers(out)
        ok = (
            p.rc == 0
            and status.get("status") == "finished"
            and status.get("global_step") == total
            and problem is None
            and not left
            and never_worse
            and best_ok
        )
        when = "of the start" if during_start else "into training"
        yield Row(
            f"kill -9 {delay:.1f} s {when} ({k + 1}/{n})",
            "resume finishes; metrics consistent; no .tmp; best never worse",
            f"{how}; {short(p) if p.rc else 'rc 0'}; {status.get('status')} at {status.get('global_step')}; "
            f"metrics {problem or 'consistent'}; leftovers {left or 'none'}; "
            f"best {'kept or better' if never_worse else 'WORSE'}",
            ok,
        )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--out", type=Path, default=Path("/tmp/fault_trial"), help="scratch folder")
    ap.add_argument("--kills", type=int, default=20, help="kill -9 trials (default 20)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the kill moments")
    ap.add_argument("--no-cases", action="store_true", help="only the kill -9 trials")
    ap.add_argument("--json", type=Path, help="also write the rows as JSON")
    args = ap.parse_args(argv)
    root = args.out.resolve()
    root.mkdir(parents=True, exist_ok=True)
    rows: list[Row] = []

    def emit(row: Row) -> None:
        rows.append(row)
        print(f"{row.mark:<5}{row.case:<46}| {row.expected:<48}| {row.observed}", flush=True)

    print(f"{'':<5}{'case':<46}| {'expected':<48}| observed")
    t0 = time.monotonic()
    if not args.no_cases:
        base = root / "base"
        shutil.rmtree(base, ignore_errors=True)
        p = train(base)
        if p.rc != 0:
            print(f"the base run failed: {p.err[-2000:]}", file=sys.stderr)
            return 1
        for row in cases(root, base):
            emit(row)
    for row in kill_trials(root, args.kills, args.seed):
        emit(row)
    passed = sum(r.ok is True for r in rows)
    failed = sum(r.ok is False for r in rows)
    skipped = sum(r.ok is None for r in rows)
    print(f"\n{passed} of {len(rows)} handled as documented, {failed} not, {skipped} skipped "
          f"({time.monotonic() - t0:.0f} s; load average {os.getloadavg()[0]:.1f})")  # fmt: skip
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        payload: dict[str, Any] = {
            "rows": [r.__dict__ for r in rows],
            "passed": passed,
            "failed": failed,
            "skipped": skipped,
            "load_average": os.getloadavg(),
        }
        args.json.write_text(json.dumps(payload, indent=2) + "\n")
    return 0 if failed == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
