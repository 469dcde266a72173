"""MADDPG (Lowe et al. 2017) for continuous actions on any PettingZoo ``ParallelEnv``.

Each agent has a deterministic actor on its *own* observation and, unless
frozen, a critic ``Q_i(x, a_1..a_N)`` on a centralised input ``x``: either all
agents' observations (``critic_input="obs"``) or the env's ``state()`` vector
(``critic_input="state"``, the god camera). Targets use soft-updated
target networks; exploration adds Gaussian noise in the actors' [-1, 1] scale.

The update is split into small pieces that the robust learner and M3DDPG reuse:
:meth:`MADDPG.sample_batch`, :meth:`MADDPG.reward_for` (the reward a critic
regresses on; the robust learner substitutes nature's choice),
:meth:`MADDPG.target_next_actions` (the joint next action a target is taken at;
M3DDPG moves the others'), :meth:`MADDPG.critic_target`,
:meth:`MADDPG.critic_loss`, :meth:`MADDPG.actor_loss`,
:meth:`MADDPG.update_agent` (then :meth:`MADDPG.further_steps`, the robust
learner's term critic and nature) and :meth:`MADDPG.soft_update_targets`.

Frozen agents (stage 2's fixed-policy opponents) act with their actor, without
noise, and are never updated; :meth:`MADDPG.load_actor` loads one from a
checkpoint.
"""

from __future__ import annotations

import copy
import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from gymnasium import spaces
from torch import nn

from robust_marl.algos.configs import MADDPGConfig as MADDPGConfig
from robust_marl.algos.multi_agent import MultiAgentLearner
from robust_marl.common.buffers import ExtraSpecs, MultiAgentBatch, MultiAgentReplayBuffer
from robust_marl.common.checkpoint import load_checkpoint, load_module_state
from robust_marl.common.device import to_device
from robust_marl.common.nets import (
    Actor,
    CentralCritic,
    ObsTensor,
    hard_update,
    init_module,
    obs_to_tensor,
    soft_update_params,
)
from robust_marl.common.training import StepReport, progress_point, stop_point
from robust_marl.errors import ConfigError


def space_signature(space: spaces.Space) -> Any:
    """Plain description of a space (for checkpoint compatibility checks)."""
    if isinstance(space, spaces.Dict):
        return {k: space_signature(s) for k, s in sorted(space.spaces.items())}
    if isinstance(space, spaces.Box):
        return {"shape": list(space.shape), "dtype": str(space.dtype)}
    if isinstance(space, spaces.Discrete):
        return {"discrete": int(space.n)}
    raise ConfigError(f"unsupported space {space!r}")


