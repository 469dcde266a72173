"""The base of the learners of a PettingZoo ``ParallelEnv``: MAPPO and MADDPG (with
MATD3, M3DDPG and the robust learner).

They are built alike, ``cls(agents, obs_spaces, action_spaces, config,
state_space)``, or from an env with :meth:`MultiAgentLearner.from_env`; they keep
each agent's spaces and action scaler under the agent's name and count episode
returns per agent. What differs is said by two hooks: which config a learner
accepts (:meth:`MultiAgentLearner._checked_config`) and which ``state()`` space it
keeps (:meth:`MultiAgentLearner._checked_state_space`); everything else it builds
in :meth:`~robust_marl.algos.base.Learner._setup_model`, as every learner does.
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Mapping, Sequence
from typing import Any, Self

from gymnasium import spaces

from robust_marl.algos.base import Learner
from robust_marl.common.nets import ActionScaler


class MultiAgentLearner(Learner):
    """Decentralised policies, one per agent, on a ``ParallelEnv`` (module docstring).

    Args:
        agents: agent ids in a fixed order (the joint action's order).
        obs_spaces: each agent's observation space.
        action_spaces: each agent's 1-d continuous ``Box``.
        config: hyper-parameters (None: the learner's defaults).
        state_space: the env's ``state()`` space, for a learner whose critic reads it.
    """

    agents: list[str]
    obs_spaces: dict[str, spaces.Space]
    action_spaces: dict[str, spaces.Space]
    scalers: dict[str, ActionScaler]
    state_space: spaces.Space | None

    def __init__(
        self,
        agents: Sequence[str],
        obs_spaces: Mapping[str, spaces.Space],
        action_spaces: Mapping[str, spaces.Space],
        config: Any = None,
        state_space: spaces.Space | None = None,
    ) -> None:
        self.config = self._checked_config(config, agents)
        self.agents = list(agents)
        self.obs_spaces = {a: obs_spaces[a] for a in self.agents}
        self.action_spaces = {a: action_spaces[a] for a in self.agents}
        self.state_space = self._checked_state_space(state_space)
        self.scalers = {a: ActionScaler(action_spaces[a]) for a in self.agents}
        self._obs: dict[str, Any] | None = None
        self._env: Any = None
        self._ep_return = dict.fromkeys(self.agents, 0.0)
        self._ep_len = 0
        self._build()

    @abstractmethod
    def _checked_config(self, config: Any, agents: Sequence[str]) -> Any:
        """The config this learner runs with (its default one for None), checked against
        ``agents`` before anything is built."""

    @abstractmethod
    def _checked_state_space(self, state_space: spaces.Space | None) -> spaces.Space | None:
        """The ``state()`` space this learner keeps (None: its critic does not read it),
        checked against the stored config and spaces."""

    @classmethod
    def _env_state_space(cls, env: Any, config: Any) -> spaces.Space | None:
        """The ``state()`` space :meth:`from_env` hands over (the env's, when it has one)."""
        return getattr(env, "state_space", None)

    @classmethod
    def from_env(cls, env: Any, config: Any = None) -> Self:
        """Build for a PettingZoo ``ParallelEnv`` (its ``possible_agents`` and their spaces,
        and its ``state_space`` where :meth:`_env_state_space` asks for it)."""
        cfg = config or cls.config_cls()
        state_space = cls._env_state_space(env, cfg)
        agents = list(env.possible_agents)
        obs_spaces = {a: env.observation_space(a) for a in agents}
        action_spaces = {a: env.action_space(a) for a in agents}
        return cls(agents, obs_spaces, action_spaces, cfg, state_space)

    def policy_obs_space(self, agent: str | None = None) -> spaces.Space:
        """The agent's own observation space."""
        return self.obs_spaces[self.agent_name(agent)]

    def action_scaler(self, agent: str | None = None) -> ActionScaler:
        """The agent's action scaler."""
        return self.scalers[self.agent_name(agent)]
