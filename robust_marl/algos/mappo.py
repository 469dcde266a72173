"""MAPPO (Yu et al. 2022): PPO with decentralised actors and a centralised value function.

Each agent acts from its *own* observation (a camera frame on a car) with a
Gaussian policy; one value network reads the env's ``state()`` (the simulator's
god camera) and outputs one value per agent, so the advantage of every agent is
estimated from everything, while the policy that goes on the car needs only its
camera: "centralised critic in the simulator, decentralised actor on the car".

With ``share_actor=True`` (the MAPPO paper's parameter sharing, default) all
agents use one actor; their observations then go through it in one batched
forward pass per step (see :meth:`MAPPO.act_unit`). Sharing needs identical
observation and action spaces; ``share_actor=False`` gives each agent its own.

It runs on any PettingZoo ``ParallelEnv`` with ``state()`` and ``state_space``
(a 1-d ``Box``), where agents may leave the episode at different steps (a car
that crashes or finishes): a departed agent's steps are masked out of the loss
until the env is reset, which happens when every agent is done.

Truncation (the step budget) bootstraps from the agent's last value estimate:
after the step the env has parked the cars, so ``state()`` no longer describes
the pose they were truncated in.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from torch import nn

from robust_marl.algos import ppo_common
from robust_marl.algos.configs import MAPPOConfig as MAPPOConfig
from robust_marl.algos.maddpg import space_signature
from robust_marl.algos.multi_agent import MultiAgentLearner
from robust_marl.common.device import to_device
from robust_marl.common.nets import (
    MLP,
    ObsTensor,
    build_encoder,
    init_module,
    obs_to_tensor,
)
from robust_marl.common.training import (
    StepReport,
    collect_progress,
    progress_point,
    stop_point,
)
from robust_marl.errors import ConfigError


class GaussianActor(nn.Module):
    """Encoder -> MLP -> mean action (unbounded), with a free log std per action."""

    def __init__(self, obs_space: spaces.Space, action_dim: int, cfg: MAPPOConfig) -> None:
        super().__init__()
        self.encoder = build_encoder(obs_space, cfg.cnn)
        self.head = MLP(self.encoder.out_dim, cfg.actor_hidden, action_dim)
        self.log_std = nn.Parameter(torch.full((action_dim,), float(cfg.init_log_std)))

    def forward(self, obs: ObsTensor) -> torch.Tensor:
        """The mean action, unbounded (actions are clipped to [-1, 1], then scaled to the env)."""
        return self.head(self.encoder(obs))

    def dist(self, obs: ObsTensor) -> torch.distributions.Normal:
        """The policy: a diagonal Normal around the mean, with the learned state-free std."""
        mean = self(obs)
        return torch.distributions.Normal(mean, self.log_std.exp().expand_as(mean))


def _cat_obs(items: Sequence[ObsTensor]) -> ObsTensor:
    first = items[0]
    if isinstance(first, dict):
        return {k: torch.cat([it[k] for it in items if isinstance(it, dict)]) for k in first}
    return torch.cat([it for it in items if isinstance(it, torch.Tensor)])


def _index(obs: ObsTensor, idx: torch.Tensor) -> ObsTensor:
    if isinstance(obs, dict):
        return {k: v[idx] for k, v in obs.items()}
    return obs[idx]


class MAPPO(MultiAgentLearner):
    """Decentralised Gaussian actors, one centralised value net on ``state()``; built as
    every :class:`~robust_marl.algos.multi_agent.MultiAgentLearner` is, with the env's
    ``state()`` space (a 1-d ``Box``) as ``state_space``."""

    kind = "MAPPO"
    config_cls = MAPPOConfig
    config: MAPPOConfig
    state_space: spaces.Box

    def _checked_config(self, config: MAPPOConfig | None, agents: Sequence[str]) -> MAPPOConfig:
        config = MAPPOConfig() if config is None else config
        if not isinstance(config, MAPPOConfig):
            raise ConfigError(f"MAPPO needs a MAPPOConfig, got {type(config).__name__}")
        return config

    def _checked_state_space(self, state_space: spaces.Space | None) -> spaces.Box:
        """The value net's input, checked; with ``share_actor`` every agent's spaces are
        checked to be the same too (one actor serves them all)."""
        if not (isinstance(state_space, spaces.Box) and len(state_space.shape) == 1):
            raise ConfigError("MAPPO needs a 1-d Box state_space (env.state())")
        if self.config.share_actor:
            sigs = {
                repr((space_signature(self.obs_spaces[a]), space_signature(self.action_spaces[a])))
                for a in self.agents
            }
            if len(sigs) > 1:
                raise ConfigError(
                    "share_actor=True needs every agent to have the same observation and "
                    "action spaces; set share_actor=false"
                )
        return state_space

    @classmethod
    def _env_state_space(cls, env: Any, config: MAPPOConfig) -> spaces.Space | None:
        state_space = getattr(env, "state_space", None)
        if state_space is None:
            raise ConfigError("MAPPO needs env.state_space and env.state() (a centralised value)")
        return state_space

    def _setup_model(self) -> None:
        """Actors (one shared, or one per agent), the value net and their optimisers."""
        cfg = self.config
        first = self.agents[0]
        if cfg.share_actor:
            shared = GaussianActor(self.obs_spaces[first], self.scalers[first].dim, cfg)
            self.actor_nets = nn.ModuleDict({"shared": shared})
        else:
            self.actor_nets = nn.ModuleDict(
                {
                    a: GaussianActor(self.obs_spaces[a], self.scalers[a].dim, cfg)
                    for a in self.agents
                }
            )
        heads = [net.head for net in self._actor_list()]
        ppo_common.init_policy(self.actor_nets, self.torch_gen, heads)
        width = int(np.prod(self.state_space.shape))
        self.critic = MLP(width, cfg.critic_hidden, len(self.agents))
        init_module(self.critic, self.torch_gen, orthogonal=True)
        self.actor_opt = torch.optim.Adam(
            self.actor_nets.parameters(), lr=cfg.actor_lr, eps=1e-5, foreach=True
        )
        self.critic_opt = torch.optim.Adam(
            self.critic.parameters(), lr=cfg.critic_lr, eps=1e-5, foreach=True
        )

    def _actor_list(self) -> list[GaussianActor]:
        return [net for net in self.actor_nets.values() if isinstance(net, GaussianActor)]

    def actor_for(self, agent: str) -> GaussianActor:
        """The agent's actor: the shared one with ``share_actor``, else its own."""
        net = self.actor_nets["shared"] if self.config.share_actor else self.actor_nets[agent]
        assert isinstance(net, GaussianActor)
        return net

    def policy(self, agent: str | None = None) -> nn.Module:
        """The agent's actor (:meth:`actor_for`): its forward is the mean action."""
        return self.actor_for(self.agent_name(agent))

    # ------------------------------------------------------------ acting
    def _obs_batch(self, agent: str, items: Sequence[Any]) -> ObsTensor:
        space = self.obs_spaces[agent]
        if isinstance(space, spaces.Dict):
            return obs_to_tensor(space, {k: np.stack([o[k] for o in items]) for k in space.spaces})
        return obs_to_tensor(space, np.stack([np.asarray(o) for o in items]))

    def _groups(self, present: Sequence[str]) -> list[list[str]]:
        """Agents that go through one forward pass together (all of them when shared)."""
        return [list(present)] if self.config.share_actor else [[a] for a in present]

    def act_unit(
        self, obs: Mapping[str, Any], explore: bool = False
    ) -> tuple[dict[str, np.ndarray], dict[str, float]]:
        """Unbounded actions (mean, or sampled when ``explore``) and their log-probabilities.

        With a shared actor, all present agents' observations are stacked and go
        through the network in one batched forward pass.
        """
        present = [a for a in self.agents if a in obs]
        raw: dict[str, np.ndarray] = {}
        logp: dict[str, float] = {}
        with torch.no_grad():
            for group in self._groups(present):
                net = self.actor_for(group[0])
                batch = to_device(self._obs_batch(group[0], [obs[a] for a in group]), self.device)
                dist = net.dist(batch)
                if explore:
                    noise = torch.randn(dist.mean.shape, generator=self.torch_gen)
                    noise = noise.to(self.device)
                    sample = dist.mean + dist.stddev * noise
                else:
                    sample = dist.mean
                lp = dist.log_prob(sample).sum(-1).cpu()
                sample = sample.cpu()
                for k, a in enumerate(group):
                    raw[a] = sample[k].numpy().astype(np.float32)
                    logp[a] = float(lp[k])
        return raw, logp

    def act(self, obs: Mapping[str, Any], explore: bool = False) -> dict[str, np.ndarray]:
        """Env-scaled actions for one joint observation (mean actions unless ``explore``)."""
        raw, _ = self.act_unit(obs, explore)
        return {a: self.scalers[a].to_env(np.clip(u, -1.0, 1.0)) for a, u in raw.items()}

    def values(self, state: np.ndarray) -> np.ndarray:
        """V_i(state) for every agent, in agent order."""
        with torch.no_grad():
            x = torch.as_tensor(state, dtype=torch.float32)[None].to(self.device)
            return self.critic(x)[0].cpu().numpy()

    # ------------------------------------------------------------ env loop
    def _reset(self, env: Any) -> None:
        obs, _ = env.reset(seed=int(self.rng.integers(2**31 - 1)))
        self._obs = dict(obs)
        self._ep_return = dict.fromkeys(self.agents, 0.0)
        self._ep_len = 0

    def setup(self, env: Any) -> None:
        """Start a fresh episode unless one is under way on this same env."""
        if self._obs is None or env is not self._env:
            self._reset(env)
        self._env = env

    def collect(self, env: Any) -> tuple[dict[str, Any], list[dict[str, float]]]:
        """One rollout of ``num_steps`` joint steps, with per-agent GAE advantages."""
        cfg = self.config
        T, N = cfg.num_steps, len(self.agents)
        obs_store: dict[str, list[Any]] = {a: [] for a in self.agents}
        actions = {a: np.zeros((T, self.scalers[a].dim), np.float32) for a in self.agents}
        logps = np.zeros((T, N), np.float32)
        values = np.zeros((T, N), np.float32)
        rewards = np.zeros((T, N), np.float32)
        dones = np.ones((T, N), np.float32)
        alive = np.zeros((T, N), np.float32)
        states = np.zeros((T, *self.state_space.shape), np.float32)
        episodes: list[dict[str, float]] = []
        for t in range(T):
            if self._obs is None:
                self._reset(env)
            assert self._obs is not None
            present = [a for a in self.agents if a in self._obs and a in env.agents]
            state = np.asarray(env.state(), np.float32)
            states[t] = state
            v = self.values(state)
            raw, lp = self.act_unit({a: self._obs[a] for a in present}, explore=True)
            step_actions = {a: self.scalers[a].to_env(np.clip(raw[a], -1, 1)) for a in present}
            next_obs, rew, terms, truncs, _ = env.step(step_actions)
            for i, a in enumerate(self.agents):
                if a in present:
                    obs_store[a].append(self._obs[a])
                    actions[a][t] = raw[a]
                    logps[t, i] = lp[a]
                    values[t, i] = v[i]
                    alive[t, i] = 1.0
                    r = float(rew.get(a, 0.0))
                    self._ep_return[a] += r
                    term, trunc = bool(terms.get(a, False)), bool(truncs.get(a, False))
                    if trunc and not term:  # the parked car's state says nothing: see docstring
                        r += cfg.gamma * float(v[i])
                    rewards[t, i] = r
                    dones[t, i] = 1.0 if (term or trunc) else 0.0
                else:
                    obs_store[a].append(None)
            self._ep_len += 1
            self.global_step += 1
            self._obs = {a: next_obs[a] for a in env.agents if a in next_obs}
            collect_progress(self, t, T)
            if not env.agents:
                ep = {f"return/{a}": r for a, r in self._ep_return.items()}
                ep["return"] = float(np.mean(list(self._ep_return.values())))
                ep["length"] = float(self._ep_len)
                episodes.append(ep)
                self._obs = None
        # Bootstrap the unfinished episodes from the value of the state after the rollout.
        last_v = np.zeros(N, np.float32)
        if self._obs is not None:
            last_v = self.values(np.asarray(env.state(), np.float32))
        adv = np.zeros((T, N), np.float32)
        running = np.zeros(N, np.float32)
        for t in reversed(range(T)):
            nxt = last_v if t == T - 1 else values[t + 1]
            nonterminal = 1.0 - dones[t]
            delta = rewards[t] + cfg.gamma * nxt * nonterminal - values[t]
            running = (delta + cfg.gamma * cfg.gae_lambda * nonterminal * running) * alive[t]
            adv[t] = running
        data = {
            "obs": obs_store,
            "actions": actions,
            "logp": logps,
            "values": values,
            "adv": adv,
            "returns": adv + values,
            "alive": alive,
            "states": states,
        }
        return data, episodes

    def _samples(self, data: Mapping[str, Any]) -> dict[str, Any]:
        """The rollout as flat tensors over alive (step, agent) pairs, grouped per actor."""
        alive = data["alive"]
        t_idx, a_idx = np.nonzero(alive)
        out: dict[str, Any] = {
            "t": torch.as_tensor(t_idx),
            "agent": torch.as_tensor(a_idx),
            "logp": torch.as_tensor(data["logp"][t_idx, a_idx]),
            "values": torch.as_tensor(data["values"][t_idx, a_idx]),
            "adv": torch.as_tensor(data["adv"][t_idx, a_idx]),
            "returns": torch.as_tensor(data["returns"][t_idx, a_idx]),
            "states": torch.as_tensor(data["states"]),
        }
        # Per agent, the observations and actions of its alive steps, in (t) order.
        obs: dict[str, ObsTensor] = {}
        acts: dict[str, torch.Tensor] = {}
        pos = np.zeros(len(t_idx), np.int64)  # index of each sample in its agent's arrays
        for i, a in enumerate(self.agents):
            mine = np.flatnonzero(a_idx == i)
            pos[mine] = np.arange(len(mine))
            ts = t_idx[mine]
            if len(ts):
                obs[a] = self._obs_batch(a, [data["obs"][a][t] for t in ts])
                acts[a] = torch.as_tensor(data["actions"][a][ts])
        out["obs"], out["acts"], out["pos"] = obs, acts, torch.as_tensor(pos)
        return to_device(out, self.device)

    def update(self, data: Mapping[str, Any]) -> dict[str, float]:
        """Clipped-PPO epochs over one rollout: actors on their own observations, the
        value net on the state."""
        cfg = self.config
        s = self._samples(data)
        n = int(s["t"].shape[0])
        stats: dict[str, list[float]] = {k: [] for k in ppo_common.MINIBATCH_STATS}
        if n < cfg.num_minibatches:
            return {}
        mb = n // cfg.num_minibatches
        for epoch in range(cfg.update_epochs):
            perm = torch.as_tensor(self.rng.permutation(n)).to(self.device)
            for start in range(0, mb * cfg.num_minibatches, mb):
                stop_point(self)  # a stop signal waits one minibatch at most
                idx = perm[start : start + mb]
                adv = ppo_common.normalized_advantages(s["adv"][idx], cfg.norm_adv)
                logp = torch.zeros(len(idx), device=self.device)
                entropy = torch.zeros(len(idx), device=self.device)
                agent_of = s["agent"][idx]
                for group in self._groups(self.agents):
                    net = self.actor_for(group[0])
                    sel, obs_parts, act_parts = [], [], []
                    for a in group:
                        i = self.agents.index(a)
                        mine = torch.nonzero(agent_of == i).squeeze(-1)
                        if len(mine) == 0:
                            continue
                        p = s["pos"][idx[mine]]
                        sel.append(mine)
                        obs_parts.append(_index(s["obs"][a], p))
                        act_parts.append(s["acts"][a][p])
                    if not sel:
                        continue
                    dist = net.dist(_cat_obs(obs_parts))
                    rows = torch.cat(sel)
                    logp[rows] = dist.log_prob(torch.cat(act_parts)).sum(-1)
                    entropy[rows] = dist.entropy().sum(-1)
                log_ratio = logp - s["logp"][idx]
                ratio = log_ratio.exp()
                pg = ppo_common.clipped_surrogate(adv, ratio, cfg.clip_coef)
                v_all = self.critic(s["states"][s["t"][idx]])
                value = v_all.gather(1, agent_of[:, None]).squeeze(1)
                v_loss = ppo_common.value_loss(
                    value, s["values"][idx], s["returns"][idx], cfg.clip_coef, cfg.clip_vloss
                )
                ent = entropy.mean()
                loss = pg - cfg.ent_coef * ent + cfg.vf_coef * v_loss
                self.actor_opt.zero_grad(set_to_none=True)
                self.critic_opt.zero_grad(set_to_none=True)
                loss.backward()
                if cfg.max_grad_norm > 0:
                    nn.utils.clip_grad_norm_(self.actor_nets.parameters(), cfg.max_grad_norm)
                    nn.utils.clip_grad_norm_(self.critic.parameters(), cfg.max_grad_norm)
                self.actor_opt.step()
                self.critic_opt.step()
                ppo_common.record_minibatch(stats, pg, v_loss, ent, ratio, log_ratio)
            progress_point(self, "update", epoch + 1, cfg.update_epochs)
        self.updates += 1
        out = {f"losses/{k}": float(np.mean(v)) for k, v in stats.items()}
        stds = [net.log_std.detach().exp().mean().item() for net in self._actor_list()]
        out["charts/action_std"] = float(np.mean(stds))
        return out

    def advance(self, env: Any) -> StepReport:
        """One rollout and one MAPPO update."""
        data, episodes = self.collect(env)
        metrics = self.update(data)
        return StepReport(steps=self.config.num_steps, episodes=episodes, metrics=metrics)

    # ------------------------------------------------------------ checkpoints
    def signature(self) -> dict[str, Any]:
        """Agents and spaces this learner was built for."""
        return {
            "agents": list(self.agents),
            "obs": {a: space_signature(s) for a, s in self.obs_spaces.items()},
            "act": {a: space_signature(s) for a, s in self.action_spaces.items()},
            "state": space_signature(self.state_space),
        }

    def modules(self) -> dict[str, nn.Module]:
        """``actor/shared`` (or ``actor/<agent>`` each) and ``critic``."""
        mods: dict[str, nn.Module] = {f"actor/{k}": m for k, m in self.actor_nets.items()}
        mods["critic"] = self.critic
        return mods

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        """One optimiser for the actors, one for the value net."""
        return {"actor": self.actor_opt, "critic": self.critic_opt}
