"""What :mod:`~robust_marl.algos.ppo` and :mod:`~robust_marl.algos.mappo` share: the
policy's initialisation and the clipped-PPO loss terms, written once.

The two learners collect differently (a vector env of one agent; a ParallelEnv
of several with a centralised value net) but start their policies alike and
update with the same objective: normalised advantages, the clipped surrogate,
the (optionally clipped) value loss and the same four statistics per minibatch.
Keeping those here means a fix to the objective reaches both learners at once.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import torch
from torch import nn

from robust_marl.common.nets import MLP, init_module

#: Per-sample value error: (prediction, target) -> loss of each sample.
SampleError = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]

#: The statistics :func:`record_minibatch` appends to, one list per name.
MINIBATCH_STATS = ("policy", "value", "entropy", "approx_kl")


def init_policy(module: nn.Module, generator: torch.Generator, heads: Iterable[MLP]) -> None:
    """Orthogonal initialisation of ``module`` from ``generator``, then the last layer of
    each policy head in ``heads`` scaled by 0.01, so that the mean actions start near
    zero (and the value estimates calm)."""
    init_module(module, generator, orthogonal=True)
    with torch.no_grad():
        for head in heads:
            last = head.net[-1]
            assert isinstance(last, nn.Linear)
            last.weight.mul_(0.01)


def half_squared_error(value: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Half the squared error of each sample (the value loss of the PPO paper)."""
    return 0.5 * (value - target) ** 2


def normalized_advantages(adv: torch.Tensor, normalize: bool) -> torch.Tensor:
    """``adv`` shifted to mean 0 and scaled to std 1 when ``normalize`` (and there is
    more than one sample: one sample has no spread), else unchanged."""
    if normalize and adv.numel() > 1:
        return (adv - adv.mean()) / (adv.std() + 1e-8)
    return adv


def clipped_surrogate(adv: torch.Tensor, ratio: torch.Tensor, clip_coef: float) -> torch.Tensor:
    """The clipped surrogate objective, as a loss to minimise (its negation)."""
    return torch.max(-adv * ratio, -adv * ratio.clamp(1 - clip_coef, 1 + clip_coef)).mean()


def value_loss(
    value: torch.Tensor,
    old_value: torch.Tensor,
    target: torch.Tensor,
    clip_coef: float,
    clip: bool,
    error: SampleError = half_squared_error,
) -> torch.Tensor:
    """The mean value loss; with ``clip``, the larger of the errors of the new value and
    of the new value kept within ``clip_coef`` of the one the rollout saw."""
    err = error(value, target)
    if not clip:
        return err.mean()
    v_clip = old_value + (value - old_value).clamp(-clip_coef, clip_coef)
    return torch.max(err, error(v_clip, target)).mean()


def record_minibatch(
    stats: dict[str, list[float]],
    policy_loss: torch.Tensor,
    v_loss: torch.Tensor,
    entropy: torch.Tensor,
    ratio: torch.Tensor,
    log_ratio: torch.Tensor,
) -> None:
    """Append one minibatch's losses and its approximate KL (the ``(r - 1) - log r``
    estimator, Schulman's k3) to ``stats`` (keys :data:`MINIBATCH_STATS`)."""
    with torch.no_grad():
        stats["policy"].append(policy_loss.item())
        stats["value"].append(v_loss.item())
        stats["entropy"].append(entropy.item())
        stats["approx_kl"].append(((ratio - 1) - log_ratio).mean().item())
