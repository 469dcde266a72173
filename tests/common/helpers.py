"""Shared helpers for learner tests."""

from __future__ import annotations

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
