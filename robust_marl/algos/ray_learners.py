"""PPO and MADDPG with their env steps in Ray actors (:mod:`robust_marl.common.ray_rollouts`).

Both wrappers keep the learner as it is (its update, checkpoints, evaluation)
and replace only where the env steps run; each is a :class:`Learner` for
:func:`robust_marl.common.training.train` and passes every other attribute to
the learner it wraps, so callbacks, evaluation and checkpoints see the learner.
Checkpoints are the learner's own: a run trained on Ray resumes with or without
Ray and the other way round.

**PPO** (:class:`RayPPO`), synchronous and on-policy: the ``num_envs`` envs are
split over the workers (worker ``w`` holds a contiguous block of them). Every
update the learner puts its network's weights in the object store once
(the broadcast), draws the rollout's exploration noise from its own generator
exactly as one process would, and calls every worker once; each steps its
envs ``num_steps`` times with its copy of the policy and returns the rollout
(observations, actions, log-probabilities, values, rewards, dones). The
learner joins the blocks, computes GAE and updates as in one process. Its envs
are reset with the seeds one process gives them (sub-env ``i``: ``seed + i``),
so with the same seed and ``num_envs`` the rollouts are the same as without Ray
and so are the parameters, up to float rounding: a worker runs the network on
its block of observations, and a matrix product over fewer rows may round
differently (MKL takes another kernel below 4 rows), which is the only
difference (see ``tests/experiment/test_distributed.py``).

**MADDPG and the robust learner** (:class:`RayOffPolicy`), asynchronous and
off-policy: every worker holds one env and a copy of the actors and steps it
``chunk`` joint steps per call (uniform random actions before
``learning_starts``, then the actors plus Gaussian noise); the learner adds
each chunk to its replay buffer as it arrives, makes the updates those steps
are owed (``updates_per_round`` every ``train_every`` env steps, the same
update-to-data ratio as one process), and hands the worker new actor weights
when ``push_every`` updates have passed since the last push. What differs from
one process: the exploration noise and episode seeds come from each worker's
own generator, the actors that explore are up to ``push_every`` updates plus
one chunk older than the learner's, updates come in bursts after each chunk
rather than after every step, and the buffer interleaves the workers' chunks.
So a run is reproducible in its settings, not step for step.
"""

from __future__ import annotations

import dataclasses
import functools
import os
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch

from robust_marl.algos.maddpg import MADDPG
from robust_marl.algos.ppo import PPO, PPOConfig
from robust_marl.common.process_pool import ProcessPool
from robust_marl.common.ray_rollouts import Stopwatch, WorkerPool, was_restarted
from robust_marl.common.training import StepReport
from robust_marl.errors import ConfigError

#: ``make_envs(first, count, records)``: a SAME_STEP vector env of sub-envs
#: ``first .. first + count - 1``; wrappers may append episode records to ``records``.
MakeVectorEnv = Callable[[int, int, list[dict[str, float]]], Any]
#: ``make_env(worker, records)``: one ParallelEnv for worker ``worker``.
MakeParallelEnv = Callable[[int, list[dict[str, float]]], Any]


def split_envs(num_envs: int, workers: int) -> list[tuple[int, int]]:
    """(first, count) of each worker's block of envs, as even as possible."""
    if not 1 <= workers <= num_envs:
        raise ConfigError(f"ray: PPO needs 1 <= workers <= num_envs ({num_envs}), got {workers}")
    base, extra = divmod(num_envs, workers)
    out, first = [], 0
    for w in range(workers):
        count = base + (w < extra)
        out.append((first, count))
        first += count
    return out


def _cat_steps(parts: list[Any], dim: int) -> Any:
    """Join per-worker tensors (or dicts of them) along the env axis ``dim``."""
    if isinstance(parts[0], dict):
        return {k: torch.cat([p[k] for p in parts], dim=dim) for k in parts[0]}
    return torch.cat(parts, dim=dim)


# ---------------------------------------------------------------------- both workers
class _Worker:
    """What the PPO and the off-policy workers do alike: the episode records their envs
    append to, handed over with each sample, and closing the env."""

    env: Any

    def __init__(self) -> None:
        self.records: list[dict[str, float]] = []

    def _report(self, t0: float, restarted: bool, **sample: Any) -> dict[str, Any]:
        """``sample`` with the records since the last one, the seconds since ``t0``,
        whether Ray restarted this worker, and its process id."""
        records, self.records[:] = list(self.records), []
        return {
            **sample,
            "records": records,
            "seconds": time.perf_counter() - t0,
            "restarted": restarted,
            "pid": os.getpid(),
        }

    def close(self) -> None:
        """Close the worker's env."""
        self.env.close()


