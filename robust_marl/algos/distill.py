"""Teacher-student distillation by DAgger (Ross, Gordon & Bagnell 2011), for camera students.

A teacher that reads privileged state (a policy trained on the state vector)
labels every state a camera student visits with the action it would take; the
student regresses onto the labels of all the states seen so far (the dataset
aggregates) and then drives the next round itself. Iteration ``i`` executes the
teacher's action with probability ``beta_i = beta0 * beta_decay ** i`` at each
step and the student's otherwise: iteration 0 with ``beta0 = 1`` is behaviour
cloning, later ones visit the states the student's own mistakes lead to, which
is what plain behaviour cloning never trains on.

Pixels make this cheap where RL from pixels is not: one env step gives one
supervised label, with no credit assignment to learn, and the teacher's labels
are exact. The dataset keeps each camera frame once (uint8): a frame stack of
``k`` frames is stored as ``k`` indices into the frame table, so an aggregate
of ``n`` stacked observations costs about ``n`` frames, not ``n * k``.

Everything here is arrays and torch: the loop runs on any Gymnasium vector env
in ``SAME_STEP`` auto-reset mode whose observation is a ``Dict`` holding the
student's image key, with a teacher given as a function from a batch of
observations to actions in [-1, 1]. Actions are in the unit box of
:class:`~robust_marl.common.nets.ActionScaler` throughout.

A row of the batch is a *stream* (a sub-env, or one agent of a multi-agent env:
:mod:`robust_marl.algos.distill_parallel`); the dataset records each label's
stream, so a student with one network per agent fits each network to its own
agent's rows (``Regressor(..., by_stream=True)``). An env may mark streams that
are momentarily out (an agent whose car has finished while the others race) with
``info["active"]``: their rows are neither labelled nor counted.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray
from torch import nn

from robust_marl.algos.configs import DISTILL_LOSSES
from robust_marl.algos.distill_fitter import Rows, make_chunk_fit
from robust_marl.common.nets import ActionScaler
from robust_marl.errors import ConfigError

#: A batch of observations (a Dict env's mapping of arrays) -> unit actions (B, A).
Teacher = Callable[[Mapping[str, NDArray[Any]]], NDArray[np.float32]]


@dataclass
class DAggerConfig:
    """Rounds, their sizes and the regression's optimiser.

    ``steps_per_iteration`` counts env steps of all sub-envs together;
    ``updates_per_sample`` sets the gradient steps of a round to that many
    passes over the round's *new* samples (minibatches drawn from the whole
    aggregate), so a round's cost does not grow with the dataset.
    """

    iterations: int = 4
    steps_per_iteration: int = 8192
    beta0: float = 1.0
    beta_decay: float = 0.5
    updates_per_sample: float = 4.0
    batch_size: int = 256
    lr: float = 1e-3
    max_grad_norm: float = 1.0
    seed: int = 0
    #: Torch threads for the fitting after each round (0: leave the process's setting).
    #: Env steps and the per-step forward passes are small and fastest on one thread;
    #: the round's regression is where a second core pays (with the sub-envs in
    #: processes of their own, they sit idle while the student fits).
    fit_threads: int = 0
    #: Samples between fits (0: one fit after each round's env steps). With
    #: ``fit_every > 0`` each fit runs while the next ``fit_every`` samples are
    #: gathered, in a process of its own (``fit_in_process``, where the platform can
    #: fork; else in this one: the same student, without the second core), and the
    #: student drives a chunk behind its data: :mod:`robust_marl.algos.distill_fitter`.
    fit_every: int = 0
    fit_in_process: bool = True
    #: The student of the last round is the mean of the weights fitted by the last
    #: ``average_rounds`` rounds (1: the last round's own): the rounds' students are
    #: nearby points of one optimisation path that drive differently, and their mean
    #: (stochastic weight averaging, Izmailov et al. 2018) is a fit of its own.
    average_rounds: int = 1
    #: Standard deviation of Gaussian noise added to every executed action during
    #: the gathering (unit action box, clipped to it), whoever drives; the labels
    #: stay the teacher's noise-free actions. The disturbed trajectories visit states
    #: just off the student's own path, each labelled with the teacher's way back
    #: (DART, Laskey et al. 2017). 0: no noise, and no random draws for it.
    action_noise: float = 0.0
    #: Weight of an auxiliary loss: a linear head on the student's image features
    #: predicts the teacher's observation (each dimension standardised over the
    #: dataset) beside the action (:class:`Auxiliary`). Two action numbers per frame
    #: say little about where a box stands; the teacher's features say it exactly,
    #: so the encoder is made to read them from the frames. 0: no auxiliary loss.
    aux_weight: float = 0.0
    #: The action's regression loss: ``"mse"`` fits the teacher's mean action in each
    #: state the frames cannot tell apart, ``"l1"`` its median. Where the teacher goes
    #: round an obstacle one way in some such states and the other way (or holds back)
    #: in others, the mean is a path between the two, into the obstacle; the median
    #: is one of them (:func:`regression_loss`).
    loss: str = "mse"

    def __post_init__(self) -> None:
        for name in ("iterations", "steps_per_iteration", "batch_size"):
            if getattr(self, name) < 1:
                raise ConfigError(f"DAggerConfig.{name} must be >= 1, got {getattr(self, name)}")
        if not 0.0 <= self.beta0 <= 1.0 or not 0.0 <= self.beta_decay <= 1.0:
            raise ConfigError("DAggerConfig: beta0 and beta_decay must lie in [0, 1]")
        if self.fit_threads < 0:
            raise ConfigError(f"DAggerConfig.fit_threads must be >= 0, got {self.fit_threads}")
        if self.fit_every < 0:
            raise ConfigError(f"DAggerConfig.fit_every must be >= 0, got {self.fit_every}")
        if self.fit_every and self.fit_threads:
            raise ConfigError(
                "DAggerConfig: fit_every fits beside the env steps on one thread, fit_threads "
                "sets the threads of a fit after each round: set one of them"
            )
        if not 1 <= self.average_rounds <= self.iterations:
            raise ConfigError(
                f"DAggerConfig.average_rounds must be in [1, iterations = {self.iterations}], "
                f"got {self.average_rounds}"
            )
        if self.updates_per_sample <= 0 or self.lr <= 0:
            raise ConfigError("DAggerConfig: updates_per_sample and lr must be > 0")
        if not 0.0 <= self.action_noise <= 1.0:
            raise ConfigError(
                f"DAggerConfig.action_noise must be in [0, 1], got {self.action_noise}"
            )
        if self.aux_weight < 0:
            raise ConfigError(f"DAggerConfig.aux_weight must be >= 0, got {self.aux_weight}")
        if self.loss not in DISTILL_LOSSES:
            raise ConfigError(
                f"DAggerConfig.loss must be one of {', '.join(DISTILL_LOSSES)}, got {self.loss!r}"
            )

    def beta(self, iteration: int) -> float:
        """Probability that the teacher's action is executed in round ``iteration``."""
        return float(self.beta0 * self.beta_decay**iteration)


