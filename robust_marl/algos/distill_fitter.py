"""DAgger's regression beside its env steps: in a process of its own, a chunk behind.

:func:`robust_marl.algos.distill.dagger` alternates between stepping its envs
(and labelling what the student sees) and fitting the student, so one core does
both while a second one idles. With ``DAggerConfig.fit_every = n`` the fitting
runs every ``n`` samples instead, on the rows gathered so far, while the next
``n`` are gathered. :class:`ProcessFit` does it in a worker process (a fork of
this one, so it starts with the regressor's very networks, optimiser and
generator): the gathered rows go to it in one message per chunk and the fitted
weights come back in one. Per-step messages would not pay: a round trip between
two processes costs about 0.4 ms on a small virtual machine, a quarter of a
camera env step. :class:`InlineFit` does the same arithmetic in this process, in
the same order, for a platform without ``fork`` and as the reference that the
process's results are tested against, bit for bit.

The schedule, for chunks ``c = 0, 1, ...`` of ``n`` samples: when chunk ``c`` is
gathered the student takes the weights fitted on chunks up to ``c - 1`` and chunk
``c``'s fit begins, so the next chunk is driven by a student one chunk behind its
data. A round ends by fitting its last rows and waiting, so each round report and
evaluation sees the student fitted to everything gathered, as without
``fit_every``. The number of updates per chunk is ``updates_per_sample`` passes
over its new samples, as for a round.
"""

from __future__ import annotations

import multiprocessing
import signal
import traceback
from collections.abc import Sequence
from multiprocessing.connection import Connection
from typing import Any, Protocol

import numpy as np
import torch
from numpy.typing import NDArray

from robust_marl.common.process_pool import WorkerProcessError
from robust_marl.errors import ConfigError


# What this module needs of distill's FrameDataset and Regressor, said structurally:
# distill imports this module, so it cannot import distill back.
class FrameDataset(Protocol):
    """The dataset the rows go to (:class:`robust_marl.algos.distill.FrameDataset`)."""

    def __len__(self) -> int: ...
    def add(self, obs: Any, targets: Any, streams: Any = None, aux: Any = None) -> None: ...


class Regressor(Protocol):
    """The student's fitting (:class:`robust_marl.algos.distill.Regressor`)."""

    params: list[torch.nn.Parameter]
    aux_losses: list[float]

    def fit_rows(self, data: Any, updates: int, size: int, losses: list[float]) -> None: ...


#: One step's rows: (stacked uint8 observations, labels, stream ids, auxiliary targets
#: or None).
Rows = tuple[NDArray[np.uint8], NDArray[np.float32], NDArray[np.int64], NDArray[Any] | None]


class FitWorkerError(WorkerProcessError):
    """The fitting process failed (or was misused); one line, the worker's traceback in
    ``worker_traceback``."""


class ChunkFit(Protocol):
    """Fits chunks of rows beside the caller: :meth:`submit` starts one, :meth:`collect`
    waits for the last one started and gives the student its weights."""

    def submit(self, rows: Sequence[Rows], updates: int) -> None: ...
    def collect(self) -> list[float]: ...
    def close(self) -> None: ...


class InlineFit:
    """:class:`ProcessFit`'s schedule in this process: a chunk submitted is fitted when
    it is collected, on the regressor itself (``data`` already holds its rows)."""

    def __init__(self, regressor: Regressor, data: FrameDataset) -> None:
        self.reg = regressor
        self.data = data
        self._pending: tuple[int, int] | None = None  # (rows to fit from, updates)

    def submit(self, rows: Sequence[Rows], updates: int) -> None:
        """Note a chunk to fit (its rows are in ``data`` already)."""
        if self._pending is not None:
            raise FitWorkerError("submit while a chunk is pending: collect it first")
        self._pending = (len(self.data), updates)

    def collect(self) -> list[float]:
        """Fit the chunk submitted last; its per-update losses."""
        if self._pending is None:
            return []
        size, updates = self._pending
        self._pending = None
        losses: list[float] = []
        self.reg.fit_rows(self.data, updates, size, losses)
        return losses

    def close(self) -> None:
        """Nothing to close in this process."""


