"""Rollout workers as forked processes (no Ray): PPO gives the parameters of one
process, MADDPG's workers fill its buffer at its update-to-data ratio, and a worker
that fails or dies is one line in the caller."""

from __future__ import annotations

import functools
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

from robust_marl.algos.maddpg import MADDPG, MADDPGConfig
from robust_marl.algos.ppo import PPO, PPOConfig
from robust_marl.algos.ray_learners import RayOffPolicy, RayPPO
from robust_marl.common.process_pool import ProcessPool, WorkerProcessError
from robust_marl.common.toy_envs import MeetAtTargetEnv
from robust_marl.common.training import train
from robust_marl.errors import ConfigError
from tests.experiment.test_distributed import toy_envs, toy_parallel
from tests.paths import REPO

PPO_CFG = PPOConfig(num_steps=16, update_epochs=2, num_minibatches=2, seed=3)


def _params(learner: PPO) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone() for k, v in learner.net.named_parameters()}


def test_ppo_on_local_workers_gives_the_parameters_of_one_process() -> None:
    """Same seed, same 8 envs: one process against 2 forked workers x 4 envs, 3 updates
    (bit for bit: 4 rows per worker batch, where the matrix product rounds as on 8)."""
    single_env = toy_envs(None, 0, 8, [])
    single = PPO.from_env(single_env, PPO_CFG)
    train(single, single_env, 3 * 16 * 8)
    records: list[dict[str, float]] = []
    local = RayPPO(PPO.from_env(single_env, PPO_CFG), functools.partial(toy_envs, None), 2,
                   sink=records, local=True)  # fmt: skip
    try:
        train(local, None, 3 * 16 * 8)
        pids = local.pool.pids()
    finally:
        local.close()
    assert len(set(pids)) == 2 and os.getpid() not in pids
    a, b = _params(single), _params(local.learner)
    assert all(torch.equal(a[k], b[k]) for k in a), {k: (a[k] - b[k]).abs().max() for k in a}
    fresh = _params(PPO.from_env(single_env, PPO_CFG))
    assert any(not torch.equal(a[k], fresh[k]) for k in a)  # learning happened


def test_maddpg_on_local_workers_fills_the_buffer_at_its_update_ratio() -> None:
    cfg = MADDPGConfig(learning_starts=32, train_every=4, batch_size=16, seed=1)
    learner = MADDPG.from_env(MeetAtTargetEnv(horizon=12), cfg)
    wrapped = RayOffPolicy(learner, toy_parallel, 2, chunk=16, local=True)
    try:
        train(wrapped, None, 128)
    finally:
        wrapped.close()
    assert learner.global_step == 128 and len(learner.buffer) == 128
    assert learner.updates == 128 // 4 - 31 // 4  # steps 32, 36, ..., 128


class _Echo:
    def __init__(self, index: int) -> None:
        self.index = index

    def echo(self, x: Any) -> Any:
        return (self.index, x)

    def fail(self) -> None:
        raise ValueError("bad rollout")

    def die(self) -> None:
        os.kill(os.getpid(), signal.SIGKILL)


def _broken(index: int) -> Any:
    raise RuntimeError(f"no envs for worker {index}")


def test_results_come_back_in_order_and_failures_are_one_line() -> None:
    pool = ProcessPool(_Echo, 2)
    try:
        refs = [pool.call(i % 2, "echo", i) for i in range(5)]
        first = pool.wait_one(refs)
        assert first in refs
        assert pool.get(refs) == [(i % 2, i) for i in range(5)]
        assert pool.call_all("echo", [("a",), ("b",)]) == [(0, "a"), (1, "b")]
        with pytest.raises(WorkerProcessError, match="ValueError: bad rollout") as err:
            pool.get(pool.call(1, "fail"))
        assert "\n" not in str(err.value) and "ValueError" in err.value.worker_traceback
        assert pool.get(pool.call(1, "echo", np.arange(3)))[1].tolist() == [0, 1, 2]  # lives on
        with pytest.raises(WorkerProcessError, match="rollout worker 0 died"):
            pool.get(pool.call(0, "die"))
    finally:
        pool.shutdown(timeout=2.0)
    with pytest.raises(WorkerProcessError, match="rollout worker 0: RuntimeError: no envs"):
        ProcessPool(_broken, 2)
    with pytest.raises(ConfigError, match="must be >= 1"):
        ProcessPool(_Echo, 0)


def test_workers_end_with_their_parent_even_after_kill_9(tmp_path: Path) -> None:
    """A parent killed outright leaves no worker behind: the workers hold no copy of
    the parent's pipe ends, so their next read ends them."""
    script = (
        "import sys, time\n"
        "from robust_marl.common.process_pool import ProcessPool\n"
        "from tests.algos.test_process_pool import _Echo\n"
        "pool = ProcessPool(_Echo, 2)\n"
        "print(*pool.pids(), flush=True)\n"
        "time.sleep(60)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", script], cwd=REPO, stdout=subprocess.PIPE,
                            text=True)  # fmt: skip
    assert proc.stdout is not None
    pids = [int(p) for p in proc.stdout.readline().split()]
    assert len(pids) == 2
    proc.kill()
    proc.wait()
    deadline = time.monotonic() + 10
    while any(Path(f"/proc/{p}").exists() and _alive(p) for p in pids):
        assert time.monotonic() < deadline, f"workers {pids} outlived their parent"
        time.sleep(0.05)


def _alive(pid: int) -> bool:
    """Running, not a zombie waiting for init to reap it."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(") ", 1)[1][0]
    except (FileNotFoundError, IndexError):
        return False
    return state != "Z"
