"""Shared helpers for learner tests."""

from __future__ import annotations

from typing import Any

import torch
from torch import nn


def flat_params(*modules: nn.Module) -> torch.Tensor:
    """All parameters of ``modules`` as one vector (a copy)."""
    return torch.cat([p.detach().flatten().clone() for m in modules for p in m.parameters()])


def module_params(modules: dict[str, nn.Module]) -> dict[str, torch.Tensor]:
    """Parameters per module name."""
    return {k: flat_params(m) for k, m in modules.items()}


def same_params(a: dict[str, torch.Tensor], b: dict[str, torch.Tensor]) -> bool:
    """Bit-identical parameter dicts."""
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def optimal_total(env: Any, episodes: int, first_seed: int) -> float:
    """The analytic best return of a toy env summed over the episodes seeded
    ``first_seed``, ``first_seed + 1``, ... (the episodes an evaluation with the same
    seeds plays)."""
    best = 0.0
    for k in range(episodes):
        env.reset(seed=first_seed + k)
        best += env.optimal_return()
    return best
