"""The tiny training budgets the tests run ``race`` with, and the helpers that pass
them (``--set``) and read what a run wrote (``metrics.csv``).

One module, so every test file that trains takes its budget from here rather
than from another test module.
"""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

from scripts.fault_trial import TINY
from tests.paths import REPO

# Small enough to run in seconds, large enough to log, evaluate and checkpoint.
TINY_PPO = [
    "learner.num_envs=2",
    "learner.num_steps=64",
    "learner.update_epochs=2",
    "train.total_steps=256",
    "train.log_every=128",
    "train.eval_every=128",
    "train.checkpoint_every=128",
    "train.eval_episodes=1",
    "eval.episodes=1",
    "eval.max_steps=30",
]
TINY_MADDPG = [
    "learner.learning_starts=64",
    "learner.batch_size=32",
    "learner.train_every=4",
    "train.total_steps=160",
    "train.log_every=80",
    "train.eval_every=80",
    "train.checkpoint_every=80",
    "train.eval_episodes=1",
    "eval.episodes=1",
    "eval.max_steps=30",
    "env.max_steps=60",
]
TINY_MAPPO = [
    "learner.num_steps=64",
    "learner.update_epochs=2",
    "train.total_steps=128",
    "train.log_every=64",
    "train.eval_every=64",
    "train.checkpoint_every=64",
    "train.eval_episodes=1",
    "eval.episodes=1",
    "eval.max_steps=30",
    "env.max_steps=60",
]


def sets(overrides: list[str]) -> list[str]:
    """``--set KEY=VALUE`` arguments for every override."""
    out: list[str] = []
    for o in overrides:
        out += ["--set", o]
    return out


def read_csv(path: Path) -> list[dict[str, str]]:
    """The rows of a run's metrics.csv."""
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


# One PPO rollout of 32 steps a round (the fault trial's budget): the fault tests train,
# stop, damage and resume it.
TINY_DEMO = TINY


def train_demo(out: Path, *extra: str, overrides: list[str] = TINY_DEMO) -> int:
    """``race train --preset demo`` into ``out`` with a tiny budget; its exit code."""
    from racing.experiment.cli.main import main

    return main(["train", "--preset", "demo", "--out", str(out), "--no-progress", *extra,
                 *sets(overrides)])  # fmt: skip


def run_files(root: Path) -> dict[str, bytes]:
    """Every file of a run directory but its TensorBoard logs, by relative path."""
    return {
        str(p.relative_to(root)): p.read_bytes()
        for p in sorted(root.rglob("*"))
        if p.is_file() and "tensorboard" not in p.parts
    }


def train_demo_process(out: Path, overrides: list[str]) -> subprocess.Popen[str]:
    """``race train --preset demo`` into ``out`` in a process of its own (to hold its
    lock or stop it while a test watches), run from this checkout and with it first on
    the path."""
    return subprocess.Popen(
        [sys.executable, "-m", "racing.experiment.cli", "train", "--preset", "demo", "--out",
         str(out), "--no-progress", *sets(overrides)],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "PYTHONPATH": str(REPO)},
    )  # fmt: skip


def fine_tune(run: Path, out: Path, overrides: list[str]) -> int:
    """``race train`` of ``run``'s own config into ``out``, warm-started from ``run``
    (``--init-from``); its exit code."""
    from racing.experiment.cli.main import main

    return main(["train", "--preset", str(run / "config.toml"), "--out", str(out),
                 "--no-progress", "--init-from", str(run), *sets(overrides)])  # fmt: skip