def _serve(
    pipe: Connection, parent_end: Connection, regressor: Regressor, data: FrameDataset
) -> None:
    # The fork's copy of the parent's end, closed: when the parent dies (kill -9 too)
    # this process's next read ends it.
    parent_end.close()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent stops and closes it
    torch.set_num_threads(1)
    try:
        while True:
            message = pipe.recv()
            if message is None:
                return
            rows, updates = message
            for obs, labels, streams, aux in rows:
                data.add(obs, labels, streams, aux)
            losses: list[float] = []
            aux_from = len(regressor.aux_losses)
            regressor.fit_rows(data, updates, len(data), losses)
            weights = [p.detach().numpy().copy() for p in regressor.params]
            pipe.send(("ok", (weights, losses, regressor.aux_losses[aux_from:])))
    except EOFError:  # the parent went away
        return
    except BaseException as err:
        pipe.send(("error", (f"{type(err).__name__}: {err}", traceback.format_exc())))


class ProcessFit:
    """The regression in a forked worker process holding its own copy of the
    regressor and of the dataset; the caller's student takes the fitted weights at
    each :meth:`collect`. ``data`` must be empty (the worker's copy starts so)."""

    def __init__(self, regressor: Regressor, data: FrameDataset) -> None:
        if "fork" not in multiprocessing.get_all_start_methods():
            raise ConfigError(
                "ProcessFit needs the fork start method, which this platform lacks: "
                "use InlineFit (make_chunk_fit picks it)"
            )
        if len(data):
            raise ConfigError("ProcessFit needs an empty dataset to copy")
        self.reg = regressor
        ctx = multiprocessing.get_context("fork")
        self._pipe, child = ctx.Pipe()
        self._process = ctx.Process(
            target=_serve,
            args=(child, self._pipe, regressor, data),
            name="dagger-fit",
            daemon=True,
        )
        self._process.start()
        child.close()
        self._pending = False

    def submit(self, rows: Sequence[Rows], updates: int) -> None:
        """Send a chunk's rows and start fitting on everything sent so far."""
        if self._pending:
            raise FitWorkerError("submit while a chunk is pending: collect it first")
        self._pipe.send((list(rows), int(updates)))
        self._pending = True

    def collect(self) -> list[float]:
        """Wait for the chunk submitted last; copy its weights into the student."""
        if not self._pending:
            return []
        self._pending = False
        try:
            status, payload = self._pipe.recv()
        except EOFError:
            raise FitWorkerError(
                f"the DAgger fitting process died (exit code {self._process.exitcode})"
            ) from None
        if status == "error":
            message, worker_tb = payload
            raise FitWorkerError(f"the DAgger fitting process failed: {message}", worker_tb)
        weights, losses, aux_losses = payload
        with torch.no_grad():
            for param, value in zip(self.reg.params, weights, strict=True):
                param.copy_(torch.from_numpy(value))
        self.reg.aux_losses += aux_losses
        return list(losses)

    def close(self) -> None:
        """End the worker (killed if it does not answer)."""
        if self._process.is_alive():
            try:
                if self._pending:
                    self._pipe.recv()
                self._pipe.send(None)
            except (EOFError, BrokenPipeError, OSError):
                pass
            self._process.join(timeout=10)
        if self._process.is_alive():
            self._process.terminate()
            self._process.join()
        self._pipe.close()


def make_chunk_fit(regressor: Regressor, data: FrameDataset, in_process: bool) -> ChunkFit:
    """A :class:`ProcessFit` (``in_process``, where the platform can fork) or an
    :class:`InlineFit`: the same student either way, only slower without the fork."""
    if in_process and "fork" in multiprocessing.get_all_start_methods():
        return ProcessFit(regressor, data)
    return InlineFit(regressor, data)


__all__ = ["ChunkFit", "FitWorkerError", "InlineFit", "ProcessFit", "Rows", "make_chunk_fit"]
