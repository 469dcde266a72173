"""Nature agents: a network per learner that picks the worst point of its uncertainty set."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from gymnasium import spaces
from torch import nn

from robust_marl.common.nets import MLP, CNNSpec, ObsTensor, build_encoder
from robust_marl.robust.weight_sets import WeightSet

#: Scale of a nature's last layer at initialisation: it starts near the set's
#: centre (hull centroid, box/ball nominal point) rather than at a random corner.
NATURE_OUT_SCALE = 0.01


class NatureNet(nn.Module):
    """Nature agent: centralised input -> raw vector -> a point of ``weight_set``.

    The input is the critics' centralised input (``state()`` or all agents'
    observations), each part with its own encoder.
    """

    def __init__(
        self,
        input_spaces: Sequence[spaces.Space],
        weight_set: WeightSet,
        hidden: Sequence[int] = (64, 64),
        cnn: CNNSpec | None = None,
    ) -> None:
        super().__init__()
        self.weight_set = weight_set
        encoders = [build_encoder(s, cnn) for s in input_spaces]
        self.encoders = nn.ModuleList(encoders)
        width = sum(e.out_dim for e in encoders)
        self.head = MLP(width, hidden, weight_set.param_dim)

    def raw(self, inputs: Sequence[ObsTensor]) -> torch.Tensor:
        """The unconstrained ``(B, param_dim)`` output; ``forward`` maps it into the set."""
        feats = [enc(x) for enc, x in zip(self.encoders, inputs, strict=True)]
        return self.head(torch.cat(feats, dim=-1))

    def forward(self, inputs: Sequence[ObsTensor]) -> torch.Tensor:
        """Weightings ``(B, dim)``, float64, inside the set for any input."""
        return self.weight_set.weights_from_raw(self.raw(inputs))


# ---------------------------------------------------------------- learner