class FrameDataset:
    """Stacked uint8 camera observations with each frame stored once, and their labels.

    ``add`` takes a batch of stacked observations ``(B, H, W, c * k)`` (oldest
    frame first, as a frame stacker concatenates them) from ``B`` streams (the
    sub-envs). A stream whose older frames are the previous observation's newer
    ones stores only its newest frame; any other observation (a reset, a new
    episode) stores its distinct frames. So no episode flags are needed and a
    stack is rebuilt bit-exactly. With ``aux_dim > 0`` each row also keeps an
    auxiliary target vector (the teacher's observation, for :class:`Auxiliary`).
    """

    def __init__(
        self, frame_shape: Sequence[int], stack: int, action_dim: int, aux_dim: int = 0
    ) -> None:
        if stack < 1:
            raise ConfigError(f"frame stack must be >= 1, got {stack}")
        self.h, self.w, self.c = (int(n) for n in frame_shape)
        self.k = int(stack)
        self.action_dim = int(action_dim)
        self.aux_dim = int(aux_dim)
        self._frames = np.zeros((1024, self.h, self.w, self.c), dtype=np.uint8)
        self._index = np.zeros((1024, self.k), dtype=np.int64)
        self._targets = np.zeros((1024, self.action_dim), dtype=np.float32)
        self._streams = np.zeros(1024, dtype=np.int32)
        self._aux = np.zeros((1024 if self.aux_dim else 0, self.aux_dim), dtype=np.float32)
        self.num_frames = 0
        self.size = 0
        self._last: dict[int, NDArray[np.int64]] = {}

    def __len__(self) -> int:
        return self.size

    @property
    def nbytes(self) -> int:
        """Bytes held by the stored part (frames, indices, labels)."""
        return int(
            self._frames[: self.num_frames].nbytes
            + self._index[: self.size].nbytes
            + self._targets[: self.size].nbytes
            + self._streams[: self.size].nbytes
            + self._aux[: self.size].nbytes
        )

    def _grow(self, name: str, need: int) -> None:
        arr = getattr(self, name)
        if need > len(arr):
            bigger = np.zeros((max(need, 2 * len(arr)), *arr.shape[1:]), dtype=arr.dtype)
            bigger[: len(arr)] = arr
            setattr(self, name, bigger)

    def _store_frame(self, frame: NDArray[np.uint8]) -> int:
        self._grow("_frames", self.num_frames + 1)
        self._frames[self.num_frames] = frame
        self.num_frames += 1
        return self.num_frames - 1

    def _split(self, obs: NDArray[np.uint8]) -> list[NDArray[np.uint8]]:
        return [obs[:, :, j * self.c : (j + 1) * self.c] for j in range(self.k)]

    def add(
        self,
        obs: NDArray[np.uint8],
        targets: NDArray[np.floating[Any]],
        streams: Sequence[int] | NDArray[np.integer[Any]] | None = None,
        aux: NDArray[np.floating[Any]] | None = None,
    ) -> None:
        """Append one observation per stream and its label; row ``b`` is stream
        ``streams[b]`` (default: stream ``b``); ``aux``: the rows' auxiliary targets
        ``(B, aux_dim)``, required when the dataset keeps them."""
        obs = np.asarray(obs)
        if obs.dtype != np.uint8 or obs.shape[1:] != (self.h, self.w, self.c * self.k):
            raise ConfigError(
                f"FrameDataset: expected uint8 (B, {self.h}, {self.w}, {self.c * self.k}), "
                f"got {obs.dtype} {obs.shape}"
            )
        targets = np.asarray(targets, dtype=np.float32).reshape(len(obs), self.action_dim)
        ids = np.arange(len(obs)) if streams is None else np.asarray(streams, dtype=np.int64)
        if ids.shape != (len(obs),):
            raise ConfigError(f"FrameDataset: {len(obs)} observations but streams {ids.shape}")
        if self.aux_dim:
            if aux is None:
                raise ConfigError(f"FrameDataset: {self.aux_dim} auxiliary targets per row needed")
            aux = np.asarray(aux, dtype=np.float32).reshape(len(obs), self.aux_dim)
            self._grow("_aux", self.size + len(obs))
            self._aux[self.size : self.size + len(obs)] = aux
        for name in ("_index", "_targets", "_streams"):
            self._grow(name, self.size + len(obs))
        for row, (o, b_id) in enumerate(zip(obs, ids, strict=True)):
            b = int(b_id)
            frames = self._split(o)
            prev = self._last.get(b)
            if prev is not None and all(
                np.array_equal(self._frames[i], f)
                for i, f in zip(prev[1:], frames[:-1], strict=True)
            ):
                idx = np.append(prev[1:], self._store_frame(frames[-1]))
            else:  # a new episode (or the first observation): its distinct frames
                idx = np.zeros(self.k, dtype=np.int64)
                for j, f in enumerate(frames):
                    same = j > 0 and np.array_equal(f, frames[j - 1])
                    idx[j] = idx[j - 1] if same else self._store_frame(f)
            self._last[b] = idx
            self._index[self.size] = idx
            self._targets[self.size] = targets[row]
            self._streams[self.size] = b
            self.size += 1

    def observations(self, rows: NDArray[np.int64]) -> NDArray[np.uint8]:
        """The stacked observations of ``rows``, ``(B, H, W, c * k)``.

        For grayscale frames (``c = 1``) a view whose memory is frame-major, as the
        gathered frames lie: the encoder turns it channels-first at no cost, where a
        channels-last copy cost a fifth of a fitting step, and a channels-first
        convolution is quicker on a CPU too. Colour frames are copied."""
        frames = self._frames[self._index[rows]]  # (B, k, H, W, c)
        return frames.transpose(0, 2, 3, 1, 4).reshape(len(rows), self.h, self.w, self.k * self.c)

    def targets(self, rows: NDArray[np.int64]) -> NDArray[np.float32]:
        """The teacher's action labels of ``rows``, ``(B, action_dim)``."""
        return self._targets[rows]

    def streams(self, rows: NDArray[np.int64]) -> NDArray[np.int64]:
        """The stream (sub-env or agent) each of ``rows`` came from, ``(B,)``."""
        return self._streams[rows].astype(np.int64)

    def aux_targets(self, rows: NDArray[np.int64]) -> NDArray[np.float32]:
        """The auxiliary targets of ``rows``, ``(B, aux_dim)``."""
        return self._aux[rows]

    def aux_scale(self, size: int) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """Mean and spread of the first ``size`` rows' auxiliary targets, per dimension;
        a dimension that does not vary gets spread 1 (it is then only centred)."""
        block = self._aux[:size]
        std = block.std(axis=0)
        return block.mean(axis=0), np.where(std > 1e-6, std, 1.0).astype(np.float32)


