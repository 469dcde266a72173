"""Independent jobs (an experiment's ``(method, seed)`` runs) as Ray tasks.

:func:`run_tasks` runs ``fn(*args)`` for every ``args`` of ``calls`` as one Ray
task each, with ``cpus_per_task`` CPUs reserved for it (and as many torch
threads), and yields the results as they finish, so the caller can store each
one at once: a job that finished is never lost to a later failure, and an
experiment that stores results per job resumes where it stopped
(:func:`robust_marl.robust.experiments.run_jobs` does). On a cluster of several
machines the tasks spread over every node; what a task writes to disk stays on
the node that ran it, and the results come back to the caller.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from robust_marl.common.ray_rollouts import import_ray, start_ray, stop_ray


def _call(fn: Callable[..., Any], threads: int, *args: Any) -> Any:
    import torch

    torch.set_num_threads(threads)
    return fn(*args)


def run_tasks(
    fn: Callable[..., Any],
    calls: Sequence[Sequence[Any]],
    cpus_per_task: float = 1.0,
    address: str | None = None,
    temp_dir: str | os.PathLike[str] | None = None,
) -> Iterator[tuple[int, Any]]:
    """``(i, fn(*calls[i]))`` in the order the tasks finish.

    ``address``: as :func:`robust_marl.common.ray_rollouts.start_ray` (None: a
    local cluster sized to this machine, unless this process is connected
    already). A task that raises stops the iteration with its error; the other
    tasks are cancelled, and a cluster started here is stopped.
    """
    if not calls:
        return
    started = start_ray(address, temp_dir=temp_dir)
    ray = import_ray()
    pending: dict[Any, int] = {}
    try:
        remote = ray.remote(num_cpus=cpus_per_task)(_call)
        threads = max(1, math.ceil(cpus_per_task))
        pending = {remote.remote(fn, threads, *args): i for i, args in enumerate(calls)}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            i = pending.pop(ready[0])
            yield i, ray.get(ready[0])
    finally:
        for ref in pending:
            ray.cancel(ref, force=True)
        if started:
            stop_ray()