class MADDPG(MultiAgentLearner):
    """Centralised-critic, decentralised-actor learner for a ``ParallelEnv``, built as
    every :class:`~robust_marl.algos.multi_agent.MultiAgentLearner` is; ``state_space``
    (the env's ``state()`` space) is needed for ``critic_input="state"`` only."""

    kind = "MADDPG"
    config_cls = MADDPGConfig

    def _checked_state_space(self, state_space: spaces.Space | None) -> spaces.Space | None:
        """The ``state()`` space with ``critic_input="state"`` (a 1-d ``Box``), else None."""
        if self.config.critic_input != "state":
            return None
        if not (isinstance(state_space, spaces.Box) and len(state_space.shape) == 1):
            raise ConfigError("critic_input='state' needs a 1-d Box state_space (env.state())")
        return state_space

    @classmethod
    def _env_state_space(cls, env: Any, config: MADDPGConfig) -> spaces.Space | None:
        if config.critic_input != "state":
            return None
        state_space = getattr(env, "state_space", None)
        if state_space is None:
            raise ConfigError("critic_input='state' needs env.state_space and env.state()")
        return state_space

    def _build(self) -> None:
        """Which agents learn (the frozen ones act only), then the model and its
        parameter cache."""
        unknown = set(self.config.frozen) - set(self.agents)
        if unknown:
            raise ConfigError(f"frozen agents {sorted(unknown)} are not among {self.agents}")
        self.action_dims = {a: self.scalers[a].dim for a in self.agents}
        self.learning = [a for a in self.agents if a not in self.config.frozen]
        self._state: np.ndarray | None = None
        super()._build()
        self._cache_parameters()

    def _checked_config(self, config: MADDPGConfig | None, agents: Sequence[str]) -> MADDPGConfig:
        """The config this learner runs with (the default one for None); a subclass whose
        config must hold more checks it here, before anything is built."""
        return config or MADDPGConfig()

    def _setup_model(self) -> None:
        """Build the networks, optimisers and replay buffer (Stable-Baselines3's order:
        ``__init__`` stores the settings, this builds; subclasses extend it after ``super()``)."""
        cfg = self.config
        joint_dim = sum(self.action_dims.values())
        critic_spaces: list[spaces.Space] = (
            [self.obs_spaces[a] for a in self.agents]
            if self.state_space is None
            else [self.state_space]
        )
        self.actors: dict[str, Actor] = {}
        self.target_actors: dict[str, Actor] = {}
        self.critics: dict[str, CentralCritic] = {}
        self.target_critics: dict[str, CentralCritic] = {}
        self.critics2: dict[str, CentralCritic] = {}  # twin critics (TD3), when enabled
        self.target_critics2: dict[str, CentralCritic] = {}
        self.actor_opts: dict[str, torch.optim.Optimizer] = {}
        self.critic_opts: dict[str, torch.optim.Optimizer] = {}
        for a in self.agents:
            actor = Actor(self.obs_spaces[a], self.action_dims[a], cfg.actor_hidden, cfg.cnn)
            init_module(actor, self.torch_gen)
            self.actors[a] = actor
            if a in cfg.frozen:
                actor.requires_grad_(False)
                continue
            critic = CentralCritic(critic_spaces, joint_dim, cfg.critic_hidden, cfg.cnn)
            init_module(critic, self.torch_gen)
            self.critics[a] = critic
            self.target_actors[a] = copy.deepcopy(actor).requires_grad_(False)
            self.target_critics[a] = copy.deepcopy(critic).requires_grad_(False)
            self.actor_opts[a] = torch.optim.Adam(actor.parameters(), lr=cfg.actor_lr, foreach=True)
            critic_params = list(critic.parameters())
            if cfg.twin_critics:
                twin = CentralCritic(critic_spaces, joint_dim, cfg.critic_hidden, cfg.cnn)
                init_module(twin, self.torch_gen)
                self.critics2[a] = twin
                self.target_critics2[a] = copy.deepcopy(twin).requires_grad_(False)
                critic_params += list(twin.parameters())
            self.critic_opts[a] = torch.optim.Adam(critic_params, lr=cfg.critic_lr, foreach=True)

        state_dim = None
        if isinstance(self.state_space, spaces.Box):
            state_dim = int(np.prod(self.state_space.shape))
        self.buffer = MultiAgentReplayBuffer(
            self.agents, self.obs_spaces, self.action_dims, cfg.buffer_size, state_dim,
            self.extra_specs(),
        )  # fmt: skip

    def _cache_parameters(self) -> None:
        """Cache every module's parameter list once the model is complete (subclasses
        included): walking the module tree every update is slow."""
        self._params: dict[str, list[torch.Tensor]] = {
            k: list(m.parameters()) for k, m in self.modules().items()
        }
        # What each critic optimiser steps: the critic, and its twin when there is one.
        self._critic_params = {
            a: self._params[f"critic/{a}"] + self._params.get(f"critic2/{a}", [])
            for a in self.learning
        }

    # ------------------------------------------------------------ hooks
    def extra_specs(self) -> ExtraSpecs:
        """Per-agent extras the buffer stores (none here; the robust learner adds reward terms)."""
        return {}

    def extras_from_infos(self, infos: Mapping[str, Any]) -> dict[str, dict[str, Any]] | None:
        """Pull the extras of :meth:`extra_specs` out of a step's infos."""
        return None

    # ------------------------------------------------------------ acting
    def _obs_batch(self, agent: str, obs: Any) -> ObsTensor:
        space = self.obs_spaces[agent]
        if isinstance(space, spaces.Dict):
            return obs_to_tensor(space, {k: np.asarray(v)[None] for k, v in obs.items()})
        return obs_to_tensor(space, np.asarray(obs)[None])

    def act_unit(self, obs: Mapping[str, Any], explore: bool = False) -> dict[str, np.ndarray]:
        """Actions in [-1, 1] for the agents present in ``obs``; noise only for learning agents.

        Each actor runs on its own observation, one call per agent: stacking the
        actors with ``torch.func.vmap`` was measured slower on a CPU (3.0 ms vs
        1.0 ms for two 84x84 camera actors).
        """
        out: dict[str, np.ndarray] = {}
        with torch.no_grad():
            for a in self.agents:
                if a in obs:
                    act = self.actors[a](to_device(self._obs_batch(a, obs[a]), self.device))[0]
                    out[a] = act.cpu().numpy().astype(np.float32)
        if explore and self.config.noise_std > 0:
            for a in self.learning:
                if a not in out:
                    continue
                noise = self.rng.normal(0.0, self.config.noise_std, size=out[a].shape)
                out[a] = np.clip(out[a] + noise, -1.0, 1.0).astype(np.float32)
        return out

    def act(self, obs: Mapping[str, Any], explore: bool = False) -> dict[str, np.ndarray]:
        """Env-scaled actions for one joint observation (deterministic unless ``explore``)."""
        unit = self.act_unit(obs, explore)
        return {a: self.scalers[a].to_env(u) for a, u in unit.items()}

    # ------------------------------------------------------------ update pieces
    def sample_batch(self, batch_size: int | None = None) -> MultiAgentBatch:
        """A replay minibatch drawn with the learner's RNG, on the learner's device."""
        batch = self.buffer.sample(batch_size or self.config.batch_size, self.rng)
        return to_device(batch, self.device)

    def critic_inputs(self, batch: MultiAgentBatch, nxt: bool) -> list[ObsTensor]:
        """The centralised input x (or x') of the critics."""
        if self.state_space is not None:
            state = batch.next_state if nxt else batch.state
            assert state is not None
            return [state]
        obs = batch.next_obs if nxt else batch.obs
        return [obs[a] for a in self.agents]

    def joint_action(self, actions: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """Concatenate per-agent actions in agent order."""
        return torch.cat([actions[a] for a in self.agents], dim=-1)

    def target_policy_actions(self, next_obs: Mapping[str, ObsTensor]) -> dict[str, torch.Tensor]:
        """a' = mu'_j(o'_j) for every agent (a frozen agent's actor is its own target).

        With ``target_noise`` (TD3's target smoothing) the learning agents' target
        actions get clipped Gaussian noise, so a critic cannot exploit a narrow peak.
        """
        cfg = self.config
        with torch.no_grad():
            out = {
                a: (self.target_actors.get(a) or self.actors[a])(next_obs[a]) for a in self.agents
            }
            if cfg.target_noise > 0:
                for a in self.learning:
                    noise = torch.randn(out[a].shape, generator=self.torch_gen).to(self.device)
                    noise = noise * cfg.target_noise
                    noise = noise.clamp(-cfg.target_noise_clip, cfg.target_noise_clip)
                    out[a] = (out[a] + noise).clamp(-1.0, 1.0)
            return out

    def reward_for(self, batch: MultiAgentBatch, agent: str) -> torch.Tensor:
        """The reward agent's critic regresses on (the stored scalar here)."""
        return batch.rewards[agent]

    def target_next_actions(
        self, batch: MultiAgentBatch, agent: str, next_actions: Mapping[str, torch.Tensor]
    ) -> Mapping[str, torch.Tensor]:
        """The joint next action ``agent``'s target evaluates ``Q'_i`` at: the target
        actors' ``a'`` here (M3DDPG moves the others' to their worst nearby)."""
        return next_actions

    def critic_target(
        self,
        batch: MultiAgentBatch,
        agent: str,
        reward: torch.Tensor,
        next_actions: Mapping[str, torch.Tensor] | None = None,
    ) -> torch.Tensor:
        """y = r + gamma * (1 - terminated) * Q'_i(x', a'), without gradient (with twin
        critics, the smaller of the two target critics' values)."""
        if next_actions is None:
            next_actions = self.target_policy_actions(batch.next_obs)
        next_actions = self.target_next_actions(batch, agent, next_actions)
        with torch.no_grad():
            x_next = self.critic_inputs(batch, nxt=True)
            joint = self.joint_action(next_actions)
            q_next = self.target_critics[agent](x_next, joint)
            if agent in self.target_critics2:
                q_next = torch.minimum(q_next, self.target_critics2[agent](x_next, joint))
            return reward + self.config.gamma * (1.0 - batch.terminated[agent]) * q_next

    def critic_loss(self, batch: MultiAgentBatch, agent: str, target: torch.Tensor) -> torch.Tensor:
        """Mean squared TD error of Q_i(x, a) against ``target`` (summed over twins)."""
        x = self.critic_inputs(batch, nxt=False)
        joint = self.joint_action(batch.actions)
        loss = F.mse_loss(self.critics[agent](x, joint), target)
        if agent in self.critics2:
            loss = loss + F.mse_loss(self.critics2[agent](x, joint), target)
        return loss

    def actor_loss(self, batch: MultiAgentBatch, agent: str) -> torch.Tensor:
        """-Q_i(x, a_1..mu_i(o_i)..a_N): the other agents' actions come from the batch."""
        actions = dict(batch.actions)
        actions[agent] = self.actors[agent](batch.obs[agent])
        q = self.critics[agent](self.critic_inputs(batch, nxt=False), self.joint_action(actions))
        return -q.mean()

    def _step(
        self, opt: torch.optim.Optimizer, loss: torch.Tensor, params: list[torch.Tensor]
    ) -> None:
        """Gradient step of ``opt`` on ``params`` only.

        ``autograd.grad`` rather than ``backward``: the actor's loss runs through
        the critic, whose weight gradients are not needed there.
        """
        grads = torch.autograd.grad(loss, params)
        for p, g in zip(params, grads, strict=True):
            p.grad = g
        if self.config.grad_clip > 0:
            nn.utils.clip_grad_norm_(params, self.config.grad_clip, foreach=True)
        opt.step()

    def update_agent(
        self,
        batch: MultiAgentBatch,
        agent: str,
        next_actions: Mapping[str, torch.Tensor] | None = None,
    ) -> dict[str, float]:
        """One critic step, then (every ``policy_delay`` updates) one actor step, for
        ``agent``; then :meth:`further_steps`."""
        target = self.critic_target(batch, agent, self.reward_for(batch, agent), next_actions)
        c_loss = self.critic_loss(batch, agent, target)
        self._step(self.critic_opts[agent], c_loss, self._critic_params[agent])
        metrics = {f"losses/critic/{agent}": c_loss.item()}
        if self._policy_turn():
            a_loss = self.actor_loss(batch, agent)
            self._step(self.actor_opts[agent], a_loss, self._params[f"actor/{agent}"])
            metrics[f"losses/actor/{agent}"] = a_loss.item()
        self.further_steps(batch, agent, metrics)
        return metrics

    def further_steps(self, batch: MultiAgentBatch, agent: str, metrics: dict[str, float]) -> None:
        """Optimiser steps of ``agent``'s other networks after its critic and actor, their
        losses added to ``metrics``: none here (the robust learner's term critic and nature)."""

    def _policy_turn(self) -> bool:
        """Whether this update also steps the actors and the targets (TD3's delay)."""
        return self.updates % self.config.policy_delay == 0

    def soft_update_targets(self) -> None:
        """Polyak-average every learning agent's target actor and critic(s)."""
        for a in self.learning:
            for part in ("actor", "critic", "critic2"):
                if f"{part}/{a}" not in self._params:
                    continue
                soft_update_params(
                    self._params[f"target_{part}/{a}"], self._params[f"{part}/{a}"], self.config.tau
                )

    def update(self) -> dict[str, float]:
        """One MADDPG update of every learning agent on one shared minibatch."""
        batch = self.sample_batch()
        next_actions = self.target_policy_actions(batch.next_obs)
        metrics: dict[str, float] = {}
        for a in self.learning:
            metrics.update(self.update_agent(batch, a, next_actions))
        if self._policy_turn():
            self.soft_update_targets()
        self.updates += 1
        return metrics

    # ------------------------------------------------------------ env loop
    def _reset(self, env: Any) -> None:
        # Every episode is seeded from the learner's RNG, so a run resumed from
        # a checkpoint taken at an episode boundary replays exactly.
        obs, _ = env.reset(seed=int(self.rng.integers(2**31 - 1)))
        self._obs = dict(obs)
        self._state = self._env_state(env)
        self._ep_return = dict.fromkeys(self.agents, 0.0)
        self._ep_len = 0

    def _env_state(self, env: Any) -> np.ndarray | None:
        return None if self.state_space is None else np.asarray(env.state(), np.float32)

    def setup(self, env: Any) -> None:
        """Start a fresh episode unless one is under way on this same env."""
        if self._obs is None or env is not self._env:
            self._reset(env)
        self._env = env

    def explore_unit(self, obs: Mapping[str, Any], uniform: bool) -> dict[str, np.ndarray]:
        """Actions in [-1, 1] of one exploring step: uniform random for the learning agents
        while ``uniform`` (before ``learning_starts``), else the actors plus noise."""
        if not uniform:
            return self.act_unit(obs, explore=True)
        unit = self.act_unit(obs, explore=False)
        for a in self.learning:
            unit[a] = self.rng.uniform(-1.0, 1.0, size=self.action_dims[a]).astype(np.float32)
        return unit

    def episode_record(self) -> dict[str, float]:
        """The finished episode's statistics: each agent's return, their mean, the length."""
        ep = {f"return/{a}": r for a, r in self._ep_return.items()}
        ep["return"] = float(np.mean(list(self._ep_return.values())))
        ep["length"] = float(self._ep_len)
        return ep

    def advance(self, env: Any) -> StepReport:
        """One joint env step, stored in replay, then update rounds as scheduled."""
        if self._obs is None:
            self._reset(env)
        assert self._obs is not None
        cfg = self.config
        unit = self.explore_unit(self._obs, uniform=self.global_step < cfg.learning_starts)
        actions = {a: self.scalers[a].to_env(unit[a]) for a in self.agents}
        next_obs, rewards, terms, truncs, infos = env.step(actions)
        next_state = self._env_state(env)
        self.buffer.add(
            self._obs, unit, rewards, next_obs, terms, truncs, self._state, next_state,
            self.extras_from_infos(infos),
        )  # fmt: skip
        self.global_step += 1
        self._ep_len += 1
        for a in self.agents:
            self._ep_return[a] += float(rewards[a])
        report = StepReport(steps=1)
        if any(bool(terms[a]) or bool(truncs[a]) for a in self.agents):
            report.episodes.append(self.episode_record())
            self._obs = None  # reset lazily at the next advance
        else:
            self._obs, self._state = dict(next_obs), next_state
        if self.global_step >= cfg.learning_starts and self.global_step % cfg.train_every == 0:
            for k in range(cfg.updates_per_round):
                stop_point(self)  # a stop signal waits one update at most
                report.metrics.update(self.update())
                progress_point(self, "update", k + 1, cfg.updates_per_round)
        return report

    # ------------------------------------------------------------ checkpoints
    def signature(self) -> dict[str, Any]:
        """Agents and spaces this learner was built for."""
        return {
            "agents": list(self.agents),
            "obs": {a: space_signature(s) for a, s in self.obs_spaces.items()},
            "act": {a: space_signature(s) for a, s in self.action_spaces.items()},
            "state": None if self.state_space is None else space_signature(self.state_space),
        }

    def modules(self) -> dict[str, nn.Module]:
        """Actors, target actors, critics (twins) and their targets, as ``part/agent``."""
        mods: dict[str, nn.Module] = {f"actor/{a}": m for a, m in self.actors.items()}
        mods.update({f"target_actor/{a}": m for a, m in self.target_actors.items()})
        mods.update({f"critic/{a}": m for a, m in self.critics.items()})
        mods.update({f"target_critic/{a}": m for a, m in self.target_critics.items()})
        mods.update({f"critic2/{a}": m for a, m in self.critics2.items()})
        mods.update({f"target_critic2/{a}": m for a, m in self.target_critics2.items()})
        return mods

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        """Each learning agent's actor and critic optimisers."""
        opts = {f"actor/{a}": o for a, o in self.actor_opts.items()}
        opts.update({f"critic/{a}": o for a, o in self.critic_opts.items()})
        return opts

    def _buffer_state(self, include_buffer: bool) -> dict[str, Any] | None:
        return self.buffer.state_dict() if include_buffer else None

    def _load_buffer_state(self, state: Mapping[str, Any]) -> None:
        self.buffer.load_state_dict(state)

    def policy(self, agent: str | None = None) -> nn.Module:
        """The agent's deterministic actor (its output is already in [-1, 1])."""
        return self.actors[self.agent_name(agent)]

    def load_actor(
        self, agent: str, path: str | os.PathLike[str], source_agent: str | None = None
    ) -> None:
        """Put the actor of ``source_agent`` (default: ``agent``) from a MADDPG checkpoint
        into ``agent`` (for example a frozen opponent). Observation and action shapes must match."""
        if agent not in self.actors:
            raise ConfigError(f"unknown agent {agent!r}; agents are {self.agents}")
        src = source_agent or agent
        data = load_checkpoint(path, self.kind)
        key = f"actor/{src}"
        if key not in data["state"]["modules"]:
            raise ConfigError(f"{path}: no actor for agent {src!r}")
        load_module_state(path, key, self.actors[agent], data["state"]["modules"][key])
        if agent in self.target_actors:
            hard_update(self.target_actors[agent], self.actors[agent])