def regression_loss(pred: torch.Tensor, target: torch.Tensor, kind: str = "mse") -> torch.Tensor:
    """The error between the student's mean action and the teacher's (unit box), summed
    over action dimensions and averaged over rows: squared (``"mse"``), whose minimiser
    is the conditional mean, or absolute (``"l1"``), whose minimiser is the conditional
    median."""
    diff = pred - target
    per_dim = diff**2 if kind == "mse" else diff.abs()
    return per_dim.sum(-1).mean()


@dataclass
class Auxiliary:
    """The student's policy split at its image features, and a head on those features
    that predicts the env's observation ``key`` (``DAggerConfig.aux_weight``).

    ``act(encode(obs))`` must be the policy's mean action. The head is fitted with the
    student and is no part of it: the privileged observation is only a target, as the
    teacher's labels are, and the car never reads it.
    """

    key: str
    encode: Callable[[torch.Tensor], torch.Tensor]
    act: Callable[[torch.Tensor], torch.Tensor]
    head: nn.Module


class Regressor:
    """Fits a student's mean action to a FrameDataset.

    ``policy(obs) -> (B, A)``; with ``by_stream`` it is ``policy(obs, streams)``, the
    stream of each row as a ``(B,)`` int64 tensor, so a student with one network per
    agent routes each row to its own agent's network. ``auxiliary``: the head of the
    auxiliary loss, given exactly when ``cfg.aux_weight > 0`` (one network only).
    """

    def __init__(
        self,
        policy: Callable[..., torch.Tensor],
        params: Sequence[nn.Parameter],
        cfg: DAggerConfig,
        by_stream: bool = False,
        auxiliary: Auxiliary | None = None,
    ) -> None:
        if auxiliary is None and cfg.aux_weight > 0:
            raise ConfigError(
                f"distill.aux_weight = {cfg.aux_weight} needs a student with an auxiliary "
                "head (single-car camera students have one)"
            )
        if auxiliary is not None and cfg.aux_weight == 0:
            raise ConfigError("Regressor: an auxiliary head needs DAggerConfig.aux_weight > 0")
        if auxiliary is not None and by_stream:
            raise ConfigError("distill.aux_weight: a student with one network per agent has "
                              "no auxiliary head; set distill.aux_weight = 0")  # fmt: skip
        self.policy = policy
        self.auxiliary = auxiliary
        self.params = list(params)
        if auxiliary is not None:
            self.params += list(auxiliary.head.parameters())
        self.cfg = cfg
        self.by_stream = by_stream
        #: Each update's auxiliary loss (per standardised dimension), when there is one.
        self.aux_losses: list[float] = []
        self.opt = torch.optim.Adam(self.params, lr=cfg.lr)
        self.rng = np.random.default_rng(cfg.seed + 1)

    def _forward(self, obs: torch.Tensor, streams: NDArray[np.int64] | None) -> torch.Tensor:
        if not self.by_stream:
            return self.policy(obs)
        ids = np.arange(len(obs)) if streams is None else np.asarray(streams, dtype=np.int64)
        return self.policy(obs, torch.as_tensor(ids))

    def fit(self, data: FrameDataset, updates: int) -> float:
        """``updates`` Adam steps on minibatches drawn from all of ``data``; mean loss."""
        if self.cfg.fit_threads < 1:
            return self._fit(data, updates)
        before = torch.get_num_threads()
        torch.set_num_threads(self.cfg.fit_threads)
        try:
            return self._fit(data, updates)
        finally:
            torch.set_num_threads(before)

    def _fit(self, data: FrameDataset, updates: int) -> float:
        losses: list[float] = []
        self.fit_rows(data, updates, len(data), losses)
        return float(np.mean(losses)) if losses else float("nan")

    def fit_rows(self, data: FrameDataset, updates: int, size: int, losses: list[float]) -> None:
        """``updates`` Adam steps on minibatches of ``data``'s first ``size`` rows,
        appending each step's loss to ``losses`` (the action's; the auxiliary loss, if
        any, goes to ``aux_losses``)."""
        aux = self.auxiliary
        if aux is not None:
            mean, scale = (torch.as_tensor(a) for a in data.aux_scale(size))
        for _ in range(updates):
            rows = self.rng.integers(0, size, size=min(self.cfg.batch_size, size))
            obs = torch.as_tensor(data.observations(rows))
            target = torch.as_tensor(data.targets(rows))
            if aux is None:
                loss = regression_loss(
                    self._forward(obs, data.streams(rows)), target, self.cfg.loss
                )
                total = loss
            else:
                features = aux.encode(obs)
                loss = regression_loss(aux.act(features), target, self.cfg.loss)
                aux_target = (torch.as_tensor(data.aux_targets(rows)) - mean) / scale
                aux_loss = regression_loss(aux.head(features), aux_target) / data.aux_dim
                self.aux_losses.append(aux_loss.item())
                total = loss + self.cfg.aux_weight * aux_loss
            self.opt.zero_grad(set_to_none=True)
            total.backward()
            if self.cfg.max_grad_norm > 0:
                nn.utils.clip_grad_norm_(self.params, self.cfg.max_grad_norm)
            self.opt.step()
            losses.append(loss.item())

    def predict(
        self, obs: NDArray[np.uint8], streams: NDArray[np.int64] | None = None
    ) -> NDArray[np.float32]:
        """The student's mean actions, clipped to the unit box (batched); ``streams``:
        each row's stream (default: row ``b`` is stream ``b``)."""
        with torch.no_grad():
            out = self._forward(torch.as_tensor(np.asarray(obs, dtype=np.uint8)), streams)
        return np.clip(out.numpy(), -1.0, 1.0).astype(np.float32)

    def mean_error(
        self,
        obs: NDArray[np.uint8],
        target: NDArray[np.floating[Any]],
        streams: NDArray[np.int64] | None = None,
    ) -> float:
        """Mean absolute error to ``target`` per action dimension (held-out checks)."""
        return float(np.mean(np.abs(self.predict(obs, streams) - np.asarray(target))))


