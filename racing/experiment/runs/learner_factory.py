"""Learners of a resolved preset: built fresh, or restored from a checkpoint."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from gymnasium import spaces

from racing.envs.multicar_env import MultiCarRaceEnv
from racing.experiment.config.presets import PresetError
from racing.experiment.config.learner_registry import LEARNERS, LearnerEntry


def build_learner(entry: LearnerEntry, config: Mapping[str, Any], env: Any) -> Any:
    """Build the learner of ``entry`` for ``env`` from the preset's [learner] table and seed.

    A bad field reads as one PresetError line naming it.
    """
    fields = {k: v for k, v in config["learner"].items() if k not in ("name", "num_envs")}
    try:
        cfg = entry.make_config(fields, int(config["seed"]))
    except (ValueError, TypeError) as exc:
        raise PresetError(f"learner: {str(exc).splitlines()[0]}") from exc
    return entry.build(env, cfg, int(config["learner"].get("num_envs", 1)))


def policy_space(space: spaces.Space[Any], observation: str) -> spaces.Space[Any]:
    """The part of an observation space a policy trained on ``observation`` reads."""
    if isinstance(space, spaces.Dict) and observation in space.spaces:
        return space.spaces[observation]
    return space


class PolicySpaces:
    """A ParallelEnv's agents and spaces as the policy sees them (a "camera_state" video env
    shows the policy only its ``observation`` part)."""

    def __init__(self, env: MultiCarRaceEnv, observation: str) -> None:
        self.env = env
        self.observation = observation
        self.possible_agents = list(env.possible_agents)
        self.state_space = env.state_space

    def observation_space(self, agent: str) -> spaces.Space[Any]:
        """The part of the agent's observation space the policy reads."""
        return policy_space(self.env.observation_space(agent), self.observation)

    def action_space(self, agent: str) -> spaces.Space[Any]:
        """The agent's action space, unchanged."""
        return self.env.action_space(agent)


def restore_learner(config: Mapping[str, Any], checkpoint: Path, env: Any) -> Any:
    """A learner from a checkpoint, for acting on ``env`` (a single eval env)."""
    entry = LEARNERS[config["learner"]["name"]]
    observation = str(config["env"]["observation"])
    if entry.multi_agent:
        return entry.restore(checkpoint, PolicySpaces(env, observation))
    space = policy_space(env.observation_space, observation)
    return entry.restore(checkpoint, (space, env.action_space))