# ---------------------------------------------------------------------- PPO
class PPOWorker(_Worker):
    """Inside an actor: a block of envs and a PPO copy whose policy steps them."""

    def __init__(
        self,
        make_envs: MakeVectorEnv,
        first: int,
        count: int,
        obs_space: Any,
        action_space: Any,
        config: PPOConfig,
    ) -> None:
        super().__init__()
        self.first = first
        self.env = make_envs(first, count, self.records)
        self.ppo = PPO(obs_space, action_space, count, config)
        self.started = False
        self.restarted = was_restarted()

    def rollout(
        self,
        weights: Mapping[str, torch.Tensor],
        noise: torch.Tensor,
        seed: int | None,
        fresh_seed: int,
    ) -> dict[str, Any]:
        """One rollout with ``weights``; ``seed``: reset first (sub-env ``i``: ``seed + i``).

        A worker restarted by Ray has lost its episodes: it resets with ``fresh_seed``."""
        t0 = time.perf_counter()
        restarted, self.restarted = self.restarted, False
        if seed is not None:
            self.ppo.reset_envs(self.env, seed + self.first)
        elif not self.started:  # restarted by Ray after its process died mid-run
            self.ppo.reset_envs(self.env, fresh_seed + self.first)
        self.started = True
        self.ppo.net.load_state_dict(weights)
        steps, episodes = self.ppo.rollout(self.env, noise)
        return self._report(t0, restarted, steps=steps, episodes=episodes)


def _ppo_worker(
    make_envs: MakeVectorEnv,
    blocks: list[tuple[int, int]],
    obs_space: Any,
    action_space: Any,
    config: PPOConfig,
    index: int,
) -> PPOWorker:
    first, count = blocks[index]
    return PPOWorker(make_envs, first, count, obs_space, action_space, config)


def make_pool(
    factory: Callable[[int], Any],
    workers: int,
    cpus_per_worker: float,
    max_restarts: int,
    local: bool,
) -> WorkerPool | ProcessPool:
    """Ray actors, or with ``local`` forked processes on this machine (no cluster,
    no restarts: :class:`~robust_marl.common.process_pool.ProcessPool`)."""
    if local:
        return ProcessPool(factory, workers, threads=max(1, round(cpus_per_worker)))
    return WorkerPool(factory, workers, cpus_per_worker, max_restarts)


class _Wrapper:
    """Shared by both wrappers: the Learner protocol, everything else the learner's."""

    learner: Any
    pool: WorkerPool | ProcessPool

    @property
    def global_step(self) -> int:
        return int(self.learner.global_step)

    @global_step.setter
    def global_step(self, value: int) -> None:
        self.learner.global_step = value

    def __getattr__(self, name: str) -> Any:
        if name in ("learner", "pool"):
            raise AttributeError(name)
        return getattr(self.learner, name)

    def save(self, path: str | os.PathLike[str], include_buffer: bool = True) -> Path:
        return Path(self.learner.save(path, include_buffer=include_buffer))

    def close(self) -> None:
        """End the workers (the cluster stays; see :func:`stop_ray`)."""
        self.pool.shutdown()