@dataclass
class RoundReport:
    """What one DAgger round did."""

    iteration: int
    beta: float
    env_steps: int  # vector-env steps times the number of streams
    samples: int  # labelled observations added (the active streams' rows)
    dataset_size: int
    dataset_bytes: int
    loss: float
    teacher_share: float  # fraction of executed actions that were the teacher's
    disagreement: float  # mean |student - teacher| over the round's states (before fitting)
    seconds: float
    #: The auxiliary loss of the round's fit (per standardised dimension; nan without one).
    aux_loss: float = float("nan")
    #: Of ``seconds``, the time spent waiting for fits beside the env steps to finish
    #: (``fit_every > 0``; 0 otherwise): high when the fitting, not the gathering, is
    #: the slower of the two.
    fit_wait_seconds: float = 0.0


def dagger(
    env: Any,
    student_key: str,
    teacher: Teacher,
    regressor: Regressor,
    cfg: DAggerConfig,
    on_round: Callable[[RoundReport], None] | None = None,
    frame_stack: int = 1,
) -> FrameDataset:
    """Run ``cfg.iterations`` DAgger rounds on a vector env; returns the aggregate.

    Each step the teacher labels every sub-env's observation, the student acts on
    the whole batch at once (one forward pass), and each sub-env executes the
    teacher's action with probability ``beta`` (else the student's). After a round
    the student is fitted to everything gathered so far. ``frame_stack``: frames
    stacked in the student's image (its channels are ``frame_stack`` frames).
    Rows that ``info["active"]`` marks out are not labelled, stored or counted.
    """
    space = env.single_observation_space
    if not hasattr(space, "spaces") or student_key not in space.spaces:
        raise ConfigError(f"dagger needs a Dict observation with key {student_key!r}")
    image = space.spaces[student_key]
    scaler = ActionScaler(env.single_action_space)
    num = int(env.num_envs)
    h, w, channels = image.shape
    if frame_stack < 1 or channels % frame_stack:
        raise ConfigError(f"dagger: {channels} image channels are not {frame_stack} frames")
    aux = regressor.auxiliary
    aux_dim = 0
    if aux is not None:
        if aux.key not in space.spaces:
            raise ConfigError(f"dagger: the auxiliary target {aux.key!r} is not an observation key")
        aux_dim = int(np.prod(space.spaces[aux.key].shape))
    data = FrameDataset((h, w, channels // frame_stack), frame_stack, scaler.dim, aux_dim)
    rng = np.random.default_rng(cfg.seed)
    everyone = np.arange(num)
    obs, info = env.reset(seed=int(rng.integers(2**31 - 1)))
    active = _active(info, num)
    steps = max(1, cfg.steps_per_iteration // num)

    def updates_for(n: int) -> int:
        return max(1, round(cfg.updates_per_sample * n / cfg.batch_size))

    beside = make_chunk_fit(regressor, data, cfg.fit_in_process) if cfg.fit_every else None
    averaged = WeightAverage(regressor.params)
    chunk: list[Rows] = []  # rows gathered since the last chunk went to be fitted
    unfitted = 0
    try:
        for it in range(cfg.iterations):
            t0 = time.perf_counter()
            beta = cfg.beta(it)
            taught = samples = 0
            gaps = []
            losses: list[float] = []
            waited = 0.0
            aux_from = len(regressor.aux_losses)
            for _ in range(steps):
                labels = np.clip(np.asarray(teacher(obs), dtype=np.float32), -1.0, 1.0)
                own = regressor.predict(obs[student_key], everyone)
                live = np.flatnonzero(active)
                rows = (obs[student_key][live], labels[live], live,
                        None if aux is None else obs[aux.key][live])  # fmt: skip
                data.add(*rows)
                gaps.append(float(np.mean(np.abs(own[live] - labels[live]))) if len(live) else 0.0)
                use_teacher = rng.random(num) < beta
                taught += int(use_teacher[live].sum())
                samples += len(live)
                act = np.where(use_teacher[:, None], labels, own)
                if cfg.action_noise:
                    noise = rng.normal(0.0, cfg.action_noise, act.shape).astype(np.float32)
                    act = np.clip(act + noise, -1.0, 1.0)
                obs, _, _, _, info = env.step(scaler.to_env(act))
                active = _active(info, num)
                if beside is not None:
                    chunk.append(rows)
                    unfitted += len(live)
                    if unfitted >= cfg.fit_every:
                        w0 = time.perf_counter()
                        losses += beside.collect()  # the student takes the last chunk's fit
                        waited += time.perf_counter() - w0
                        beside.submit(chunk, updates_for(unfitted))
                        chunk, unfitted = [], 0
            if beside is not None:
                # The round's last rows are fitted before it ends: its report (and an
                # evaluation after it) sees the student fitted to everything gathered.
                w0 = time.perf_counter()
                losses += beside.collect()
                if unfitted and len(data):
                    beside.submit(chunk, updates_for(unfitted))
                    losses += beside.collect()
                waited += time.perf_counter() - w0
                chunk, unfitted = [], 0
                loss = float(np.mean(losses)) if losses else float("nan")
            else:
                loss = regressor.fit(data, updates_for(samples)) if len(data) else float("nan")
            if it >= cfg.iterations - cfg.average_rounds:
                averaged.add()
                if it == cfg.iterations - 1:
                    averaged.apply()  # the last round's report and evaluation see the mean
            if on_round is not None:
                on_round(
                    RoundReport(
                        iteration=it,
                        beta=beta,
                        env_steps=steps * num,
                        samples=samples,
                        dataset_size=len(data),
                        dataset_bytes=data.nbytes,
                        loss=loss,
                        teacher_share=taught / max(samples, 1),
                        disagreement=float(np.mean(gaps)),
                        seconds=time.perf_counter() - t0,
                        aux_loss=float(np.mean(regressor.aux_losses[aux_from:]))
                        if aux is not None and len(regressor.aux_losses) > aux_from
                        else float("nan"),
                        fit_wait_seconds=waited,
                    )
                )
    finally:
        if beside is not None:
            beside.close()
    return data


class WeightAverage:
    """A running mean of a set of parameters' values, written back by :meth:`apply`."""

    def __init__(self, params: Sequence[nn.Parameter]) -> None:
        self.params = list(params)
        self.sums = [torch.zeros_like(p, dtype=torch.float64) for p in self.params]
        self.count = 0

    def add(self) -> None:
        """Add the parameters' current values to the mean."""
        with torch.no_grad():
            for total, p in zip(self.sums, self.params, strict=True):
                total += p.detach().double()
        self.count += 1

    def apply(self) -> None:
        """Set the parameters to the mean of the values added (one value: unchanged)."""
        if self.count < 2:
            return
        with torch.no_grad():
            for total, p in zip(self.sums, self.params, strict=True):
                p.copy_((total / self.count).to(p.dtype))


def _active(info: Mapping[str, Any], num: int) -> NDArray[np.bool_]:
    """Which streams are in play (``info["active"]``; all of them when absent)."""
    if isinstance(info, Mapping) and "active" in info:
        return np.asarray(info["active"], dtype=bool).reshape(num)
    return np.ones(num, dtype=bool)


__all__ = [
    "DAggerConfig",
    "FrameDataset",
    "Regressor",
    "RoundReport",
    "Teacher",
    "WeightAverage",
    "dagger",
    "regression_loss",
]
