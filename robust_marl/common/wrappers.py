"""Adapters between env APIs, and a reward-noise wrapper.

:class:`SingleAgentParallelEnv` presents a Gymnasium env as a one-agent
PettingZoo ``ParallelEnv``, so MADDPG with one agent (DDPG with a critic on
the agent's observation) trains on single-car envs without a second code path.

:class:`RewardNoise` replaces every reward of a ``ParallelEnv`` by a sample of
a truncated Gaussian around it, the reward uncertainty of the robust MARL
paper (Zhang et al., NeurIPS 2020): ``R~ ~ N_trunc(R, lambda)``.
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv
from scipy.special import ndtr, ndtri

from robust_marl.errors import ConfigError


class SingleAgentParallelEnv(ParallelEnv):
    """One-agent ``ParallelEnv`` view of a Gymnasium env.

    ``state()`` returns the flattened observation when it is a vector ``Box``
    (so ``critic_input="state"`` works too); for other observation spaces use
    ``critic_input="obs"``.
    """

    metadata: ClassVar[dict[str, Any]] = {"name": "single_agent_parallel_v0", "render_modes": []}

    def __init__(self, env: gym.Env, agent: str = "agent_0") -> None:
        self.env = env
        self.agent = agent
        self.possible_agents = [agent]
        self.agents: list[str] = []
        self._last_obs: Any = None
        obs_space = env.observation_space
        if isinstance(obs_space, spaces.Box) and obs_space.dtype != np.uint8:
            n = int(np.prod(obs_space.shape))
            self.state_space: spaces.Box | None = spaces.Box(-np.inf, np.inf, (n,), np.float32)
        else:
            self.state_space = None

    def observation_space(self, agent: str) -> spaces.Space:
        """The wrapped env's observation space."""
        return self.env.observation_space

    def action_space(self, agent: str) -> spaces.Space:
        """The wrapped env's action space."""
        return self.env.action_space

    def state(self) -> np.ndarray:
        """The last observation, flattened (vector observations only)."""
        if self.state_space is None:
            raise ConfigError("state() needs a vector observation space")
        return np.asarray(self._last_obs, np.float32).reshape(-1)

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
        """Reset the wrapped env; its observation and info keyed by the one agent."""
        obs, info = self.env.reset(seed=seed, options=options)
        self._last_obs = obs
        self.agents = [self.agent]
        return {self.agent: obs}, {self.agent: info}

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """Step with the agent's action; the agent leaves ``agents`` when its episode ends."""
        obs, reward, term, trunc, info = self.env.step(actions[self.agent])
        self._last_obs = obs
        a = self.agent
        if term or trunc:
            self.agents = []
        return {a: obs}, {a: float(reward)}, {a: bool(term)}, {a: bool(trunc)}, {a: info}

    def close(self) -> None:
        """Close the wrapped env."""
        self.env.close()


#: Mixed into the reset seed, so the noise stream is not the env's own stream
#: (an env seeded with ``s`` and the noise seeded with ``s`` draw unrelated numbers).
NOISE_STREAM_TAG = 0x5EED
#: Key of the noise-free reward in every agent's info.
CLEAN_KEY = "reward_clean"


class ParallelEnvWrapper(ParallelEnv):
    """A ParallelEnv around another one (``self.env``): its agents, spaces, global
    state and closing are the wrapped env's; a subclass changes what a step says
    (rewards, infos)."""

    def __init__(self, env: ParallelEnv) -> None:
        self.env = env
        self.possible_agents = list(env.possible_agents)
        self.agents: list[str] = []

    def observation_space(self, agent: str) -> spaces.Space:
        """The wrapped env's observation space of the agent."""
        return self.env.observation_space(agent)

    def action_space(self, agent: str) -> spaces.Space:
        """The wrapped env's action space of the agent."""
        return self.env.action_space(agent)

    def state(self) -> np.ndarray:
        """The wrapped env's global state, as float32 (for centralised critics)."""
        return np.asarray(self.env.state(), np.float32)

    def close(self) -> None:
        """Close the wrapped env."""
        self.env.close()


