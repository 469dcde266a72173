"""Rollout workers as Ray actors: connect to (or start) a cluster, a pool of workers.

Ray is imported only here, and only when a function of this module is called:
runs that do not ask for Ray never pay its import (about 2 s) or start-up.

A :class:`WorkerPool` holds ``num_workers`` actors; each builds one object with
``factory(index)`` (its envs and a copy of the policy, see
:mod:`robust_marl.algos.ray_learners`) and runs that object's methods, one Ray
call per rollout or chunk, never per env step (a Ray call costs about a
millisecond, an env step a fraction of one). An actor whose process dies is
restarted by Ray (``max_restarts``) and the call it was running is retried on
the new process (``max_task_retries``), which builds its object anew; the object
can ask :func:`was_restarted` to start fresh episodes.

Ray's own files: ``ray.init`` keeps its session directory under ``temp_dir``
(Ray's default ``/tmp/ray``); a local cluster started here with
``auth="disabled"`` writes no token to ``~/.ray`` (the tests use both).
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable, Sequence
from types import ModuleType
from typing import Any

from robust_marl.errors import ConfigError, require_extra


def import_ray() -> ModuleType:
    """The ``ray`` module (the ``ray`` extra), or a one-line error naming the extra."""
    ray: ModuleType = require_extra("ray", "ray", "running on Ray")
    return ray


def start_ray(
    address: str | None = None,
    num_cpus: int | None = None,
    temp_dir: str | os.PathLike[str] | None = None,
    auth: str | None = None,
) -> bool:
    """Connect this process to Ray; True if this call did it (the caller shuts it down).

    ``address`` None or ``"local"``: start a local cluster with ``num_cpus`` CPUs
    (default: every core of this machine). Otherwise join a running cluster:
    ``"auto"`` (the one ``ray start`` started on this machine) or ``HOST:PORT`` of
    its head (``ray start --head`` prints it). ``auth="disabled"`` turns off Ray's
    token authentication for a local cluster (nothing written to ``~/.ray``); the
    default follows Ray (``RAY_AUTH_MODE``).
    """
    local = address in (None, "local")
    if local and "ray" not in sys.modules:
        # A cluster of this machine alone: Ray's loopback-only mode (its name says
        # Windows and macOS), so its servers listen on 127.0.0.1, not the network.
        os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
    ray = import_ray()
    if ray.is_initialized():
        return False
    if auth is not None:
        os.environ["RAY_AUTH_MODE"] = auth
    kwargs: dict[str, Any] = {"log_to_driver": False, "configure_logging": False}
    if local:
        # Ray lowers its workers to nice +15 so that they never slow the driver. Here
        # the workers do the run's env steps while the driver waits for them, and at
        # +15 they starve behind any other work at nice 0 (on a busy machine a worker
        # took minutes to import torch and build its envs). They keep the driver's
        # niceness instead (a `nice race train --ray` lowers both).
        os.environ.setdefault("RAY_worker_niceness", "0")
        kwargs.update(
            num_cpus=num_cpus or os.cpu_count() or 1,
            include_dashboard=False,
        )
        if temp_dir is not None:
            kwargs["_temp_dir"] = str(temp_dir)
    else:
        kwargs["address"] = address
    try:
        ray.init(**kwargs)
    except (ConnectionError, RuntimeError, ValueError) as exc:
        where = "a local cluster" if address in (None, "local") else f"the cluster at {address}"
        raise ConfigError(f"ray: could not start or join {where}: {exc}") from None
    return True


def stop_ray() -> None:
    """Disconnect (and stop a local cluster this process started)."""
    ray = import_ray()
    if ray.is_initialized():
        ray.shutdown()


def cluster_cpus() -> float:
    """CPUs the connected cluster has in all (every node)."""
    return float(import_ray().cluster_resources().get("CPU", 0.0))


def was_restarted() -> bool:
    """Inside an actor: whether Ray restarted it after its process died (False outside
    Ray, as in a :class:`~robust_marl.common.process_pool.ProcessPool` worker)."""
    ray = sys.modules.get("ray")
    if ray is None or not ray.is_initialized():
        return False
    return bool(ray.get_runtime_context().was_current_actor_reconstructed)


class _Worker:
    """What every actor runs: builds ``factory(index)``, then calls its methods."""

    def __init__(self, factory: Callable[[int], Any], index: int, threads: int) -> None:
        import torch

        torch.set_num_threads(threads)
        self.index = index
        self.obj = factory(index)

    def call(self, method: str, *args: Any) -> Any:
        return getattr(self.obj, method)(*args)

    def pid(self) -> int:
        return os.getpid()

    def node(self) -> str:
        import ray

        return str(ray.get_runtime_context().get_node_id())

    def close(self) -> None:
        close = getattr(self.obj, "close", None)
        if close is not None:
            close()


class WorkerPool:
    """``num_workers`` Ray actors, each holding ``factory(i)``.

    Args:
        factory: builds worker ``i``'s object inside its actor (pickled with
            cloudpickle: a module-level function or a ``functools.partial`` of one).
        num_workers: actors to start.
        cpus_per_worker: CPUs Ray reserves for each (its torch threads, rounded up).
        max_restarts: how often Ray restarts a worker whose process died; the call
            it was running is retried as often.
        start_timeout: seconds to wait for every worker to have built its object;
            past that the pool is ended and refused in one line (a cluster that
            cannot place the workers, or a machine too busy to start them).
    """

    def __init__(
        self,
        factory: Callable[[int], Any],
        num_workers: int,
        cpus_per_worker: float = 1.0,
        max_restarts: int = 3,
        start_timeout: float = 900.0,
    ) -> None:
        ray = import_ray()
        if num_workers < 1:
            raise ConfigError(f"ray: --workers must be >= 1, got {num_workers}")
        have = cluster_cpus()
        need = num_workers * cpus_per_worker
        if need > have:
            raise ConfigError(
                f"ray: {num_workers} workers x {cpus_per_worker:g} CPU need {need:g} CPUs; "
                f"the cluster has {have:g} (add nodes or ask for fewer --workers)"
            )
        remote = ray.remote(
            num_cpus=cpus_per_worker,
            max_restarts=max_restarts,
            max_task_retries=max_restarts,
        )(_Worker)
        threads = max(1, round(cpus_per_worker))
        self.actors = [remote.remote(factory, i, threads) for i in range(num_workers)]
        self._ray = ray
        # An actor is up once its constructor ran: a call answered means it is.
        # (A constructor that raised answers too; its error comes with the first call.)
        ready, _ = ray.wait(
            [a.pid.remote() for a in self.actors], num_returns=num_workers, timeout=start_timeout
        )
        if len(ready) < num_workers:
            self.shutdown(timeout=1.0)
            raise ConfigError(
                f"ray: {num_workers - len(ready)} of {num_workers} workers had not started "
                f"after {start_timeout:g} s (the machine too busy, or the cluster short of "
                "CPUs or memory); try again, or ask for fewer --workers"
            )

    def __len__(self) -> int:
        return len(self.actors)

    def put(self, obj: Any) -> Any:
        """Store ``obj`` once in the object store; pass the reference to many calls
        (every node fetches it once: the weight broadcast)."""
        return self._ray.put(obj)

    def call(self, index: int, method: str, *args: Any) -> Any:
        """Start ``method(*args)`` on worker ``index``; returns its object reference."""
        return self.actors[index].call.remote(method, *args)

    def call_all(self, method: str, args: Sequence[Sequence[Any]]) -> list[Any]:
        """``method`` on every worker (``args[i]`` for worker ``i``), results in order."""
        refs = [self.call(i, method, *a) for i, a in enumerate(args)]
        return self.get(refs)

    def get(self, refs: Any) -> Any:
        """The results of object references (blocks until they are ready)."""
        return self._ray.get(refs)

    def wait_one(self, refs: list[Any]) -> Any:
        """The first of ``refs`` to finish."""
        ready, _ = self._ray.wait(refs, num_returns=1)
        return ready[0]

    def pids(self) -> list[int]:
        """The process id of every worker (a restarted worker has a new one)."""
        return list(self._ray.get([a.pid.remote() for a in self.actors]))

    def nodes(self) -> list[str]:
        """The Ray node id each worker runs on (how many machines the pool spans)."""
        return list(self._ray.get([a.node.remote() for a in self.actors]))

    def shutdown(self, timeout: float = 10.0) -> None:
        """Close every worker's envs, then end the actors (no restart)."""
        if not self.actors:
            return
        try:
            refs = [a.close.remote() for a in self.actors]
            self._ray.wait(refs, num_returns=len(refs), timeout=timeout)
        finally:
            for a in self.actors:
                self._ray.kill(a, no_restart=True)
            self.actors = []


class Stopwatch:
    """Seconds spent per named phase, summed (the learner's side of the Ray costs)."""

    def __init__(self) -> None:
        self.totals: dict[str, float] = {}
        self._t = time.perf_counter()

    def lap(self, name: str) -> float:
        """Seconds since the last lap, added to ``name``'s total."""
        now = time.perf_counter()
        dt = now - self._t
        self._t = now
        self.totals[name] = self.totals.get(name, 0.0) + dt
        return dt
