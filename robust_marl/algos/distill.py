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

    def __post_init__(self) -> None:
        for name in ("iterations", "steps_per_iteration", "batch_size"):
            if getattr(self, name) < 1:
                raise ConfigError(f"DAggerConfig.{name} must be >= 1, got {getattr(self, name)}")
        if not 0.0 <= self.beta0 <= 1.0 or not 0.0 <= self.beta_decay <= 1.0:
            raise ConfigError("DAggerConfig: beta0 and beta_decay must lie in [0, 1]")
        if self.updates_per_sample <= 0 or self.lr <= 0:
            raise ConfigError("DAggerConfig: updates_per_sample and lr must be > 0")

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
    stack is rebuilt bit-exactly.
    """

    def __init__(self, frame_shape: Sequence[int], stack: int, action_dim: int) -> None:
        if stack < 1:
            raise ConfigError(f"frame stack must be >= 1, got {stack}")
        self.h, self.w, self.c = (int(n) for n in frame_shape)
        self.k = int(stack)
        self.action_dim = int(action_dim)
        self._frames = np.zeros((1024, self.h, self.w, self.c), dtype=np.uint8)
        self._index = np.zeros((1024, self.k), dtype=np.int64)
        self._targets = np.zeros((1024, self.action_dim), dtype=np.float32)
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

    def add(self, obs: NDArray[np.uint8], targets: NDArray[np.floating[Any]]) -> None:
        """Append one observation per stream (row ``b`` is stream ``b``) and its label."""
        obs = np.asarray(obs)
        if obs.dtype != np.uint8 or obs.shape[1:] != (self.h, self.w, self.c * self.k):
            raise ConfigError(
                f"FrameDataset: expected uint8 (B, {self.h}, {self.w}, {self.c * self.k}), "
                f"got {obs.dtype} {obs.shape}"
            )
        targets = np.asarray(targets, dtype=np.float32).reshape(len(obs), self.action_dim)
        self._grow("_index", self.size + len(obs))
        self._grow("_targets", self.size + len(obs))
        for b, o in enumerate(obs):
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
            self._targets[self.size] = targets[b]
            self.size += 1

    def observations(self, rows: NDArray[np.int64]) -> NDArray[np.uint8]:
        """The stacked observations of ``rows``, ``(B, H, W, c * k)``."""
        frames = self._frames[self._index[rows]]  # (B, k, H, W, c)
        return np.ascontiguousarray(frames.transpose(0, 2, 3, 1, 4)).reshape(
            len(rows), self.h, self.w, self.k * self.c
        )

    def targets(self, rows: NDArray[np.int64]) -> NDArray[np.float32]:
        """The teacher's action labels of ``rows``, ``(B, action_dim)``."""
        return self._targets[rows]


def regression_loss(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Mean squared error between the student's mean action and the teacher's (unit box)."""
    return ((pred - target) ** 2).sum(-1).mean()


class Regressor:
    """Fits a student's mean action (``policy(obs) -> (B, A)``) to a FrameDataset."""

    def __init__(
        self,
        policy: Callable[[torch.Tensor], torch.Tensor],
        params: Sequence[nn.Parameter],
        cfg: DAggerConfig,
    ) -> None:
        self.policy = policy
        self.params = list(params)
        self.cfg = cfg
        self.opt = torch.optim.Adam(self.params, lr=cfg.lr)
        self.rng = np.random.default_rng(cfg.seed + 1)

    def fit(self, data: FrameDataset, updates: int) -> float:
        """``updates`` Adam steps on minibatches drawn from all of ``data``; mean loss."""
        losses = []
        for _ in range(updates):
            rows = self.rng.integers(0, len(data), size=min(self.cfg.batch_size, len(data)))
            obs = torch.as_tensor(data.observations(rows))
            target = torch.as_tensor(data.targets(rows))
            loss = regression_loss(self.policy(obs), target)
            self.opt.zero_grad(set_to_none=True)
            loss.backward()
            if self.cfg.max_grad_norm > 0:
                nn.utils.clip_grad_norm_(self.params, self.cfg.max_grad_norm)
            self.opt.step()
            losses.append(loss.item())
        return float(np.mean(losses)) if losses else float("nan")

    def predict(self, obs: NDArray[np.uint8]) -> NDArray[np.float32]:
        """The student's mean actions, clipped to the unit box (batched)."""
        with torch.no_grad():
            out = self.policy(torch.as_tensor(np.asarray(obs, dtype=np.uint8)))
        return np.clip(out.numpy(), -1.0, 1.0).astype(np.float32)

    def mean_error(self, obs: NDArray[np.uint8], target: NDArray[np.floating[Any]]) -> float:
        """Mean absolute error to ``target`` per action dimension (held-out checks)."""
        return float(np.mean(np.abs(self.predict(obs) - np.asarray(target))))


@dataclass
class RoundReport:
    """What one DAgger round did."""

    iteration: int
    beta: float
    env_steps: int
    dataset_size: int
    dataset_bytes: int
    loss: float
    teacher_share: float  # fraction of executed actions that were the teacher's
    disagreement: float  # mean |student - teacher| over the round's states (before fitting)
    seconds: float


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
    data = FrameDataset((h, w, channels // frame_stack), frame_stack, scaler.dim)
    rng = np.random.default_rng(cfg.seed)
    obs, _ = env.reset(seed=int(rng.integers(2**31 - 1)))
    steps = max(1, cfg.steps_per_iteration // num)
    for it in range(cfg.iterations):
        t0 = time.perf_counter()
        beta = cfg.beta(it)
        taught = 0
        gaps = []
        for _ in range(steps):
            labels = np.clip(np.asarray(teacher(obs), dtype=np.float32), -1.0, 1.0)
            own = regressor.predict(obs[student_key])
            data.add(obs[student_key], labels)
            gaps.append(float(np.mean(np.abs(own - labels))))
            use_teacher = rng.random(num) < beta
            taught += int(use_teacher.sum())
            act = np.where(use_teacher[:, None], labels, own)
            obs, _, _, _, _ = env.step(scaler.to_env(act))
        updates = max(1, round(cfg.updates_per_sample * steps * num / cfg.batch_size))
        loss = regressor.fit(data, updates)
        if on_round is not None:
            on_round(
                RoundReport(
                    iteration=it,
                    beta=beta,
                    env_steps=steps * num,
                    dataset_size=len(data),
                    dataset_bytes=data.nbytes,
                    loss=loss,
                    teacher_share=taught / (steps * num),
                    disagreement=float(np.mean(gaps)),
                    seconds=time.perf_counter() - t0,
                )
            )
    return data


__all__ = [
    "DAggerConfig",
    "FrameDataset",
    "Regressor",
    "RoundReport",
    "Teacher",
    "dagger",
    "regression_loss",
]