class RewardNoise(ParallelEnvWrapper):
    """Each agent's reward ``R`` replaced by ``R + lam * z``, ``z`` a standard normal
    truncated to ``[-width, width]``: the noisy reward lies in ``[R - width*lam,
    R + width*lam]``, that interval is the noise's support (the uncertainty set a
    robust learner is given), and its mean is ``R`` (the truncation is symmetric).

    Seeding: ``reset(seed=s)`` restarts the noise from ``(s, NOISE_STREAM_TAG)``;
    ``reset()`` without a seed continues the stream (it starts from ``seed`` at
    construction), so the same reset seeds give the same noise and no global RNG
    is read. The noise is drawn by inverse CDF, one uniform per agent and step in
    ``possible_agents`` order, so it does not depend on the order of the rewards
    dict. ``lam = 0`` returns the env's rewards unchanged and draws nothing.

    Every agent's info gets ``reward_clean`` (the noise-free reward, for
    evaluation only) and, under ``terms_key``, the term table ``{"reward": R~,
    "offset": 1.0}``: a weighting ``(1, b)`` of it is ``R~ + b``, so a box of
    radius ``width * lam`` on ``offset`` is the noise's support as a weight set
    (:func:`robust_marl.robust.reward_noise.noise_uncertainty`).
    """

    metadata: ClassVar[dict[str, Any]] = {"name": "reward_noise_v0", "render_modes": []}
    TERM_NAMES = ("reward", "offset")

    def __init__(
        self,
        env: ParallelEnv,
        lam: float,
        width: float = 2.0,
        terms_key: str = "reward_terms",
        seed: int = 0,
    ) -> None:
        if not (np.isfinite(lam) and lam >= 0):
            raise ConfigError(f"RewardNoise: lam must be finite and >= 0, got {lam}")
        if not (np.isfinite(width) and width > 0):
            raise ConfigError(f"RewardNoise: width must be finite and > 0, got {width}")
        super().__init__(env)
        self.lam = float(lam)
        self.width = float(width)
        self.terms_key = terms_key
        self._lo, self._hi = float(ndtr(-self.width)), float(ndtr(self.width))
        self._rng = self._stream(seed)
        space = getattr(env, "state_space", None)
        self.state_space = (
            None if space is None else spaces.Box(-np.inf, np.inf, space.shape, np.float32)
        )

    @staticmethod
    def _stream(seed: int) -> np.random.Generator:
        return np.random.default_rng([int(seed), NOISE_STREAM_TAG])

    @property
    def radius(self) -> float:
        """Half-width of the noise's support, ``width * lam``."""
        return self.width * self.lam

    def sample(self, clean: float) -> float:
        """One noisy reward around ``clean`` from this env's stream."""
        if self.lam == 0.0:
            return float(clean)
        z = float(ndtri(self._rng.uniform(self._lo, self._hi)))
        z = min(max(z, -self.width), self.width)  # ndtri's last ulp never leaves the support
        return float(clean) + self.lam * z

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
        """Reset the wrapped env; a seed restarts the noise stream too."""
        if seed is not None:
            self._rng = self._stream(seed)
        obs, infos = self.env.reset(seed=seed, options=options)
        self.agents = list(self.env.agents)
        return obs, infos

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """Step the wrapped env; rewards noisy, the clean ones in the infos."""
        obs, rewards, terms, truncs, infos = self.env.step(actions)
        noisy: dict[str, float] = {}
        out_infos: dict[str, dict[str, Any]] = {a: dict(v) for a, v in infos.items()}
        for a in self.possible_agents:
            if a not in rewards:
                continue
            clean = float(rewards[a])
            noisy[a] = self.sample(clean)
            info = out_infos.setdefault(a, {})
            info[CLEAN_KEY] = clean
            info[self.terms_key] = {"reward": noisy[a], "offset": 1.0}
        self.agents = list(self.env.agents)
        return obs, noisy, terms, truncs, out_infos
