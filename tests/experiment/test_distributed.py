"""Rollout workers on Ray, in one local cluster (2 CPUs).

Starting a cluster takes seconds, so one test starts it and runs every check
that needs it in turn (pytest-xdist would give separate tests separate clusters).

PPO on Ray gives the parameters of one process; a worker killed mid-rollout is
restarted and the run goes on; MADDPG's workers fill the learner's buffer with
its update-to-data ratio; ``race train --ray`` trains and evaluates; Ray stops
leaving no process behind; runs without ``--ray`` never import Ray.
"""

from __future__ import annotations

import functools
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch

from racing.experiment.cli.main import main
from robust_marl.algos.maddpg import MADDPG, MADDPGConfig
from robust_marl.algos.ppo import PPO, PPOConfig, make_vector_env
from robust_marl.algos.ray_learners import RayOffPolicy, RayPPO, split_envs
from robust_marl.common.ray_rollouts import WorkerPool, start_ray, stop_ray
from robust_marl.common.toy_envs import MeetAtTargetEnv, ReachTargetEnv
from robust_marl.common.training import train
from robust_marl.errors import ConfigError
from robust_marl.robust.experiments import job_dir, run_jobs, write_json
from tests.budgets import TINY_PPO, sets
from tests.paths import REPO

PPO_CFG = PPOConfig(num_steps=16, update_epochs=2, num_minibatches=2, seed=3)


class DieOnce(gym.Wrapper[Any, Any, Any, Any]):
    """Kills its own process at its ``at``-th step, unless ``marker`` exists (then a
    restarted worker runs on): a worker dying mid-rollout, once."""

    def __init__(self, env: gym.Env[Any, Any], marker: Path, at: int) -> None:
        super().__init__(env)
        self.marker, self.at, self.steps = marker, at, 0

    def step(self, action: Any) -> Any:
        self.steps += 1
        if self.steps == self.at and not self.marker.exists():
            self.marker.touch()
            os.kill(os.getpid(), signal.SIGKILL)
        return self.env.step(action)


def toy_envs(
    die: tuple[Path, int] | None, first: int, count: int, records: list[dict[str, float]]
) -> Any:
    """Sub-envs ``first..`` of a ReachTarget vector env (worker 0's first one may die)."""

    def one(i: int) -> gym.Env[Any, Any]:
        env: gym.Env[Any, Any] = ReachTargetEnv(horizon=10)
        return DieOnce(env, *die) if die is not None and i == 0 else env

    return make_vector_env([functools.partial(one, first + i) for i in range(count)])


def toy_parallel(worker: int, records: list[dict[str, float]]) -> Any:
    return MeetAtTargetEnv(horizon=12)


def marked_job(method: str, seed: int, settings: Any) -> dict[str, Any]:
    """An experiment job that leaves a mark of every run (it runs in another process)."""
    (Path(settings) / f"ran_{method}_{seed}").touch()
    return {"value": seed * 10.0, "pid": os.getpid()}


def check_experiment_jobs_on_ray(tmp_path: Path) -> None:
    """``run_jobs(..., ray=...)``: every job a Ray task; finished ones are not redone."""
    jobs = [(m, s) for s in range(2) for m in ("maddpg", "robust")]
    out = tmp_path / "exp"
    write_json(job_dir(out, "maddpg", 0) / "result.json", {"value": -1.0, "method": "maddpg"})
    results = run_jobs(marked_job, jobs, str(tmp_path), out, log=lambda _: None, ray="auto")
    assert [r["value"] for r in results] == [-1.0, 0.0, 10.0, 10.0]
    assert sorted(p.name for p in tmp_path.glob("ran_*")) == [
        "ran_maddpg_1", "ran_robust_0", "ran_robust_1"
    ]  # fmt: skip
    assert all(r["pid"] != os.getpid() for r in results[1:])
    assert (job_dir(out, "robust", 1) / "result.json").is_file()


class Niceness:
    """A worker's object that says its process's niceness."""

    def __init__(self, index: int, sleep: float = 0.0) -> None:
        time.sleep(sleep)

    def niceness(self) -> int:
        return os.nice(0)


def check_workers_start_at_the_drivers_niceness() -> None:
    """Ray would put its workers at nice +15, where they starve behind other work."""
    pool = WorkerPool(Niceness, 1)
    try:
        assert pool.call_all("niceness", [()]) == [os.nice(0)]
    finally:
        pool.shutdown()


