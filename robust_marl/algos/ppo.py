"""PPO (Schulman et al. 2017) for continuous or discrete actions on Gymnasium vector envs.

Gaussian policy with a state-independent log std for a ``Box`` action space, a
categorical one over the choices of a ``Discrete`` space (DeepRacer's discrete
action list); clipped surrogate
objective, GAE(lambda) advantages, (optionally clipped) value loss, entropy
bonus, gradient clipping, optional linear learning-rate annealing. Images go
through the CNN encoder, vectors through an MLP; with
``shared_encoder=True`` the policy and value heads share one encoder (cheaper
for cameras).

Asymmetric actor-critic (``critic_obs``): on a ``Dict`` observation the value
function may read privileged keys the policy never sees, as in the simulator
"centralised critic, decentralised actor on the car" recipe: with
``critic_obs="state"`` the critic encodes ``obs["state"]`` and the policy every
other key (the camera). The value function is only used while training, so a
policy trained this way acts from its own keys alone (:meth:`PPO.act` takes
either the full observation or just the actor's part). Off (``""``, the
default), both read the whole observation, exactly as before.

Vector envs must auto-reset in ``SAME_STEP`` mode (see
:func:`make_vector_env`): the final observation of an episode then comes in
``info["final_obs"]``, which the learner uses to bootstrap truncated episodes.
Actions are sampled in the policy's unbounded space, clipped to [-1, 1] and
rescaled to the env's ``Box``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Self

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces
from gymnasium.vector import AsyncVectorEnv, AutoresetMode, SyncVectorEnv, VectorEnv
from torch import nn

from robust_marl.algos import ppo_common
from robust_marl.algos.base import Learner
from robust_marl.algos.configs import PPOConfig as PPOConfig
from robust_marl.algos.maddpg import space_signature
from robust_marl.common.checkpoint import load_checkpoint
from robust_marl.common.device import to_device
from robust_marl.common.nets import (
    MLP,
    ActionScaler,
    ObsTensor,
    build_encoder,
    obs_to_tensor,
)
from robust_marl.common.training import (
    StepReport,
    collect_progress,
    progress_point,
    stop_point,
)
from robust_marl.errors import ConfigError


def make_vector_env(
    env_fns: Sequence[Callable[[], gym.Env]], asynchronous: bool = False
) -> VectorEnv:
    """A Sync (or Async) vector env in the ``SAME_STEP`` auto-reset mode PPO needs."""
    if asynchronous:
        return AsyncVectorEnv(list(env_fns), autoreset_mode=AutoresetMode.SAME_STEP)
    return SyncVectorEnv(list(env_fns), autoreset_mode=AutoresetMode.SAME_STEP)


def split_spaces(obs_space: spaces.Space, critic_obs: str) -> tuple[spaces.Space, spaces.Space]:
    """(the policy's space, the value function's space) for ``critic_obs``.

    Off: both are ``obs_space``. On: the critic reads ``obs_space[critic_obs]``, the
    policy the remaining keys (the bare space when one key remains)."""
    if not critic_obs:
        return obs_space, obs_space
    if not isinstance(obs_space, spaces.Dict) or critic_obs not in obs_space.spaces:
        keys = sorted(obs_space.spaces) if isinstance(obs_space, spaces.Dict) else []
        raise ConfigError(
            f"PPOConfig.critic_obs={critic_obs!r} needs a Dict observation with that key "
            f"(got keys {keys})"
        )
    rest = {k: s for k, s in obs_space.spaces.items() if k != critic_obs}
    if not rest:
        raise ConfigError(f"PPOConfig.critic_obs={critic_obs!r} leaves the policy no observation")
    actor = next(iter(rest.values())) if len(rest) == 1 else spaces.Dict(rest)
    return actor, obs_space.spaces[critic_obs]


def space_from_signature(sig: Any) -> spaces.Space:
    """A space with the shapes and dtypes of a :func:`space_signature` (bounds are not
    recorded: uint8 is 0..255, floats unbounded), to rebuild a learner for acting."""
    if "shape" not in sig:
        return spaces.Dict({k: space_from_signature(v) for k, v in sig.items()})
    dtype = np.dtype(sig["dtype"])
    shape = tuple(int(n) for n in sig["shape"])
    if dtype == np.uint8:
        return spaces.Box(0, 255, shape=shape, dtype=np.uint8)
    return spaces.Box(-np.inf, np.inf, shape=shape, dtype=dtype.type)


class ActorCritic(nn.Module):
    """Gaussian policy (mean head + free log std) or, with ``discrete``, a categorical
    one (the head gives ``action_dim`` logits); and a value head.

    With ``cfg.critic_obs`` the policy encodes only its own keys and the value
    function only the privileged key (see the module docstring)."""

    def __init__(
        self, obs_space: spaces.Space, action_dim: int, cfg: PPOConfig, discrete: bool = False
    ) -> None:
        super().__init__()
        self.discrete = discrete
        self.critic_key = cfg.critic_obs
        pi_space, v_space = split_spaces(obs_space, cfg.critic_obs)
        self.actor_keys: list[str] = []
        if cfg.critic_obs:
            assert isinstance(obs_space, spaces.Dict)
            self.actor_keys = sorted(k for k in obs_space.spaces if k != cfg.critic_obs)
            if cfg.shared_encoder:
                raise ConfigError("PPOConfig: shared_encoder cannot be combined with critic_obs")
        self.pi_encoder = build_encoder(pi_space, cfg.cnn)
        self.v_encoder = None if cfg.shared_encoder else build_encoder(v_space, cfg.cnn)
        self.pi_head = MLP(self.pi_encoder.out_dim, cfg.hidden, action_dim)
        v_width = self.pi_encoder.out_dim if self.v_encoder is None else self.v_encoder.out_dim
        self.v_head = MLP(v_width, cfg.hidden, 1)
        self.log_std = nn.Parameter(torch.full((action_dim,), float(cfg.init_log_std)))

    def actor_obs(self, obs: ObsTensor) -> ObsTensor:
        """The policy's part of an observation (all of it unless ``critic_obs``)."""
        if not self.critic_key or not isinstance(obs, dict):
            return obs  # already the policy's part (acting from the camera alone)
        if len(self.actor_keys) == 1:
            return obs[self.actor_keys[0]]
        return {k: obs[k] for k in self.actor_keys}

    def critic_obs(self, obs: ObsTensor) -> ObsTensor:
        if not self.critic_key:
            return obs
        assert isinstance(obs, dict)
        return obs[self.critic_key]

    def dist_and_value(
        self, obs: ObsTensor
    ) -> tuple[torch.distributions.Distribution, torch.Tensor]:
        feat = self.pi_encoder(self.actor_obs(obs))
        v_feat = feat if self.v_encoder is None else self.v_encoder(self.critic_obs(obs))
        return self._dist(self.pi_head(feat)), self.v_head(v_feat).squeeze(-1)

    def _dist(self, out: torch.Tensor) -> torch.distributions.Distribution:
        """The policy distribution of the head's output."""
        if self.discrete:
            return torch.distributions.Categorical(logits=out)
        return torch.distributions.Normal(out, self.log_std.exp().expand_as(out))

    def dist(self, obs: ObsTensor) -> torch.distributions.Distribution:
        """The policy alone (acting needs no value)."""
        return self._dist(self.pi_head(self.pi_encoder(self.actor_obs(obs))))

    def value(self, obs: ObsTensor) -> torch.Tensor:
        if self.v_encoder is None:
            return self.v_head(self.pi_encoder(obs)).squeeze(-1)
        return self.v_head(self.v_encoder(self.critic_obs(obs))).squeeze(-1)

    def mean_action(self, obs: ObsTensor) -> torch.Tensor:
        """The deterministic action: the Gaussian's mean, or the most likely choice."""
        out = self.pi_head(self.pi_encoder(self.actor_obs(obs)))
        return out.argmax(-1) if self.discrete else out

    def log_prob(
        self, dist: torch.distributions.Distribution, action: torch.Tensor
    ) -> torch.Tensor:
        """Log-likelihood of a batch of actions (summed over a Gaussian's dimensions)."""
        if self.discrete:
            return dist.log_prob(action.reshape(-1).long())
        return dist.log_prob(action).sum(-1)

    def entropy(self, dist: torch.distributions.Distribution) -> torch.Tensor:
        """Entropy per observation."""
        return dist.entropy() if self.discrete else dist.entropy().sum(-1)


