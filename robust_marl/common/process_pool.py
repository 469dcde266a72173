"""Rollout workers as forked processes on this machine: Ray's pool without Ray.

:class:`ProcessPool` has the interface of :class:`robust_marl.common.ray_rollouts.WorkerPool`
(``call``, ``get``, ``wait_one``, ``put``, ``pids``, ``shutdown``), so the Ray
learners of :mod:`robust_marl.algos.ray_learners` run their rollouts on the cores
of one machine with no cluster to start: each worker is a fork of this process
that builds ``factory(i)`` (its envs and a copy of the policy) and answers one
message per rollout or chunk. Nothing is pickled to start a worker (the fork has
the factory already), and a worker costs no Ray daemons, which on a machine of two
cores take a large share of one.

A worker ignores Ctrl-C (the parent stops, saves and closes it) and ends when its
parent does: its pipe closes and its next read ends it. An exception in a worker
comes back from :meth:`ProcessPool.get` as a :class:`WorkerProcessError` naming it in
one line, with the worker's traceback attached. Workers are not restarted: a run
whose worker died is resumed from its checkpoint, as after any crash.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from typing import Any

from robust_marl.errors import ConfigError


class WorkerProcessError(RuntimeError):
    """A call failed in a worker process (or the worker died); one line, the worker's
    traceback in ``worker_traceback``."""

    def __init__(self, message: str, worker_traceback: str = "") -> None:
        super().__init__(message)
        self.worker_traceback = worker_traceback


@dataclass(frozen=True)
class CallRef:
    """A call in flight: worker ``index``'s ``seq``-th call."""

    index: int
    seq: int


def _serve(
    pipe: Connection,
    factory: Callable[[int], Any],
    index: int,
    threads: int,
    parent_ends: Sequence[Connection],
) -> None:
    # The fork's copies of the parent's pipe ends: closed, so that when the parent dies
    # (kill -9 too) no process holds them and this worker's next read ends it.
    for end in parent_ends:
        end.close()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        import torch

        torch.set_num_threads(threads)
        obj = factory(index)
        pipe.send(("ok", os.getpid()))
    except BaseException as err:
        pipe.send(("error", (f"{type(err).__name__}: {err}", traceback.format_exc())))
        return
    try:
        while True:
            message = pipe.recv()
            if message is None:
                close = getattr(obj, "close", None)
                if close is not None:
                    close()
                pipe.send(("ok", None))
                return
            method, args = message
            try:
                pipe.send(("ok", getattr(obj, method)(*args)))
            except Exception as err:  # the worker lives on; the caller raises it
                pipe.send(("error", (f"{type(err).__name__}: {err}", traceback.format_exc())))
    except (EOFError, BrokenPipeError):  # the parent went away
        return


class ProcessPool:
    """``num_workers`` forked processes, each holding ``factory(i)``.

    Args:
        factory: builds worker ``i``'s object in its process (inherited by the fork).
        num_workers: processes to start.
        threads: torch threads of each worker.
    """

    def __init__(self, factory: Callable[[int], Any], num_workers: int, threads: int = 1) -> None:
        if num_workers < 1:
            raise ConfigError(f"rollout workers must be >= 1, got {num_workers}")
        if "fork" not in multiprocessing.get_all_start_methods():
            raise ConfigError(
                "local rollout workers are forked processes, which this platform cannot "
                "make: train in one process, or on Ray (--ray)"
            )
        ctx = multiprocessing.get_context("fork")
        self._pipes: list[Connection] = []
        self._procs: list[Any] = []
        self._sent = [0] * num_workers
        self._received = [0] * num_workers
        self._results: list[dict[int, tuple[str, Any]]] = [{} for _ in range(num_workers)]
        for i in range(num_workers):
            parent, child = ctx.Pipe()
            ends = [*self._pipes, parent]
            proc = ctx.Process(target=_serve, args=(child, factory, i, threads, ends),
                               name=f"rollout-{i}", daemon=True)  # fmt: skip
            proc.start()
            child.close()
            self._pipes.append(parent)
            self._procs.append(proc)
        self._pids: list[int] = []
        try:
            for i in range(num_workers):
                self._pids.append(int(self._unwrap(i, self._recv(i))))
        except BaseException:
            self.shutdown(timeout=1.0)
            raise

    def __len__(self) -> int:
        return len(self._pipes)

    def put(self, obj: Any) -> Any:
        """``obj`` itself: each call that gets it sends it to its worker."""
        return obj

    def call(self, index: int, method: str, *args: Any) -> CallRef:
        """Start ``method(*args)`` on worker ``index``; returns a reference to its result."""
        self._pipes[index].send((method, args))
        ref = CallRef(index, self._sent[index])
        self._sent[index] += 1
        return ref

    def call_all(self, method: str, args: Sequence[Sequence[Any]]) -> list[Any]:
        """``method`` on every worker (``args[i]`` for worker ``i``), results in order."""
        return list(self.get([self.call(i, method, *a) for i, a in enumerate(args)]))

    def _recv(self, index: int) -> tuple[str, Any]:
        try:
            status, payload = self._pipes[index].recv()
        except EOFError:
            code = self._procs[index].exitcode
            raise WorkerProcessError(f"rollout worker {index} died (exit code {code})") from None
        return status, payload

    def _unwrap(self, index: int, answer: tuple[str, Any]) -> Any:
        status, payload = answer
        if status == "error":
            message, worker_tb = payload
            raise WorkerProcessError(f"rollout worker {index}: {message}", worker_tb)
        return payload

    def _take(self, ref: CallRef) -> Any:
        results = self._results[ref.index]
        while ref.seq not in results:  # a worker answers its calls in order
            seq = self._received[ref.index]
            results[seq] = self._recv(ref.index)
            self._received[ref.index] += 1
        return self._unwrap(ref.index, results.pop(ref.seq))

    def get(self, refs: CallRef | Sequence[CallRef]) -> Any:
        """The results of ``refs`` (one reference, or a list: results in its order)."""
        if isinstance(refs, CallRef):
            return self._take(refs)
        return [self._take(r) for r in refs]

    def wait_one(self, refs: list[CallRef]) -> CallRef:
        """The first of ``refs`` whose result is in (waiting for one if none is)."""
        while True:
            for ref in refs:
                if ref.seq in self._results[ref.index]:
                    return ref
            workers = sorted({r.index for r in refs})
            for pipe in wait([self._pipes[i] for i in workers]):
                i = self._pipes.index(pipe)  # type: ignore[arg-type]
                self._results[i][self._received[i]] = self._recv(i)
                self._received[i] += 1

    def pids(self) -> list[int]:
        """The process id of every worker."""
        return list(self._pids)

    def shutdown(self, timeout: float = 10.0) -> None:
        """Close every worker's object and end the processes (killed if they hang)."""
        for i, (pipe, proc) in enumerate(zip(self._pipes, self._procs, strict=True)):
            if proc.is_alive():
                try:
                    while self._received[i] < self._sent[i]:  # drain calls still in flight
                        self._recv(i)
                        self._received[i] += 1
                    pipe.send(None)
                    if pipe.poll(timeout):
                        pipe.recv()
                except (EOFError, BrokenPipeError, OSError, WorkerProcessError):
                    pass
                proc.join(timeout)
            if proc.is_alive():
                proc.terminate()
                proc.join()
            pipe.close()
        self._pipes, self._procs = [], []


__all__ = ["CallRef", "ProcessPool", "WorkerProcessError"]
