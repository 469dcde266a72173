"""End-to-end training throughput from pixels on stage 1; prints one JSON object.

The stage1_camera_ppo race (reInvent 2018, three random boxes, 64x48 grayscale, two
frames, 4 envs), timed in one process, one thread, the set-ups alternated over
``--repeats`` rounds so that they share the machine's load alike:

* ``ppo_camera_critic`` (before): PPO with the
  value function on the camera too (its own CNN; ``--set
  env.observation=camera`` on the stage 1 preset);
* ``ppo_state_critic`` (after): the stage1_camera_ppo preset, the value function
  on the state vector + box features (``learner.critic_obs = "state"``), one CNN;
* ``ppo_state_critic_workers``: the same, its rollouts in 2 forked workers of 2 envs
  each (``train.rollout_workers = 2``), the update in this process;
* ``dagger``: ``race distill``'s loop (env steps with the teacher labelling and
  the student acting, batched across envs, plus its regression updates at the
  default 4 passes per sample; the teacher is an untrained state PPO, which
  costs the same);
* ``dagger_fit_threads``: the same, the fitting on two torch threads
  (``distill.fit_threads = 2``);
* ``dagger_env_processes``: the same, the sub-envs also stepping in processes of
  their own (``train.env_processes = true``): both cores all the time;
* ``dagger_fit_beside``: the same, fitting every 1,024 samples in a process of its
  own while the next ones are gathered (``distill.fit_every = 1024``);
* ``ppo_state_teacher``: the stage1_camera pipeline's teacher (state PPO, its preset
  stage1_camera_teacher) in one process, ``ppo_state_teacher_env_processes`` the same
  with its sub-envs in processes of their own, and ``ppo_state_teacher_workers`` with
  its rollouts in 2 forked workers of 2 envs each (``train.rollout_workers = 2``, as
  the preset has it).

Each row: env samples per second of wall clock and per CPU-second of this
process (the machine is shared: CPU time is the steadier figure), median over
the rounds, and the load average.

    .venv/bin/python -m benchmarks.bench_camera_training [--steps 2048] [--repeats 3]
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import resource
import statistics
import time
from typing import Any

import cv2
import numpy as np
import torch

from racing.experiment.config.learner_registry import LEARNERS
from racing.experiment.config.presets import load_preset
from racing.experiment.distill.single_car import make_distill_env
from racing.experiment.runs.env_factory import make_train_env
from racing.experiment.runs.learner_factory import build_learner
from racing.experiment.runs.ray_launch import _vector_envs
from robust_marl.algos.distill import DAggerConfig, Regressor, dagger
from robust_marl.algos.ppo import PPO, PPOConfig
from robust_marl.algos.ray_learners import RayPPO
from robust_marl.common.training import train


def config_for(case: str) -> dict[str, Any]:
    if case == "ppo_camera_critic":
        return load_preset("stage1_camera_ppo", ['learner.critic_obs=""', "env.object_features=0"])
    if case.startswith("ppo_state_teacher"):
        processes = case.endswith("env_processes")
        return load_preset(
            "stage1_camera_teacher",
            [f"train.env_processes={str(processes).lower()}", "train.rollout_workers=0"],
        )
    return load_preset("stage1_camera_ppo")


def children_cpu() -> float:
    """CPU seconds of this process's ended children (env subprocesses, once closed)."""
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return kids.ru_utime + kids.ru_stime


def time_ppo(case: str, steps: int) -> tuple[float, float, int]:
    config = config_for(case)
    env = make_train_env(config, [])
    learner: Any = None
    try:
        learner = build_learner(LEARNERS["ppo"], config, env)
        if case.endswith("_workers"):
            envs = functools.partial(_vector_envs, dict(config))
            learner = RayPPO(learner, envs, 2, sink=[], local=True)
        learner.setup(env)  # resets (and the camera's first frames) outside the timing
        w0, c0 = time.perf_counter(), time.process_time()
        result = train(learner, env, steps)  # whole rollouts: may pass ``steps``
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    finally:
        kids0 = children_cpu()
        if isinstance(learner, RayPPO):
            learner.close()  # the workers' CPU counts once they are reaped
        env.close()
    # Env subprocesses' CPU counts too (their set-up as well: a small overestimate).
    return wall, cpu + children_cpu() - kids0, result.global_step


def time_dagger(
    steps: int, fit_threads: int, processes: bool, fit_every: int = 0
) -> tuple[float, float, int]:
    config = load_preset("stage1_camera_ppo")
    venv = make_distill_env(config, 2, [], processes=processes)
    try:
        state = venv.single_observation_space.spaces["state"]
        teacher = PPO(state, venv.single_action_space, 4, PPOConfig())
        student = build_learner(LEARNERS["ppo"], config, venv)
        net = student.net
        dcfg = DAggerConfig(
            iterations=1, steps_per_iteration=steps, fit_threads=fit_threads, fit_every=fit_every
        )
        reg = Regressor(
            net.mean_action, [*net.pi_encoder.parameters(), *net.pi_head.parameters()], dcfg
        )

        def teach(obs: Any) -> Any:
            with torch.no_grad():
                return teacher.net.mean_action(torch.as_tensor(obs["state"])).numpy()

        w0, c0 = time.perf_counter(), time.process_time()
        data = dagger(venv, "camera", teach, reg, dcfg, frame_stack=2)
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    finally:
        kids0 = children_cpu()
        venv.close()
    return wall, cpu + children_cpu() - kids0, len(data)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2048, help="env steps per timing")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--only", default="", help="comma-separated rows (default: all)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    cv2.setNumThreads(1)
    cases: tuple[str, ...] = ("ppo_camera_critic", "ppo_state_critic", "ppo_state_critic_workers",
             "dagger", "dagger_fit_threads",
             "dagger_env_processes", "dagger_fit_beside", "ppo_state_teacher",
             "ppo_state_teacher_env_processes", "ppo_state_teacher_workers")  # fmt: skip
    if args.only:
        unknown = sorted(set(args.only.split(",")) - set(cases))
        if unknown:
            parser.error(f"--only: unknown rows {unknown}; rows are {', '.join(cases)}")
        cases = tuple(k for k in cases if k in args.only.split(","))
    walls: dict[str, list[float]] = {k: [] for k in cases}
    cpus: dict[str, list[float]] = {k: [] for k in cases}
    loads = [os.getloadavg()[0]]
    for _ in range(args.repeats):
        for case in cases:
            if case.startswith("dagger"):
                threads = 0 if case in ("dagger", "dagger_fit_beside") else 2
                fit_every = 1024 if case == "dagger_fit_beside" else 0
                wall, cpu, n = time_dagger(
                    args.steps, threads, case == "dagger_env_processes", fit_every
                )
            else:
                wall, cpu, n = time_ppo(case, args.steps)
            walls[case].append(n / wall)
            cpus[case].append(n / cpu)
            loads.append(os.getloadavg()[0])
    out = {
        "steps_per_timing": args.steps,
        "repeats": args.repeats,
        "threads": 1,
        "load_average_1min": [round(x, 2) for x in loads],
        "rows": {
            k: {
                "samples_per_s_wall": round(statistics.median(walls[k]), 1),
                "samples_per_cpu_s": round(statistics.median(cpus[k]), 1),
                "all_wall": [round(x, 1) for x in walls[k]],
            }
            for k in cases
        },
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    np.set_printoptions(precision=3)
    main()