class MeanPolicy(nn.Module):
    """An actor-critic's deterministic policy alone: :meth:`ActorCritic.mean_action`
    (the Gaussian's mean, unbounded; or the most likely choice's index)."""

    def __init__(self, net: ActorCritic) -> None:
        super().__init__()
        self.net = net

    def forward(self, obs: ObsTensor) -> torch.Tensor:
        return self.net.mean_action(obs)


def _index_obs(obs: ObsTensor, idx: torch.Tensor | slice) -> ObsTensor:
    if isinstance(obs, dict):
        return {k: v[idx] for k, v in obs.items()}
    return obs[idx]


def _stack_steps(items: list[ObsTensor]) -> ObsTensor:
    """(T items of (E, ...)) -> (T, E, ...)."""
    first = items[0]
    if isinstance(first, dict):
        return {k: torch.stack([it[k] for it in items if isinstance(it, dict)]) for k in first}
    return torch.stack([it for it in items if isinstance(it, torch.Tensor)])


def _flatten_steps(obs: ObsTensor) -> ObsTensor:
    """(T, E, ...) -> (T * E, ...), step-major as the minibatch indices expect."""
    if isinstance(obs, dict):
        return {k: v.reshape(-1, *v.shape[2:]) for k, v in obs.items()}
    return obs.reshape(-1, *obs.shape[2:])