def check_workers_that_do_not_start_are_one_line() -> None:
    with pytest.raises(ConfigError, match=r"^ray: 1 of 1 workers had not started after 1 s"):
        WorkerPool(functools.partial(Niceness, sleep=60.0), 1, start_timeout=1.0)


def _cluster_pids(temp: Path) -> set[int]:
    """Processes whose command line names the cluster's directory, and their descendants."""
    parents: dict[int, int] = {}
    roots: set[int] = set()
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            cmd = (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            ppid = int((proc / "stat").read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            continue
        parents[int(proc.name)] = ppid
        if str(temp) in cmd:
            roots.add(int(proc.name))
    found = set(roots)
    changed = True
    while changed:
        changed = False
        for pid, ppid in parents.items():
            if ppid in found and pid not in found:
                found.add(pid)
                changed = True
    return found


@pytest.fixture
def cluster(tmp_path_factory: pytest.TempPathFactory) -> Any:
    """A local cluster of 2 CPUs, without token auth, its files in a temp dir."""
    temp = tmp_path_factory.mktemp("ray")
    old = os.environ.get("RAY_AUTH_MODE")
    assert start_ray(num_cpus=2, temp_dir=temp, auth="disabled")
    yield temp
    stop_ray()  # a no-op when the test already stopped it
    if old is None:
        os.environ.pop("RAY_AUTH_MODE", None)
    else:
        os.environ["RAY_AUTH_MODE"] = old


def _params(learner: PPO) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone() for k, v in learner.net.named_parameters()}


def test_split_envs() -> None:
    assert split_envs(5, 2) == [(0, 3), (3, 2)]
    assert split_envs(4, 4) == [(0, 1), (1, 1), (2, 1), (3, 1)]


def check_ppo_on_ray_same_parameters_and_restart(tmp_path: Path) -> None:
    """Same seed, same 8 envs: one process vs 2 workers x 4 envs, 3 updates.

    Bit for bit here: each worker's network batch has 4 rows, where MKL's matrix
    product rounds as it does on the full batch (below 4 rows it takes another
    kernel and the last bits may differ; the docs say so).

    Then worker 0's first env kills its process during the 4th rollout: Ray
    restarts the worker, retries the call, and the run reaches its budget with
    one restart counted while worker 1 keeps its process."""
    single_env = toy_envs(None, 0, 8, [])
    single = PPO.from_env(single_env, PPO_CFG)
    train(single, single_env, 3 * 16 * 8)
    marker = tmp_path / "died"
    factory = functools.partial(toy_envs, (marker, 3 * 16 + 5))
    ray_ppo = RayPPO(PPO.from_env(single_env, PPO_CFG), factory, 2)
    try:
        train(ray_ppo, None, 3 * 16 * 8)
        before = ray_ppo.pool.pids()
        # A local cluster is one node: both workers report the same node id.
        assert len(set(ray_ppo.pool.nodes())) == 1
        assert ray_ppo.global_step == single.global_step == 3 * 16 * 8
        a, b = _params(single), _params(ray_ppo.learner)
        assert all(torch.equal(a[k], b[k]) for k in a), {k: (a[k] - b[k]).abs().max() for k in a}
        # Learning happened (the comparison is not between two untouched networks).
        fresh = _params(PPO.from_env(single_env, PPO_CFG))
        assert any(not torch.equal(a[k], fresh[k]) for k in a)
        assert ray_ppo.restarts == 0 and not marker.exists()
        result = train(ray_ppo, None, 5 * 16 * 8)
        after = ray_ppo.pool.pids()
    finally:
        ray_ppo.close()
    assert marker.exists()
    assert result.global_step == 5 * 16 * 8
    assert ray_ppo.restarts == 1
    assert after[0] != before[0] and after[1] == before[1]


def check_maddpg_on_ray_fills_the_buffer() -> None:
    """2 workers, chunks of 16 steps: every step lands in the buffer and the learner
    makes the updates one process makes for as many steps."""
    cfg = MADDPGConfig(learning_starts=32, train_every=4, batch_size=16, seed=1)
    learner = MADDPG.from_env(MeetAtTargetEnv(horizon=12), cfg)
    wrapped = RayOffPolicy(learner, toy_parallel, 2, chunk=16)
    try:
        train(wrapped, None, 128)
    finally:
        wrapped.close()
    assert learner.global_step == 128
    assert len(learner.buffer) == 128  # every transition stored, none lost to the chunks
    assert learner.updates == 128 // 4 - 31 // 4  # steps 32, 36, ..., 128
    single = MADDPG.from_env(MeetAtTargetEnv(horizon=12), cfg)
    train(single, MeetAtTargetEnv(horizon=12), 128)
    assert single.updates == learner.updates
    batch = learner.buffer.gather(np.flatnonzero(learner.buffer._valid))
    # The next observation of a chunk's last step is the observation that followed it.
    assert torch.all(batch.next_obs["agent_0"].abs() <= 1.0)


def check_race_train_ray(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``race train --preset demo --ray --workers 2`` trains, logs Ray's costs, evaluates."""
    out = tmp_path / "demo"
    args = ["train", "--preset", "demo", "--ray", "--workers", "2", "--out", str(out)]
    assert main([*args, *sets(TINY_PPO), "--no-progress"]) == 0
    status = json.loads((out / "run.json").read_text())
    assert status["status"] == "finished" and status["global_step"] == 256
    assert status["last_eval"]["completion_pct"] >= 0
    header = (out / "metrics.csv").read_text().splitlines()[0]
    assert "ray/rollout_s" in header and "train/steps_per_s" in header
    assert "ray: 2 rollout workers" in capsys.readouterr().out
    # A run trained on Ray resumes without it (the checkpoint is PPO's own).
    more = ["--set", "train.total_steps=384", "--no-progress"]
    assert main(["train", "--resume", "--out", str(out), *more]) == 0
    assert json.loads((out / "run.json").read_text())["global_step"] == 384


def check_too_many_workers_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    args = ["train", "--preset", "demo", "--ray", "--workers", "3", "--out", str(tmp_path / "r")]
    assert main([*args, *sets([*TINY_PPO, "learner.num_envs=4"])]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("race: error: ray: 3 workers x 1 CPU need 3 CPUs") and "\n" not in err


def check_shutdown_leaves_no_process(cluster: Path) -> None:
    """Last in the module: stopping Ray ends every process of the cluster."""
    running = _cluster_pids(cluster)
    assert running, "found no process of the test cluster to watch"
    stop_ray()
    deadline = time.monotonic() + 15
    while (left := running & _cluster_pids(cluster)) and time.monotonic() < deadline:
        time.sleep(0.2)
    left = {p for p in left if Path(f"/proc/{p}").exists()}
    assert not left, f"processes left after ray.shutdown(): {sorted(left)}"


def test_runs_without_ray_never_import_it() -> None:
    code = (
        "import sys; import racing.experiment.cli.main, racing.experiment.runs.train_loop, "
        "racing.experiment.runs.ray_launch, robust_marl.algos.ray_learners; "
        "sys.exit('ray' in sys.modules)"
    )
    subprocess.run([sys.executable, "-c", code], cwd=REPO, check=True)


@pytest.mark.slow
@pytest.mark.timeout(900)  # seconds on an idle machine, minutes on one shared by many jobs
def test_on_a_local_cluster(
    cluster: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    timings = {}
    t0 = time.perf_counter()
    (tmp_path / "ppo").mkdir()
    check_workers_start_at_the_drivers_niceness()
    check_workers_that_do_not_start_are_one_line()
    check_ppo_on_ray_same_parameters_and_restart(tmp_path / "ppo")
    timings["ppo"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    check_maddpg_on_ray_fills_the_buffer()
    timings["maddpg"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    (tmp_path / "cli").mkdir()
    check_race_train_ray(tmp_path / "cli", capsys)
    check_too_many_workers_is_one_line(tmp_path / "cli", capsys)
    timings["cli"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    (tmp_path / "jobs").mkdir()
    check_experiment_jobs_on_ray(tmp_path / "jobs")
    timings["jobs"] = time.perf_counter() - t0
    check_shutdown_leaves_no_process(cluster)
    print(timings)


def test_ray_workers_build_the_training_envs_of_a_privileged_critic() -> None:
    """A camera run whose value function reads the state trains on observation "camera_state";
    the workers' envs must give the learner that same Dict, not the camera alone."""
    from racing.experiment.config.presets import load_preset
    from racing.experiment.runs.env_factory import make_train_env
    from racing.experiment.runs.ray_launch import _vector_envs

    config = load_preset("stage1_camera_ppo", ["learner.num_envs=1"])
    here = make_train_env(config, [])
    there = _vector_envs(config, 0, 1, [])
    try:
        assert set(here.single_observation_space.spaces) == {"camera", "state"}
        assert there.single_observation_space == here.single_observation_space
    finally:
        here.close()
        there.close()
