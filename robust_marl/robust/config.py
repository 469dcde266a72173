"""The robust learner's hyper-parameters (:class:`RobustMADDPGConfig`), without torch.

:mod:`robust_marl.robust.learner` re-exports them; they live here so that checking a
preset never loads torch (the weight sets it validates build their tensors lazily).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from robust_marl.algos.configs import MADDPGConfig
from robust_marl.errors import ConfigError
from robust_marl.robust.weight_sets import (
    HullWeightSet,
    WeightSet,
    check_term_names,
    current_spec,
    make_weight_set,
)

#: Where a nature starts. ``"centre"``: its set's centre (the hull's centroid,
#: the box's or ball's nominal point). ``"nominal"``: the nominal weighting,
#: which for a box or a ball is the centre already and for a hull is the
#: nominal vertex (``include_nominal = true``) at :data:`NOMINAL_START_MASS`.
#: Why an option: a hull's centroid can be far from every arena (on mpe2
#: simple_spread the centroid of {coverage, safety, nominal} charges 3.5 per
#: collision, the nominal reward 0.5). Measured there (3 seeds, 25,000 steps,
#: ``docs/results/robust_learner_experiments.md`` section 4) it changes nothing (worst
#: arena +0.4, p = 0.80), so the centre stays the default.
NATURE_STARTS = ("centre", "nominal")

#: How nature answers. ``"network"``: a nature network ``pi^0(s)``,
#: descending on ``w(s) . T(x, mu(o))``. ``"exact"``: no network; at every sample
#: nature plays ``argmin_{w in W} w . T(x, mu(o))`` itself, which every set
#: computes in closed form (:meth:`WeightSet.worst_case`: a hull's worst
#: vertex, a box's sign corner, a ball's boundary point): the minimiser the
#: network is trained to approximate, without its lag. Measured (same section):
#: on mpe2 simple_spread +2.5 worst arena over the network (3 seeds, p = 0.17,
#: within noise); on a game whose saddle is an interior mixture of weightings it
#: chatters between vertices (actions up to 0.23 from the max-min answer, where
#: the network settles within 0.06), so the network stays the default.
#: ``"per_sample"``: no network and no term critic; each replayed sample's
#: weighting is the worst case of *its own* stored terms, ``argmin_w w . t(s, a)``:
#: nature sees the action (an (s, a)-rectangular set), so an action cannot earn
#: the lighter weighting that nature chose against another one. It is the
#: per-step worst case the robust evaluation's "exact state-wise worst" charges
#: a deterministic policy, so a learner on it optimises what that score measures.
#: ``"soft_min"``: no network; the entropy-regularised version of ``"exact"``. At
#: every sample nature mixes the hull's vertices with weights ``softmax(-Q_v /
#: nature_temperature)``, ``Q_v`` the term critic's value of vertex ``v`` at the
#: current actions (:meth:`HullWeightSet.soft_worst_case`). It charges at most
#: ``nature_temperature * log(K)`` per step more than the exact worst case and,
#: where two vertices nearly tie, moves between them smoothly rather than in a jump
#: (as a slow nature network does, but without its lag in time). Hulls only.
NATURE_MODES = ("network", "exact", "per_sample", "soft_min")
NOMINAL_START_MASS = 0.95


@dataclass
class RobustMADDPGConfig(MADDPGConfig):
    """MADDPG's config plus the reward model and the natures.

    ``term_names`` are the reward terms the weights apply to, in the env's
    order (racing: a subsequence of ``racing.rewards.TERM_NAMES``);
    ``nominal_weights`` the env's own weighting; ``uncertainty`` the set of
    every learning agent (see :func:`make_weight_set`), ``agent_uncertainty``
    per-agent overrides. ``terms_key`` is where each agent's info holds its
    term table. Timescales: the critic should be fastest (``critic_lr``),
    actors (``actor_lr``) and natures (``nature_lr``, one step every
    ``nature_every`` updates) slower. ``nature_target`` is what nature descends
    on: ``"current"`` (the term critic at the current actors' actions, module
    docstring) or ``"replay"`` (the stored terms of the replayed actions); the
    term critic has its own ``term_critic_lr`` (0: the critic's rate) and
    ``term_critic_hidden``. ``nature_start`` is where the natures begin
    (:data:`NATURE_STARTS`: the set's centre, or its nominal weighting).
    ``nature_mode`` (:data:`NATURE_MODES`) is ``"network"`` (a nature
    network) or ``"exact"``: no network, each sample's weighting is the set's
    exact worst case of the term critic at the current actions; ``"soft_min"``
    its softmax version at temperature ``nature_temperature`` (reward units per
    step). ``nature_lr_final`` > 0 anneals a nature network's rate from
    ``nature_lr`` to it over the first ``nature_lr_updates`` updates
    (:func:`nature_lr_at`); 0 keeps it at ``nature_lr``.
    """

    term_names: tuple[str, ...] = ()
    nominal_weights: dict[str, float] = field(default_factory=dict)
    uncertainty: dict[str, Any] = field(default_factory=lambda: {"shape": "nominal"})
    agent_uncertainty: dict[str, dict[str, Any]] = field(default_factory=dict)
    nature_lr: float = 3e-4
    nature_hidden: tuple[int, ...] = (64, 64)
    nature_every: int = 1
    nature_optimizer: str = "adam"  # "adam", or "sgd": steps shrink with the gradient at the saddle
    terms_key: str = "reward_terms"
    nature_target: str = "current"
    term_critic_lr: float = 0.0
    term_critic_hidden: tuple[int, ...] = (64, 64)
    nature_start: str = "centre"
    nature_mode: str = "network"
    nature_lr_final: float = 0.0
    nature_lr_updates: int = 0
    nature_temperature: float = 0.2

    def __post_init__(self) -> None:
        super().__post_init__()
        self.term_names = check_term_names(self.term_names)
        self.nature_hidden = tuple(self.nature_hidden)
        self.term_critic_hidden = tuple(self.term_critic_hidden)
        if self.nature_target not in ("current", "replay"):
            raise ConfigError(
                f"nature_target must be 'current' or 'replay', got {self.nature_target!r}"
            )
        if self.nature_start not in NATURE_STARTS:
            raise ConfigError(
                f"nature_start must be one of {NATURE_STARTS}, got {self.nature_start!r}"
            )
        if self.nature_mode not in NATURE_MODES:
            raise ConfigError(
                f"nature_mode must be one of {NATURE_MODES}, got {self.nature_mode!r}"
            )
        if self.nature_mode in ("exact", "soft_min") and self.nature_target != "current":
            raise ConfigError(
                f"nature_mode = {self.nature_mode!r} weights the term critic at the "
                "current actions; it needs nature_target = 'current'"
            )
        if not 0 < self.nature_temperature < np.inf:
            raise ConfigError(
                f"RobustMADDPGConfig.nature_temperature must be > 0 and finite, "
                f"got {self.nature_temperature}"
            )
        self._check_nature_lr_schedule()
        if self.term_critic_lr < 0:
            raise ConfigError(f"term_critic_lr must be >= 0, got {self.term_critic_lr}")
        self.nominal_weights = {str(k): float(v) for k, v in self.nominal_weights.items()}
        if not self.nature_lr > 0:
            raise ConfigError(f"RobustMADDPGConfig.nature_lr must be > 0, got {self.nature_lr}")
        if self.nature_every < 1:
            raise ConfigError(
                f"RobustMADDPGConfig.nature_every must be >= 1, got {self.nature_every}"
            )
        if self.nature_optimizer not in ("adam", "sgd"):
            raise ConfigError(
                f"nature_optimizer must be 'adam' or 'sgd', got {self.nature_optimizer!r}"
            )
        # Held with the current key names, so that a config saved again writes them.
        self.uncertainty = current_spec(self.uncertainty)
        self.agent_uncertainty = {
            str(a): current_spec(spec) for a, spec in self.agent_uncertainty.items()
        }
        for spec in (self.uncertainty, *self.agent_uncertainty.values()):
            ws = make_weight_set(spec, self.term_names, self.nominal_weights)  # validates
            if self.nature_mode == "soft_min" and not isinstance(ws, HullWeightSet):
                raise ConfigError(
                    f"nature_mode = 'soft_min' mixes a hull's vertices; the set {spec} is a "
                    f"{spec.get('shape')!r}, not a hull (use nature_mode = 'exact')"
                )
            if self.nature_start == "nominal":
                nominal_vertex(ws)  # a hull without the nominal vertex is refused here

    def _check_nature_lr_schedule(self) -> None:
        if not self.nature_lr_final >= 0:
            raise ConfigError(
                f"RobustMADDPGConfig.nature_lr_final must be >= 0 (0: no annealing), "
                f"got {self.nature_lr_final}"
            )
        if self.nature_lr_updates < 0:
            raise ConfigError(
                f"RobustMADDPGConfig.nature_lr_updates must be >= 0, got {self.nature_lr_updates}"
            )
        if self.nature_lr_final > 0 and self.nature_lr_updates < 1:
            raise ConfigError(
                "RobustMADDPGConfig.nature_lr_final needs nature_lr_updates >= 1, the number "
                "of updates over which the rate moves"
            )
        if self.nature_lr_final > 0 and self.nature_mode != "network":
            raise ConfigError(
                f"RobustMADDPGConfig.nature_lr_final anneals a nature network's rate; "
                f"nature_mode = {self.nature_mode!r} has no network"
            )

    @classmethod
    def current_fields(cls, d: Mapping[str, Any]) -> dict[str, Any]:
        """``d`` with its uncertainty specs under their current key names (an older
        ``kind`` as ``shape``, :func:`~robust_marl.robust.weight_sets.current_spec`)."""
        out = dict(d)
        if "uncertainty" in out:
            out["uncertainty"] = current_spec(out["uncertainty"])
        per_agent = out.get("agent_uncertainty")
        if isinstance(per_agent, Mapping):
            out["agent_uncertainty"] = {a: current_spec(s) for a, s in per_agent.items()}
        return out

    def weight_set(self, agent: str) -> WeightSet:
        """The uncertainty set of ``agent``."""
        spec = self.agent_uncertainty.get(agent, self.uncertainty)
        return make_weight_set(spec, self.term_names, self.nominal_weights)


def nominal_vertex(ws: WeightSet) -> int | None:
    """The index of a hull's vertex that is its nominal weighting; None for a box or a
    ball (their raw 0 is the nominal point). A ConfigError for a hull without one."""
    if not isinstance(ws, HullWeightSet):
        return None
    hits = np.flatnonzero(np.all(np.isclose(ws.vertices, ws.nominal, rtol=0, atol=1e-12), axis=1))
    if hits.size == 0:
        raise ConfigError(
            "nature_start = 'nominal' needs the nominal weighting among the hull's vertices "
            "(set include_nominal = true)"
        )
    return int(hits[0])


def nature_lr_at(config: RobustMADDPGConfig, updates: int) -> float:
    """The nature network's learning rate at update ``updates`` (0-based).

    Without annealing (``nature_lr_final = 0``) it is ``nature_lr``. With it, the rate
    moves geometrically, ``nature_lr * (nature_lr_final / nature_lr) ** (u / H)`` for
    ``H = nature_lr_updates``, and stays at ``nature_lr_final`` from update ``H`` on.
    Geometric, so that each factor of the rate lasts equally long: a linear ramp from
    3e-5 to 3e-4 doubles the rate within the first 11% of ``H``, so the slow part would
    be over almost at once. It depends on the update count alone, so a run resumed from
    a checkpoint continues the schedule.
    """
    if config.nature_lr_final <= 0:
        return config.nature_lr
    frac = min(max(updates, 0), config.nature_lr_updates) / config.nature_lr_updates
    return float(config.nature_lr * (config.nature_lr_final / config.nature_lr) ** frac)
