"""Adapters between env APIs.

:class:`SingleAgentParallelEnv` presents a Gymnasium env as a one-agent
PettingZoo ``ParallelEnv``, so MADDPG with one agent (DDPG with a critic on
the agent's observation) trains on single-car envs without a second code path.
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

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
