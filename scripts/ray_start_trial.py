"""Starts ``race train --ray`` N times and records how each start ended; prints JSON.

Each start is a tiny demo run on a local Ray cluster (``--workers 1``); a start is
clean when it exits 0, or exits 2 with one ``race: error:`` line and no traceback.
Run it beside a load (a training run, a test suite) to see whether Ray starts
reliably when the machine is busy, or let it make the load itself: ``--burners N``
starts up to N busy-loop processes (nice 0) that run whenever the 1-minute load
average is below ``--min-load``, waits until it reaches that (at most
``--warmup`` seconds), and ends them when the trial ends::

    .venv/bin/python -m scripts.ray_start_trial --starts 20 --out runs/ray_trial
    .venv/bin/python -m scripts.ray_start_trial --starts 20 --burners 4 --min-load 4
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


def one_start(out: Path, timeout: float) -> dict[str, object]:
    """One ``race train --ray`` start: exit code, stderr lines, traceback or not, load."""
    cmd = [sys.executable, "-m", "racing.experiment.cli", "train", "--preset", "demo",
           "--ray", "--workers", "1", "--out", str(out), "--overwrite", "--no-progress",
           "--set", "train.total_steps=256", "--set", "learner.num_steps=64"]  # fmt: skip
    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired as exc:
        text = exc.stderr.decode(errors="replace") if isinstance(exc.stderr, bytes) else ""
        return {
            "rc": None,
            "seconds": round(time.perf_counter() - t0, 1),
            "load_average_1min": round(load, 2),
            "timed_out": True,
            "clean": False,
            "stderr_head": text.splitlines()[:8],
        }
    err = [line for line in proc.stderr.splitlines() if line.strip()]
    errors = [line for line in err if line.startswith("race: error:")]
    crashed = any("Traceback" in line or "Check failed" in line for line in err)
    clean = (proc.returncode == 0 or (proc.returncode == 2 and len(errors) == 1)) and not crashed
    return {
        "rc": proc.returncode,
        "seconds": round(time.perf_counter() - t0, 1),
        "load_average_1min": round(load, 2),
        "stderr_lines": len(err),
        "error_line": errors[0] if errors else None,
        "traceback": crashed,
        "timed_out": False,
        "clean": clean,
        # The first lines of an unclean start's stderr, to see why it failed.
        "stderr_head": None if clean else err[:8],
    }


@contextmanager
def burners(count: int, min_load: float, warmup: float) -> Iterator[dict[str, bool]]:
    """Up to ``count`` busy-loop processes for the block's duration; yields
    ``{"running": ...}``, whether they run (not stopped) at the moment.

    The burners run only while the 1-minute load average is below ``min_load``
    (a thread stops them with SIGSTOP above it and resumes them below), so the
    load stays at about ``min_load`` on an idle machine without piling on top of
    a busy one. Waits (at most ``warmup`` seconds) for the load to reach
    ``min_load`` before the block starts. Each burner ends by itself when this
    process does (it watches its parent), and is ended here however the block ends.
    """
    loop = "import os\nparent = os.getppid()\nwhile os.getppid() == parent: pass"
    procs = [subprocess.Popen([sys.executable, "-c", loop]) for _ in range(count)]
    done = threading.Event()
    state = {"running": bool(count)}

    def steer() -> None:
        while not done.wait(2.0):
            want = os.getloadavg()[0] < min_load
            if count and want != state["running"]:
                for p in procs:
                    os.kill(p.pid, signal.SIGCONT if want else signal.SIGSTOP)
                state["running"] = want

    thread = threading.Thread(target=steer, daemon=True)
    thread.start()
    try:
        deadline = time.monotonic() + warmup
        while count and os.getloadavg()[0] < min_load and time.monotonic() < deadline:
            time.sleep(2.0)
        yield state
    finally:
        done.set()
        thread.join()
        for p in procs:
            os.kill(p.pid, signal.SIGCONT)
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def main() -> None:
    # A SIGTERM ends the trial through the ``finally`` blocks (the burners with it).
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--starts", type=int, default=20)
    parser.add_argument("--out", type=Path, default=Path("runs/ray_trial"))
    parser.add_argument("--burners", type=int, default=0, help="busy-loop processes to run")
    parser.add_argument("--min-load", type=float, default=0.0, help="1-minute load to wait for")
    parser.add_argument("--warmup", type=float, default=180.0, help="longest wait for it, s")
    parser.add_argument("--timeout", type=float, default=600.0, help="longest start, s")
    args = parser.parse_args()
    starts: list[dict[str, object]] = []
    try:
        with burners(args.burners, args.min_load, args.warmup) as state:
            for i in range(args.starts):
                running = state["running"]
                one = one_start(args.out / f"start{i}", args.timeout)
                starts.append({**one, "burners_running": running})
                print(f"start {i}: {starts[-1]}", file=sys.stderr, flush=True)
    finally:  # the starts so far, also when the trial is stopped
        summarise(args.burners, starts)


def summarise(burner_count: int, starts: list[dict[str, object]]) -> None:
    """Prints the trial's JSON: counts, then every start."""
    loads = [float(s["load_average_1min"]) for s in starts]  # type: ignore[arg-type]
    summary = {
        "starts": len(starts),
        "burners": burner_count,
        "cores": os.cpu_count(),
        "clean": sum(bool(s["clean"]) for s in starts),
        "finished": sum(s["rc"] == 0 for s in starts),
        "finished_without_traceback": sum(s["rc"] == 0 and not s.get("traceback") for s in starts),
        "timed_out": sum(bool(s["timed_out"]) for s in starts),
        "starts_at_load_4_or_more": sum(load >= 4.0 for load in loads),
        "load_min_max": [min(loads, default=0.0), max(loads, default=0.0)],
        "results": starts,
    }
    print(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
