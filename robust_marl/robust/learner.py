"""Robust actor-critic (Zhang et al., NeurIPS 2020) on top of :class:`~robust_marl.algos.maddpg.MADDPG`.

The reward of learner ``i`` is uncertain. The env reports, every step, a
vector of named reward *terms* ``t`` (``info[agent]["reward_terms"]``) and its
own reward is a weighting ``w_nominal . t``; the uncertainty set is a set of
weightings ``W_i`` around that nominal one. Three shapes of set:

* :class:`HullWeightSet`: the convex hull of K candidate weightings (for
  example the customised rewards of K arenas);
* :class:`BoxWeightSet`: per-term intervals ``nominal +- radius``;
* :class:`BallWeightSet`: an L2 ball ``||(w - nominal) / scale|| <= radius``
  (an ellipsoid when the per-term scales differ; scale 0 pins a term).

Every set gives the exact worst case ``min_{w in W} w . t`` of a term vector
(for evaluation and tests) and a differentiable map from an unconstrained
vector to a point of the set (softmax weights over the hull's vertices,
tanh-scaled box, scaled projection onto the ball), so a *nature* network
``pi^{0,i}: s -> W_i`` on the centralised state can never leave the set.

:class:`RobustMADDPG` is MADDPG with, per learner ``i``:

* critic target ``y = pi^{0,i}(s) . t_i + gamma * Q'_i(s', a')`` (the buffer
  stores the term vectors, not one scalar; nature reads ``s``, the state the
  reward was earned in, never ``s'``);
* the actor ascends ``Q_i`` exactly as in MADDPG;
* nature descends on the reward it would pick *against the current actors*
  (``nature_target="current"``, the default), with its own learning rate
  ``nature_lr`` and period ``nature_every``, so the critic can run on the
  faster timescale (``critic_lr`` > ``actor_lr``, ``nature_lr``).

Why a term critic. In the robust Bellman equation nature at ``s`` solves
``min_{w in W_i} E_{a ~ pi(s)} [w . t_i(s, a)] + gamma E V_i(s')``; the
transitions do not depend on nature, so only the first part matters, and it
is taken at the *current* joint policy. Descending on ``w(s) . t`` over the
replay buffer's stored actions (``nature_target="replay"``) answers
another question: the worst weighting for whatever the actors did when the
sample was collected, thousands of updates ago, while the actors take their
own step at the same time. A *term critic* ``T_i(x, a) ~ E[t_i | s, a]``
(a vector-valued centralised critic regressed on the stored term vectors,
one step of supervised learning, no bootstrapping) lets nature evaluate its
choice at the current actions: it minimises ``w_i(s) . T_i(x, mu(o))``. The
alternative, nature on recent on-policy transitions only, would throw away
most of the replay buffer and still lag the actors by the length of the
window; the term critic uses every sample and is exact at its fixed point
(``T`` is the conditional mean, so ``w . T`` is the expected reward for any
``w``). ``nature_target="replay"`` keeps the old rule for comparison.

Singleton sets have nothing to learn: their nature and term-critic steps are
skipped (no term critic is built), and the learner *is* MADDPG: the rewards
are computed in float64 in the env's term order, as the env computes its own
weighted sum, so they equal the stored scalar rewards bit for bit, and the
nature networks draw from their own torch generator.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from gymnasium import spaces
from torch import nn

from robust_marl.algos.maddpg import MADDPG, MADDPGConfig
from robust_marl.common.buffers import ExtraSpecs, MultiAgentBatch
from robust_marl.common.device import to_device
from robust_marl.common.nets import CentralCritic, ObsTensor, init_module
from robust_marl.errors import ConfigError
from robust_marl.robust.config import NATURE_MODES as NATURE_MODES
from robust_marl.robust.config import NATURE_STARTS as NATURE_STARTS
from robust_marl.robust.config import NOMINAL_START_MASS as NOMINAL_START_MASS
from robust_marl.robust.config import RobustMADDPGConfig as RobustMADDPGConfig
from robust_marl.robust.config import nature_lr_at
from robust_marl.robust.config import nominal_vertex as nominal_vertex
from robust_marl.robust.nature import NATURE_OUT_SCALE, NatureNet
from robust_marl.robust.weight_sets import (
    FloatArray,
    HullWeightSet,
    WeightSet,
    weighted_sum,
)

__all__ = ["RobustMADDPG", "RobustMADDPGConfig"]

#: Offset of the nature networks' torch seed from the learner's seed: their own
#: stream, so adding natures leaves the actors' and critics' initialisation alone.
NATURE_SEED_OFFSET = 7_919


def nominal_logit(k: int) -> float:
    """The logit offset that gives one of ``k`` softmax entries :data:`NOMINAL_START_MASS`."""
    if k < 2:
        return 0.0
    m = NOMINAL_START_MASS
    return float(np.log(m * (k - 1) / (1 - m)))


class RobustMADDPG(MADDPG):
    """MADDPG whose critics regress on a nature's worst-case reward (module docstring).

    Build it like MADDPG, with a :class:`RobustMADDPGConfig`::

        cfg = RobustMADDPGConfig(critic_input="state", term_names=("progress", "center", "crash"),
                                 nominal_weights={"progress": 1, "center": 0.1, "crash": -5},
                                 uncertainty={"shape": "hull", "vertices": {...}})
        learner = RobustMADDPG.from_env(env, cfg)
        train(learner, env, total_steps=...)
    """

    kind = "RobustMADDPG"
    config_cls = RobustMADDPGConfig
    config: RobustMADDPGConfig

    def _checked_config(
        self, config: MADDPGConfig | None, agents: Sequence[str]
    ) -> RobustMADDPGConfig:
        if not isinstance(config, RobustMADDPGConfig):
            raise ConfigError("RobustMADDPG needs a RobustMADDPGConfig (term names, nominal, set)")
        unknown = sorted(set(config.agent_uncertainty) - set(agents))
        if unknown:
            raise ConfigError(
                f"agent_uncertainty names unknown agents {unknown}; agents: {list(agents)}"
            )
        return config

    @property
    def term_names(self) -> tuple[str, ...]:
        """The reward terms the weights apply to, in the env's order."""
        return self.config.term_names

    def _setup_model(self) -> None:
        """MADDPG's networks and buffer, then one nature network per learner."""
        super()._setup_model()
        cfg = self.config
        self.weight_sets: dict[str, WeightSet] = {a: cfg.weight_set(a) for a in self.learning}
        self.nature_gen = torch.Generator().manual_seed(cfg.seed + NATURE_SEED_OFFSET)
        inputs: list[spaces.Space] = (
            [self.obs_spaces[a] for a in self.agents]
            if self.state_space is None
            else [self.state_space]
        )
        self.natures: dict[str, NatureNet] = {}
        self.nature_opts: dict[str, torch.optim.Optimizer] = {}
        for a in self.learning:
            net = NatureNet(inputs, self.weight_sets[a], cfg.nature_hidden, cfg.cnn)
            init_module(net, self.nature_gen)
            with torch.no_grad():
                last = net.head.net[-1]
                assert isinstance(last, nn.Linear)
                last.weight.mul_(NATURE_OUT_SCALE)
                last.bias.mul_(NATURE_OUT_SCALE)
                k = nominal_vertex(self.weight_sets[a]) if cfg.nature_start == "nominal" else None
                if k is not None:
                    last.bias[k] += nominal_logit(self.weight_sets[a].param_dim)
            self.natures[a] = net
            self.nature_opts[a] = (
                torch.optim.Adam(net.parameters(), lr=cfg.nature_lr, foreach=True)
                if cfg.nature_optimizer == "adam"
                else torch.optim.SGD(net.parameters(), lr=cfg.nature_lr, foreach=True)
            )
        # Term critics T_i(x, a) ~ E[t_i | s, a], for the sets with something to learn.
        self.term_critics: dict[str, CentralCritic] = {}
        self.term_opts: dict[str, torch.optim.Optimizer] = {}
        if cfg.nature_target == "current" and cfg.nature_mode != "per_sample":
            joint_dim = sum(self.action_dims.values())
            lr = cfg.term_critic_lr or cfg.critic_lr
            for a in self.learning:
                if self.weight_sets[a].is_singleton:
                    continue
                tc = CentralCritic(
                    inputs, joint_dim, cfg.term_critic_hidden, cfg.cnn, len(self.term_names)
                )
                init_module(tc, self.nature_gen)
                self.term_critics[a] = tc
                self.term_opts[a] = torch.optim.Adam(tc.parameters(), lr=lr, foreach=True)

    # ------------------------------------------------------------ buffer hooks
    def extra_specs(self) -> ExtraSpecs:
        """The buffer stores each agent's term vector, float64 (see :func:`weighted_sum`)."""
        return {"terms": ((len(self.term_names),), np.float64)}

    def extras_from_infos(self, infos: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
        """Each agent's ``info[terms_key]`` table as a vector in ``term_names`` order."""
        key = self.config.terms_key
        out: dict[str, Any] = {}
        for a in self.agents:
            table = infos.get(a, {}).get(key) if isinstance(infos.get(a), Mapping) else None
            if not isinstance(table, Mapping):
                raise ConfigError(f"info[{a!r}] has no {key!r} table of reward terms")
            missing = [k for k in self.term_names if k not in table]
            if missing:
                raise ConfigError(f"info[{a!r}][{key!r}] lacks term(s) {missing}")
            out[a] = np.array([float(table[k]) for k in self.term_names], np.float64)
        return {"terms": out}

    # ------------------------------------------------------------ robust pieces
    def nature_inputs(self, batch: MultiAgentBatch) -> list[ObsTensor]:
        """Nature sees the critics' centralised input at ``s``."""
        return self.critic_inputs(batch, nxt=False)

    def nature_weights(self, batch: MultiAgentBatch, agent: str) -> torch.Tensor:
        """Nature's weightings ``(B, dim)`` for ``agent`` on ``batch`` (with gradient)."""
        return self.natures[agent](self.nature_inputs(batch))

    def reward_for(self, batch: MultiAgentBatch, agent: str) -> torch.Tensor:
        """Nature's reward ``pi^{0,i}(s) . t_i``, no gradient, float32 like the stored rewards."""
        with torch.no_grad():
            if self.config.nature_mode == "per_sample":
                worst, _ = self.weight_sets[agent].worst_case(
                    batch.extras["terms"][agent].cpu().numpy()
                )
                w = torch.from_numpy(np.ascontiguousarray(worst)).to(self.device)
            elif self.config.nature_mode == "exact" and agent in self.term_critics:
                worst, _ = self.weight_sets[agent].worst_case(
                    self.current_terms(batch, agent).cpu().numpy()
                )
                w = torch.from_numpy(np.ascontiguousarray(worst)).to(self.device)
            elif self.config.nature_mode == "soft_min" and agent in self.term_critics:
                ws = self.weight_sets[agent]
                assert isinstance(ws, HullWeightSet)  # the config admits hulls only
                soft, _ = ws.soft_worst_case(
                    self.current_terms(batch, agent).cpu().numpy(), self.config.nature_temperature
                )
                w = torch.from_numpy(np.ascontiguousarray(soft)).to(self.device)
            else:
                w = self.nature_weights(batch, agent)
            return weighted_sum(w, batch.extras["terms"][agent]).float()

    def current_terms(self, batch: MultiAgentBatch, agent: str) -> torch.Tensor:
        """``T_i(x, mu(o))``: the term critic's expected terms at the current actors'
        joint action, float64, no gradient."""
        with torch.no_grad():
            acts = {a: self.actors[a](batch.obs[a]) for a in self.agents}
            x = self.critic_inputs(batch, nxt=False)
            return self.term_critics[agent](x, self.joint_action(acts)).double()

    def term_critic_loss(self, batch: MultiAgentBatch, agent: str) -> torch.Tensor:
        """Mean squared error of ``T_i(x, a)`` against the stored term vectors."""
        x = self.critic_inputs(batch, nxt=False)
        pred = self.term_critics[agent](x, self.joint_action(batch.actions))
        return F.mse_loss(pred, batch.extras["terms"][agent].float())

    def nature_loss(self, batch: MultiAgentBatch, agent: str) -> torch.Tensor:
        """Mean reward nature picks (at the current actions, or the replayed ones with
        ``nature_target="replay"``); nature descends on it."""
        w = self.nature_weights(batch, agent)
        if agent in self.term_critics:
            return weighted_sum(w, self.current_terms(batch, agent)).mean()
        return weighted_sum(w, batch.extras["terms"][agent]).mean()

    def further_steps(self, batch: MultiAgentBatch, agent: str, metrics: dict[str, float]) -> None:
        """After MADDPG's critic and actor steps, the term critic's and (every
        ``nature_every`` updates) nature's; a singleton set skips both."""
        if self.weight_sets[agent].is_singleton:
            return
        if agent in self.term_critics:
            t_loss = self.term_critic_loss(batch, agent)
            self._step(self.term_opts[agent], t_loss, self._params[f"term_critic/{agent}"])
            metrics[f"losses/term_critic/{agent}"] = float(t_loss.item())
        if self.config.nature_mode == "network" and self.updates % self.config.nature_every == 0:
            for group in self.nature_opts[agent].param_groups:  # the annealed rate, if any
                group["lr"] = nature_lr_at(self.config, self.updates)
            loss = self.nature_loss(batch, agent)
            self._step(self.nature_opts[agent], loss, self._params[f"nature/{agent}"])
            metrics[f"losses/nature/{agent}"] = float(loss.item())

    def nature_point(self, agent: str, centralised: Sequence[Any]) -> FloatArray:
        """Nature's weighting for one centralised input (``[state]`` or all observations)."""
        if self.config.nature_mode != "network":
            raise ConfigError(
                f"a nature_mode = {self.config.nature_mode!r} nature has no network: its "
                "weighting is a closed-form worst case per sample (reward_for)"
            )
        parts: list[ObsTensor] = []
        spaces_ = (
            [self.obs_spaces[a] for a in self.agents]
            if self.state_space is None
            else [self.state_space]
        )
        for sp, x in zip(spaces_, centralised, strict=True):
            parts.append(
                {k: torch.as_tensor(np.asarray(v))[None] for k, v in x.items()}
                if isinstance(sp, spaces.Dict)
                else torch.as_tensor(np.asarray(x))[None]
            )
        with torch.no_grad():
            return self.natures[agent](to_device(parts, self.device))[0].cpu().numpy()

    # ------------------------------------------------------------ checkpoints
    def modules(self) -> dict[str, nn.Module]:
        """MADDPG's networks, the natures and the term critics."""
        mods = super().modules()
        mods.update({f"nature/{a}": m for a, m in self.natures.items()})
        mods.update({f"term_critic/{a}": m for a, m in self.term_critics.items()})
        return mods

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        """MADDPG's optimisers, the natures' and the term critics'."""
        opts = super().optimizers()
        opts.update({f"nature/{a}": o for a, o in self.nature_opts.items()})
        opts.update({f"term_critic/{a}": o for a, o in self.term_opts.items()})
        return opts