class RayPPO(_Wrapper):
    """A :class:`PPO` learner whose rollouts run in ``workers`` Ray actors.

    Args:
        learner: the PPO learner (built for ``num_envs`` envs).
        make_envs: see :data:`MakeVectorEnv`; called inside each actor.
        workers: actors; each gets ``num_envs // workers`` envs (or one more).
        sink: where the workers' episode records go (``records`` of ``make_envs``).
        cpus_per_worker, max_restarts: see :class:`WorkerPool`.
        local: forked processes on this machine instead of Ray actors (:func:`make_pool`).
    """

    def __init__(
        self,
        learner: PPO,
        make_envs: MakeVectorEnv,
        workers: int,
        sink: list[dict[str, float]] | None = None,
        cpus_per_worker: float = 1.0,
        max_restarts: int = 3,
        local: bool = False,
    ) -> None:
        self.learner = learner
        self.blocks = split_envs(learner.num_envs, workers)
        factory = functools.partial(
            _ppo_worker,
            make_envs,
            self.blocks,
            learner.obs_space,
            learner.action_space,
            learner.config,
        )
        self.pool = make_pool(factory, workers, cpus_per_worker, max_restarts, local)
        self.sink = sink
        self.restarts = 0
        self.timing = Stopwatch()
        self._seed: int | None = None
        self._reset = False
        self._rollouts = 0

    def setup(self, env: Any = None) -> None:
        """Draw the envs' reset seed from the learner's RNG, as :meth:`PPO.setup` does."""
        if self._seed is None:
            self._seed = int(self.learner.rng.integers(2**31 - 1))
            self._reset = True

    def load(self, path: str | os.PathLike[str]) -> None:
        """Load a checkpoint; the next setup starts new episodes, as in one process."""
        self.learner.load(path)
        self._seed = None  # as in one process: the next setup starts new episodes

    def advance(self, env: Any = None) -> StepReport:
        """Broadcast the weights, one rollout call per worker, gather, one PPO update."""
        self.setup()
        assert self._seed is not None
        lrn, cfg = self.learner, self.learner.config
        watch = self.timing
        watch.lap("idle")
        weights = self.pool.put({k: v.detach().clone() for k, v in lrn.net.state_dict().items()})
        shape = torch.Size((lrn.num_envs, lrn.scaler.dim))
        noise = torch.stack([lrn._noise(shape) for _ in range(cfg.num_steps)])
        broadcast_s = watch.lap("broadcast")
        seed = self._seed if self._reset else None
        fresh = (self._seed + 7919 * (self._rollouts + 1)) % (2**31 - 1)
        refs = [
            self.pool.call(w, "rollout", weights, noise[:, a : a + n].clone(), seed, fresh)
            for w, (a, n) in enumerate(self.blocks)
        ]
        results = self.pool.get(refs)
        gather_s = watch.lap("rollout")
        self._reset = False
        self._rollouts += 1
        steps = {
            k: _cat_steps([r["steps"][k] for r in results], 0 if k == "next_value" else 1)
            for k in results[0]["steps"]
        }
        episodes = [e for r in results for e in r["episodes"]]
        for r in results:
            self.restarts += int(r["restarted"])
            if self.sink is not None:
                self.sink.extend(r["records"])
        data = lrn.finish_rollout(steps)
        join_s = watch.lap("gather")
        metrics = lrn.update(data)
        update_s = watch.lap("update")
        worker_s = max(r["seconds"] for r in results)
        metrics.update(
            {
                "ray/broadcast_s": broadcast_s,
                "ray/rollout_s": gather_s,
                "ray/worker_s": worker_s,
                "ray/join_s": join_s,
                "ray/update_s": update_s,
                "ray/restarts": float(self.restarts),
            }
        )
        return StepReport(steps=lrn.batch_size, episodes=episodes, metrics=metrics)


# ---------------------------------------------------------------------- MADDPG
class OffPolicyWorker(_Worker):
    """Inside an actor: one ParallelEnv and a copy of the learner that acts in it."""

    def __init__(
        self,
        make_env: MakeParallelEnv,
        index: int,
        learner_cls: type[MADDPG],
        config: Any,
    ) -> None:
        super().__init__()
        self.env = make_env(index, self.records)
        restarted = was_restarted()
        # Its own seeds (noise, episodes); a restarted worker does not replay its past.
        seed = (int(config.seed) + 7919 * (index + 1) + (os.getpid() if restarted else 0)) % (
            2**31 - 1
        )
        cfg = dataclasses.replace(config, seed=seed, buffer_size=2)
        self.learner = learner_cls.from_env(self.env, cfg)
        self.restarted = restarted
        self.obs: dict[str, Any] | None = None
        self.state: np.ndarray | None = None

    def collect(self, weights: Mapping[str, Any], steps: int, uniform: bool) -> dict[str, Any]:
        """``steps`` joint steps with the actors of ``weights``; the transitions, in order."""
        t0 = time.perf_counter()
        lrn = self.learner
        for a, sd in weights.items():
            lrn.actors[a].load_state_dict(sd)
        transitions: list[tuple[Any, ...]] = []
        episodes: list[dict[str, float]] = []
        for _ in range(steps):
            if self.obs is None:
                obs, _ = self.env.reset(seed=int(lrn.rng.integers(2**31 - 1)))
                self.obs, self.state = dict(obs), lrn._env_state(self.env)
                lrn._ep_return = dict.fromkeys(lrn.agents, 0.0)
                lrn._ep_len = 0
            unit = lrn.explore_unit(self.obs, uniform)
            actions = {a: lrn.scalers[a].to_env(unit[a]) for a in lrn.agents}
            next_obs, rewards, terms, truncs, infos = self.env.step(actions)
            next_state = lrn._env_state(self.env)
            transitions.append(
                (self.obs, unit, rewards, next_obs, terms, truncs, self.state, next_state,
                 lrn.extras_from_infos(infos))
            )  # fmt: skip
            lrn._ep_len += 1
            for a in lrn.agents:
                lrn._ep_return[a] += float(rewards[a])
            if any(bool(terms[a]) or bool(truncs[a]) for a in lrn.agents):
                episodes.append(lrn.episode_record())
                self.obs = None
            else:
                self.obs, self.state = dict(next_obs), next_state
        restarted, self.restarted = self.restarted, False
        return self._report(t0, restarted, transitions=transitions, episodes=episodes)