class PPO(Learner):
    """PPO learner for one observation/action space and ``num_envs`` parallel envs.

    Args:
        obs_space: single-env observation space (vector Box, uint8 image Box or Dict).
        action_space: single-env 1-d continuous ``Box``.
        num_envs: width of the vector env it will collect from.
        config: hyper-parameters.
    """

    kind = "PPO"
    config_cls = PPOConfig

    def __init__(
        self,
        obs_space: spaces.Space,
        action_space: spaces.Space,
        num_envs: int,
        config: PPOConfig | None = None,
    ) -> None:
        self.config = cfg = config or PPOConfig()
        if num_envs < 1:
            raise ConfigError(f"num_envs must be >= 1, got {num_envs}")
        self.obs_space = obs_space
        self.action_space = action_space
        self.num_envs = num_envs
        self.discrete = isinstance(action_space, spaces.Discrete)
        # A Discrete space's choices need no scaling; the scaler's [-1, 1] box stands in.
        self.scaler = ActionScaler(
            spaces.Box(-1.0, 1.0, (1,), np.float32) if self.discrete else action_space
        )
        self.n_choices = int(action_space.n) if isinstance(action_space, spaces.Discrete) else 0
        self.actor_space, self.critic_space = split_spaces(obs_space, cfg.critic_obs)
        self.batch_size = cfg.num_steps * num_envs
        if self.batch_size < cfg.num_minibatches:
            raise ConfigError("num_steps * num_envs must be >= num_minibatches")
        self._build()
        self._obs: ObsTensor | None = None
        self._env: Any = None
        self._ep_return = np.zeros(num_envs)
        self._ep_len = np.zeros(num_envs, dtype=np.int64)

    def _setup_model(self) -> None:
        """Build the actor-critic and its optimiser (``__init__`` stores the settings;
        subclasses extend this after ``super()``, as in Stable-Baselines3)."""
        cfg = self.config
        width = self.n_choices if self.discrete else self.scaler.dim
        self.net = ActorCritic(self.obs_space, width, cfg, discrete=self.discrete)
        ppo_common.init_policy(self.net, self.torch_gen, [self.net.pi_head])
        self.opt = torch.optim.Adam(self.net.parameters(), lr=cfg.lr, eps=1e-5, foreach=True)

    def modules(self) -> dict[str, nn.Module]:
        """The one actor-critic network."""
        return {"net": self.net}

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        """Its optimiser, under the network's name."""
        return {"net": self.opt}

    def policy(self, agent: str | None = None) -> nn.Module:
        """The deterministic policy (:class:`MeanPolicy`). PPO has one policy, which drives
        whichever agent it is given, so ``agent`` only names the car it will drive."""
        return MeanPolicy(self.net)

    def policy_obs_space(self, agent: str | None = None) -> spaces.Space:
        """The policy's observation space (its own keys alone with ``critic_obs``)."""
        return self.actor_space

    def action_scaler(self, agent: str | None = None) -> ActionScaler:
        """The action scaler (a Discrete action space's stand-in [-1, 1] box)."""
        return self.scaler

    @classmethod
    def from_env(cls, env: VectorEnv, config: PPOConfig | None = None) -> Self:
        """Build for a Gymnasium vector env (use :func:`make_vector_env`)."""
        mode = env.metadata.get("autoreset_mode")
        if mode != AutoresetMode.SAME_STEP:
            raise ConfigError(
                f"PPO needs a vector env with autoreset_mode=SAME_STEP, got {mode}: "
                "use robust_marl.algos.ppo.make_vector_env"
            )
        return cls(env.single_observation_space, env.single_action_space, env.num_envs, config)

    # ------------------------------------------------------------ acting
    def _tensor(self, obs: Any) -> ObsTensor:
        return obs_to_tensor(self.obs_space, obs)

    def _acting_tensor(self, obs: Any) -> ObsTensor:
        """A batch to act on: the full observation, or (``critic_obs``) the policy's part."""
        key = self.config.critic_obs
        if key and not (isinstance(obs, Mapping) and key in obs):
            return obs_to_tensor(self.actor_space, obs)
        return self._tensor(obs)

    def act(self, obs: Any, explore: bool = False) -> np.ndarray:
        """Env-scaled action for one (unbatched) observation."""
        batch: Any
        if isinstance(obs, Mapping):
            batch = {k: np.asarray(v)[None] for k, v in obs.items()}
        else:
            batch = np.asarray(obs)[None]
        return self.act_batch(batch, explore)[0]

    def act_batch(self, obs: Any, explore: bool = False) -> np.ndarray:
        """Env-scaled actions for a batch of observations (mean action unless ``explore``)."""
        with torch.no_grad():
            t = to_device(self._acting_tensor(obs), self.device)
            if explore:
                dist = self.net.dist(t)
                raw = self._sample(dist)
            else:
                raw = self.net.mean_action(t)
        return self._to_env(raw)

    def _sample(
        self, dist: torch.distributions.Distribution, eps: torch.Tensor | None = None
    ) -> torch.Tensor:
        """A draw from the policy, from standard-normal noise ``eps`` (the learner's own
        generator's when None, so that a run is reproducible and a Ray worker can be
        handed the noise). A categorical draw turns the noise into a uniform (its normal
        CDF) and takes the choice whose cumulative probability first exceeds it."""
        if isinstance(dist, torch.distributions.Categorical):
            probs = dist.probs
            z = (
                self._noise(torch.Size((*probs.shape[:-1], 1)))
                if eps is None
                else eps.reshape(-1, 1)
            )
            u = 0.5 * (1.0 + torch.erf(z / math.sqrt(2.0)))
            index = torch.searchsorted(torch.cumsum(probs, -1), u.reshape(-1, 1))
            return index.reshape(-1).clamp_(max=probs.shape[-1] - 1)
        noise = self._noise(dist.mean.shape) if eps is None else eps
        return dist.mean + dist.stddev * noise

    def _to_env(self, raw: torch.Tensor) -> np.ndarray:
        """Policy actions as the env takes them: choice indices, or the rescaled Box."""
        if self.discrete:
            return raw.cpu().numpy().astype(np.int64)
        return self.scaler.to_env(raw.cpu().numpy())

    def _noise(self, shape: torch.Size) -> torch.Tensor:
        """Standard-normal noise from the learner's CPU generator, on the learner's device
        (the same draws on every device)."""
        return torch.randn(shape, generator=self.torch_gen).to(self.device)

    # ------------------------------------------------------------ env loop
    def setup(self, env: VectorEnv) -> None:
        """Reset all sub-envs (seeded from the learner's RNG) unless already collecting from ``env``."""
        if self._obs is not None and env is self._env:
            return
        self._env = env
        self.reset_envs(env, int(self.rng.integers(2**31 - 1)))

    def reset_envs(self, env: VectorEnv, seed: int) -> None:
        """Reset every sub-env (sub-env ``i`` gets ``seed + i``) and start new episodes."""
        obs, _ = env.reset(seed=seed)
        self._obs = self._tensor(obs)
        self._ep_return[:] = 0.0
        self._ep_len[:] = 0

    def _lr_now(self) -> float:
        cfg = self.config
        if cfg.anneal_lr_steps <= 0:
            return cfg.lr
        return cfg.lr * max(0.0, 1.0 - self.global_step / cfg.anneal_lr_steps)

    def collect(self, env: VectorEnv) -> tuple[dict[str, Any], list[dict[str, float]]]:
        """One rollout of ``num_steps`` vector steps with GAE advantages and returns."""
        if self._obs is None:
            self.setup(env)
        steps, episodes = self.rollout(env)
        return self.finish_rollout(steps), episodes

    def rollout(
        self, env: VectorEnv, noise: torch.Tensor | None = None
    ) -> tuple[dict[str, Any], list[dict[str, float]]]:
        """Step ``env`` ``num_steps`` times with the current policy: per-step tensors
        (``obs`` (T, E, ...), ``actions``, ``logp``, ``values``, ``rewards`` (truncations
        bootstrapped), ``dones``, and ``next_value`` (E,)) and the finished episodes.

        ``noise`` (T, E, action dim), if given, replaces the exploration noise the
        learner's generator would draw: a Ray rollout worker gets its slice of the
        noise the learner drew, so its envs see the actions they would have seen in
        one process (:mod:`robust_marl.algos.ray_learners`)."""
        cfg = self.config
        T, E = cfg.num_steps, self.num_envs
        obs_list: list[ObsTensor] = []
        actions = torch.zeros(T, E, self.scaler.dim)
        logps = torch.zeros(T, E)
        values = torch.zeros(T, E)
        rewards = torch.zeros(T, E)
        dones = torch.zeros(T, E)
        episodes: list[dict[str, float]] = []
        for t in range(T):
            assert self._obs is not None
            obs_list.append(self._obs)
            with torch.no_grad():
                dist, value = self.net.dist_and_value(to_device(self._obs, self.device))
                eps = None if noise is None else noise[t].to(self.device)
                raw = self._sample(dist, eps)
                logps[t] = self.net.log_prob(dist, raw).cpu()
            actions[t] = raw.reshape(E, -1).float().cpu()
            values[t] = value.cpu()
            next_obs, rew, term, trunc, info = env.step(self._to_env(raw))
            rew = np.asarray(rew, dtype=np.float64)
            term, trunc = np.asarray(term, bool), np.asarray(trunc, bool)
            self._ep_return += rew
            self._ep_len += 1
            boot = rew.copy()
            final_mask = trunc & ~term
            if final_mask.any():
                # Truncated, not terminated: bootstrap from V(final obs).
                if "final_obs" not in info:
                    raise ConfigError(
                        "vector env gave no info['final_obs']: use SAME_STEP autoreset"
                    )
                idx = np.flatnonzero(final_mask)
                final = [info["final_obs"][i] for i in idx]
                fobs: Any
                if isinstance(self.obs_space, spaces.Dict):
                    fobs = {k: np.stack([f[k] for f in final]) for k in self.obs_space.spaces}
                else:
                    fobs = np.stack(final)
                with torch.no_grad():
                    f_value = self.net.value(to_device(self._tensor(fobs), self.device))
                    v_final = f_value.cpu().numpy()
                boot[idx] += cfg.gamma * v_final
            rewards[t] = torch.as_tensor(boot, dtype=torch.float32)
            done = term | trunc
            dones[t] = torch.as_tensor(done, dtype=torch.float32)
            for i in np.flatnonzero(done):
                episodes.append(
                    {"return": float(self._ep_return[i]), "length": float(self._ep_len[i])}
                )
                self._ep_return[i] = 0.0
                self._ep_len[i] = 0
            self._obs = self._tensor(next_obs)
            collect_progress(self, t, T, E)
        with torch.no_grad():
            assert self._obs is not None
            next_value = self.net.value(to_device(self._obs, self.device)).cpu()
        steps = {
            "obs": _stack_steps(obs_list),
            "actions": actions,
            "logp": logps,
            "values": values,
            "rewards": rewards,
            "dones": dones,
            "next_value": next_value,
        }
        return steps, episodes

    def finish_rollout(self, steps: Mapping[str, Any]) -> dict[str, Any]:
        """GAE advantages and returns of a rollout (:meth:`rollout`), flattened to (T * E)."""
        cfg = self.config
        T, E = cfg.num_steps, self.num_envs
        values, rewards, dones = steps["values"], steps["rewards"], steps["dones"]
        next_value = steps["next_value"]
        adv = torch.zeros(T, E)
        last = torch.zeros(E)
        for t in reversed(range(T)):
            nv = next_value if t == T - 1 else values[t + 1]
            nonterminal = 1.0 - dones[t]
            delta = rewards[t] + cfg.gamma * nv * nonterminal - values[t]
            last = delta + cfg.gamma * cfg.gae_lambda * nonterminal * last
            adv[t] = last
        self.global_step += T * E
        data = {
            "obs": _flatten_steps(steps["obs"]),
            "actions": steps["actions"].reshape(T * E, -1),
            "logp": steps["logp"].reshape(-1),
            "values": values.reshape(-1),
            "adv": adv.reshape(-1),
            "returns": (adv + values).reshape(-1),
        }
        return data

    def update(self, data: Mapping[str, Any]) -> dict[str, float]:
        """Clipped-PPO epochs over one rollout (moved to the learner's device once)."""
        cfg = self.config
        data = to_device(data, self.device)
        for g in self.opt.param_groups:
            g["lr"] = self._lr_now()
        n = self.batch_size
        mb = n // cfg.num_minibatches
        stats: dict[str, list[float]] = {k: [] for k in (*ppo_common.MINIBATCH_STATS, "clipfrac")}
        for epoch in range(cfg.update_epochs):
            perm = torch.as_tensor(self.rng.permutation(n)).to(self.device)
            for start in range(0, mb * cfg.num_minibatches, mb):
                stop_point(self)  # a stop signal waits one minibatch at most
                idx = perm[start : start + mb]
                dist, value = self.net.dist_and_value(_index_obs(data["obs"], idx))
                logp = self.net.log_prob(dist, data["actions"][idx])
                log_ratio = logp - data["logp"][idx]
                ratio = log_ratio.exp()
                adv = ppo_common.normalized_advantages(data["adv"][idx], cfg.norm_adv)
                pg = ppo_common.clipped_surrogate(adv, ratio, cfg.clip_coef)
                v_loss = ppo_common.value_loss(
                    value, data["values"][idx], data["returns"][idx], cfg.clip_coef,
                    cfg.clip_vloss, self._value_error,
                )  # fmt: skip
                entropy = self.net.entropy(dist).mean()
                loss = pg - cfg.ent_coef * entropy + cfg.vf_coef * v_loss
                self.opt.zero_grad(set_to_none=True)
                loss.backward()
                if cfg.max_grad_norm > 0:
                    nn.utils.clip_grad_norm_(self.net.parameters(), cfg.max_grad_norm, foreach=True)
                self.opt.step()
                ppo_common.record_minibatch(stats, pg, v_loss, entropy, ratio, log_ratio)
                with torch.no_grad():
                    stats["clipfrac"].append(
                        ((ratio - 1).abs() > cfg.clip_coef).float().mean().item()
                    )
            progress_point(self, "update", epoch + 1, cfg.update_epochs)
        self.updates += 1
        out = {f"losses/{k}": float(np.mean(v)) for k, v in stats.items()}
        out["charts/learning_rate"] = self.opt.param_groups[0]["lr"]
        if not self.discrete:
            out["charts/action_std"] = self.net.log_std.detach().exp().mean().item()
        return out

    def _value_error(self, value: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """Per-sample value loss: half the squared error, or the Huber loss (delta 1)."""
        if self.config.value_loss == "huber":
            return nn.functional.smooth_l1_loss(value, target, reduction="none", beta=1.0)
        return ppo_common.half_squared_error(value, target)

    def advance(self, env: VectorEnv) -> StepReport:
        """One rollout and one PPO update."""
        data, episodes = self.collect(env)
        metrics = self.update(data)
        return StepReport(steps=self.batch_size, episodes=episodes, metrics=metrics)

    # ------------------------------------------------------------ checkpoints
    def signature(self) -> dict[str, Any]:
        """Spaces and env count this learner was built for."""
        return {
            "obs": space_signature(self.obs_space),
            "act": space_signature(self.action_space),
            "num_envs": self.num_envs,
        }

    @classmethod
    def from_checkpoint_spaces(
        cls, path: str | os.PathLike[str], obs_space: spaces.Space, action_space: spaces.Space
    ) -> PPO:
        """Rebuild for acting from spaces (no vector env), with the checkpoint's own
        config and env count; with ``critic_obs`` the training observation space comes
        from the checkpoint itself (the acting env need not give the privileged keys)."""
        data = load_checkpoint(path, cls.kind)
        cfg = cls.config_from_checkpoint(data)
        if cfg.critic_obs:
            obs_space = space_from_signature(data["signature"]["obs"])
        learner = cls(obs_space, action_space, int(data["signature"]["num_envs"]), cfg)
        learner.load(path)
        return learner
