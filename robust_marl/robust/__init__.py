"""Robust MARL under reward uncertainty: weight sets, nature agents, the robust
actor-critic learner (:class:`RobustMADDPG`) and its evaluation."""

from robust_marl.robust.learner import RobustMADDPG, RobustMADDPGConfig
from robust_marl.robust.nature import NatureNet
from robust_marl.robust.weight_sets import (
    BallWeightSet,
    BoxWeightSet,
    HullWeightSet,
    WeightSet,
    make_weight_set,
    weight_vector,
    weighted_sum,
)

__all__ = [
    "BallWeightSet",
    "BoxWeightSet",
    "HullWeightSet",
    "NatureNet",
    "RobustMADDPG",
    "RobustMADDPGConfig",
    "WeightSet",
    "make_weight_set",
    "weight_vector",
    "weighted_sum",
]