def _off_policy_worker(
    make_env: MakeParallelEnv, learner_cls: type[MADDPG], config: Any, index: int
) -> OffPolicyWorker:
    return OffPolicyWorker(make_env, index, learner_cls, config)


class RayOffPolicy(_Wrapper):
    """A :class:`MADDPG` (or robust MADDPG) learner fed by ``workers`` Ray actors.

    Args:
        learner: the learner; its replay buffer receives every worker's steps.
        make_env: see :data:`MakeParallelEnv`; called inside each actor.
        workers: actors, one env each.
        chunk: joint env steps per worker call.
        push_every: updates between two weight pushes to the workers.
        sink, cpus_per_worker, max_restarts, local: as for :class:`RayPPO`.
    """

    def __init__(
        self,
        learner: MADDPG,
        make_env: MakeParallelEnv,
        workers: int,
        chunk: int = 64,
        push_every: int = 1,
        sink: list[dict[str, float]] | None = None,
        cpus_per_worker: float = 1.0,
        max_restarts: int = 3,
        local: bool = False,
    ) -> None:
        if chunk < 1 or push_every < 1:
            raise ConfigError(f"ray: chunk and push_every must be >= 1, got {chunk}, {push_every}")
        self.learner = learner
        self.chunk = chunk
        self.push_every = push_every
        factory = functools.partial(_off_policy_worker, make_env, type(learner), learner.config)
        self.pool = make_pool(factory, workers, cpus_per_worker, max_restarts, local)
        self.sink = sink
        self.restarts = 0
        self.timing = Stopwatch()
        self._weights: Any = None
        self._pushed_at = -1
        self._pending: dict[Any, int] = {}

    def setup(self, env: Any = None) -> None:
        """Nothing to reset here: every worker starts its own episodes."""

    def load(self, path: str | os.PathLike[str]) -> None:
        """Load a checkpoint into the learner; the next push sends its weights to the workers."""
        self.learner.load(path)
        self._pushed_at = -1

    def _weights_ref(self) -> Any:
        lrn = self.learner
        if self._weights is None or lrn.updates - self._pushed_at >= self.push_every:
            self._weights = self.pool.put(
                {a: {k: v.detach().clone() for k, v in m.state_dict().items()}
                 for a, m in lrn.actors.items()}
            )  # fmt: skip
            self._pushed_at = lrn.updates
        return self._weights

    def _launch(self, worker: int) -> None:
        lrn = self.learner
        uniform = lrn.global_step < lrn.config.learning_starts
        ref = self.pool.call(worker, "collect", self._weights_ref(), self.chunk, uniform)
        self._pending[ref] = worker

    def advance(self, env: Any = None) -> StepReport:
        """The next chunk to arrive: into the buffer, its updates, its worker relaunched."""
        lrn, cfg = self.learner, self.learner.config
        watch = self.timing
        watch.lap("idle")
        if not self._pending:
            for w in range(len(self.pool)):
                self._launch(w)
        ref = self.pool.wait_one(list(self._pending))
        worker = self._pending.pop(ref)
        result = self.pool.get(ref)
        wait_s = watch.lap("wait")
        for tr in result["transitions"]:
            lrn.buffer.add(*tr)
        lrn.buffer.end_segment()
        if self.sink is not None:
            self.sink.extend(result["records"])
        self.restarts += int(result["restarted"])
        before = lrn.global_step
        n = len(result["transitions"])
        lrn.global_step = before + n
        watch.lap("gather")
        # The updates one process would have made during these steps.
        start = max(before, cfg.learning_starts - 1)
        rounds = max(0, lrn.global_step // cfg.train_every - start // cfg.train_every)
        metrics: dict[str, float] = {}
        for _ in range(rounds * cfg.updates_per_round):
            metrics.update(lrn.update())
        update_s = watch.lap("update")
        self._launch(worker)
        watch.lap("broadcast")
        metrics.update(
            {
                "ray/wait_s": wait_s,
                "ray/worker_s": float(result["seconds"]),
                "ray/update_s": update_s,
                "ray/restarts": float(self.restarts),
            }
        )
        return StepReport(steps=n, episodes=result["episodes"], metrics=metrics)

    def close(self) -> None:
        """Drop the rollouts still in flight, then end the workers (the cluster stays)."""
        self._pending.clear()
        super().close()
