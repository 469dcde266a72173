"""Small envs with known optima, for tests, benchmarks and examples.

* :class:`MeetAtTargetEnv` -- PettingZoo ``ParallelEnv``: two point masses on
  a line, shared reward for meeting at a target; has ``state()``.
* :class:`ReachTargetEnv` -- Gymnasium env: one point mass, reward for being
  at a target.
* :class:`DotParallelEnv` / :class:`DotEnv` -- a bright dot in a ``uint8``
  frame (optionally inside a ``Dict`` with a vector); the action must report
  the dot's horizontal position. One step per episode.

Point-mass optimum, analytically: a mass may move at most ``max_step`` per
step, and the per-step reward falls linearly with the distance to the target,
so the best policy moves straight at full speed and then stays. After ``t``
steps its distance is ``max(d0 - max_step * t, 0)``;
:func:`optimal_point_mass_return` sums the rewards of that path.
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv


def optimal_point_mass_return(
    distances: np.ndarray, max_step: float, horizon: int, weights: np.ndarray
) -> float:
    """Best return of ``sum_t 1 - sum_i w_i d_i(t)`` over ``horizon`` steps.

    ``distances`` are the masses' initial distances to the target and
    ``weights`` their weights in the reward.
    """
    t = np.arange(1, horizon + 1)[:, None]
    d = np.maximum(np.asarray(distances)[None, :] - max_step * t, 0.0)
    return float(np.sum(1.0 - d @ np.asarray(weights)))


class SharedSpacesEnv(ParallelEnv):
    """A ParallelEnv in which every agent has the same observation space and the same
    action space: ``_obs_space`` and ``_act_space``, set by the subclass's ``__init__``."""

    _obs_space: spaces.Space
    _act_space: spaces.Space

    def observation_space(self, agent: str) -> spaces.Space:
        """Every agent's observation space (one for all agents)."""
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Space:
        """Every agent's action space (one for all agents)."""
        return self._act_space


class MeetAtTargetEnv(SharedSpacesEnv):
    """Two masses at ``x_i`` must both reach target ``g``; shared reward.

    Agent i observes ``(x_i, g)``; ``state()`` is ``(x_0, x_1, g)``. The action
    is a displacement in ``[-max_step, max_step]``; the reward after each step
    is ``1 - (|x_0 - g| + |x_1 - g|) / 2``; episodes are truncated after
    ``horizon`` steps.
    """

    metadata: ClassVar[dict[str, Any]] = {"name": "meet_at_target_v0", "render_modes": []}

    def __init__(self, horizon: int = 10, max_step: float = 0.25) -> None:
        self.horizon = horizon
        self.max_step = max_step
        self.possible_agents = ["agent_0", "agent_1"]
        self.agents: list[str] = []
        self._obs_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self._act_space = spaces.Box(-max_step, max_step, (1,), np.float32)
        self.state_space = spaces.Box(-1.0, 1.0, (3,), np.float32)
        self.np_random = np.random.default_rng()
        self._x = np.zeros(2)
        self._g = 0.0
        self._t = 0

    def _obs(self) -> dict[str, np.ndarray]:
        return {
            a: np.array([self._x[i], self._g], np.float32)
            for i, a in enumerate(self.possible_agents)
        }

    def state(self) -> np.ndarray:
        """``(x_0, x_1, g)``, for centralised critics."""
        return np.array([self._x[0], self._x[1], self._g], np.float32)

    def optimal_return(self) -> float:
        """Best possible return of the episode just reset."""
        d0 = np.abs(self._x - self._g)
        return optimal_point_mass_return(d0, self.max_step, self.horizon, np.array([0.5, 0.5]))

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        """Draw both positions and the target uniformly in [-1, 1]; reseeds given ``seed``."""
        if seed is not None:
            self.np_random = np.random.default_rng(seed)
        self._x = self.np_random.uniform(-1.0, 1.0, size=2)
        self._g = float(self.np_random.uniform(-1.0, 1.0))
        self._t = 0
        self.agents = list(self.possible_agents)
        return self._obs(), {a: {} for a in self.agents}

    def step(self, actions: dict[str, np.ndarray]) -> tuple[dict, dict, dict, dict, dict]:
        """Move both masses (clipped to [-1, 1]); the shared reward; truncated at ``horizon``."""
        for i, a in enumerate(self.possible_agents):
            move = float(
                np.clip(np.asarray(actions[a]).reshape(-1)[0], -self.max_step, self.max_step)
            )
            self._x[i] = np.clip(self._x[i] + move, -1.0, 1.0)
        self._t += 1
        reward = 1.0 - 0.5 * float(np.sum(np.abs(self._x - self._g)))
        trunc = self._t >= self.horizon
        agents = list(self.agents)
        out: tuple[dict, dict, dict, dict, dict] = (
            self._obs(),
            dict.fromkeys(agents, reward),
            dict.fromkeys(agents, False),
            dict.fromkeys(agents, trunc),
            {a: {} for a in agents},
        )
        if trunc:
            self.agents = []
        return out


class ReachTargetEnv(gym.Env[np.ndarray, np.ndarray]):
    """One mass at ``x`` must reach target ``g``: observation ``(x, g)``, action a
    displacement in ``[-max_step, max_step]``, reward ``1 - |x - g|`` after each
    step, truncated after ``horizon`` steps."""

    metadata = {"render_modes": []}  # noqa: RUF012 (gymnasium declares it an instance attribute)

    def __init__(self, horizon: int = 10, max_step: float = 0.25) -> None:
        self.horizon = horizon
        self.max_step = max_step
        self.observation_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.action_space = spaces.Box(-max_step, max_step, (1,), np.float32)
        self._x = 0.0
        self._g = 0.0
        self._t = 0

    def _obs(self) -> np.ndarray:
        return np.array([self._x, self._g], np.float32)

    def optimal_return(self) -> float:
        """Best possible return of the episode just reset."""
        d0 = np.array([abs(self._x - self._g)])
        return optimal_point_mass_return(d0, self.max_step, self.horizon, np.array([1.0]))

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Draw the position and the target uniformly in [-1, 1]."""
        super().reset(seed=seed)
        self._x = float(self.np_random.uniform(-1.0, 1.0))
        self._g = float(self.np_random.uniform(-1.0, 1.0))
        self._t = 0
        return self._obs(), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Move the mass (clipped to [-1, 1]); reward ``1 - |x - g|``; truncated at ``horizon``."""
        move = float(np.clip(np.asarray(action).reshape(-1)[0], -self.max_step, self.max_step))
        self._x = float(np.clip(self._x + move, -1.0, 1.0))
        self._t += 1
        reward = 1.0 - abs(self._x - self._g)
        return self._obs(), reward, False, self._t >= self.horizon, {}


def _dot_frame(rng: np.random.Generator, h: int, w: int, c: int) -> tuple[np.ndarray, float]:
    """A dark frame with a 3x3 bright dot; returns it and the dot's x in [-1, 1]."""
    col = int(rng.integers(1, w - 1))
    row = int(rng.integers(1, h - 1))
    frame = np.zeros((h, w, c), np.uint8)
    frame[row - 1 : row + 2, col - 1 : col + 2, :] = 255
    return frame, 2.0 * (col - 1) / (w - 3) - 1.0


class DotParallelEnv(SharedSpacesEnv):
    """Each of ``n_agents`` sees its own dot frame ``(H, W, C)`` and reports the
    dot's x position in ``[-1, 1]``: reward ``1 - |a - x|``, one step per episode
    (terminated). ``dict_obs=True`` wraps the frame as ``{"camera", "state"}``
    with a 2-vector that carries no information about the dot."""

    metadata: ClassVar[dict[str, Any]] = {"name": "dot_parallel_v0", "render_modes": []}

    def __init__(
        self, size: tuple[int, int] = (16, 16), channels: int = 1, n_agents: int = 2,
        dict_obs: bool = False,
    ) -> None:  # fmt: skip
        self.h, self.w = size
        self.c = channels
        self.dict_obs = dict_obs
        self.possible_agents = [f"agent_{i}" for i in range(n_agents)]
        self.agents: list[str] = []
        cam = spaces.Box(0, 255, (self.h, self.w, channels), np.uint8)
        self._obs_space: spaces.Space = (
            spaces.Dict({"camera": cam, "state": spaces.Box(-1.0, 1.0, (2,), np.float32)})
            if dict_obs
            else cam
        )
        self._act_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.state_space = spaces.Box(-1.0, 1.0, (n_agents,), np.float32)
        self.np_random = np.random.default_rng()
        self._pos = np.zeros(n_agents)
        self._frames: list[np.ndarray] = []

    def state(self) -> np.ndarray:
        """The dots' x positions: the answer, so a centralised critic can learn Q quickly."""
        return self._pos.astype(np.float32)

    def _obs(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for i, a in enumerate(self.possible_agents):
            if self.dict_obs:
                out[a] = {"camera": self._frames[i], "state": np.zeros(2, np.float32)}
            else:
                out[a] = self._frames[i]
        return out

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
        """Draw a new dot frame for every agent; reseeds when ``seed`` is given."""
        if seed is not None:
            self.np_random = np.random.default_rng(seed)
        self._frames = []
        for i in range(len(self.possible_agents)):
            frame, pos = _dot_frame(self.np_random, self.h, self.w, self.c)
            self._frames.append(frame)
            self._pos[i] = pos
        self.agents = list(self.possible_agents)
        return self._obs(), {a: {} for a in self.agents}

    def step(self, actions: dict[str, np.ndarray]) -> tuple[dict, dict, dict, dict, dict]:
        """Reward each agent's guess ``1 - |a - x|``; every episode ends after this one step."""
        rewards = {
            a: 1.0 - abs(float(np.asarray(actions[a]).reshape(-1)[0]) - self._pos[i])
            for i, a in enumerate(self.possible_agents)
        }
        agents = list(self.agents)
        self.agents = []
        return (
            self._obs(),
            rewards,
            dict.fromkeys(agents, True),
            dict.fromkeys(agents, False),
            {a: {} for a in agents},
        )


class DotEnv(gym.Env[np.ndarray, np.ndarray]):
    """Single-agent Gymnasium version of :class:`DotParallelEnv` (image observation)."""

    metadata = {"render_modes": []}  # noqa: RUF012 (gymnasium declares it an instance attribute)

    def __init__(self, size: tuple[int, int] = (16, 16), channels: int = 1) -> None:
        self.h, self.w = size
        self.c = channels
        self.observation_space = spaces.Box(0, 255, (self.h, self.w, channels), np.uint8)
        self.action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self._frame = np.zeros((self.h, self.w, channels), np.uint8)
        self._pos = 0.0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Draw a new dot frame."""
        super().reset(seed=seed)
        self._frame, self._pos = _dot_frame(self.np_random, self.h, self.w, self.c)
        return self._frame, {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Reward the guess ``1 - |a - x|``; the episode ends after this one step."""
        reward = 1.0 - abs(float(np.asarray(action).reshape(-1)[0]) - self._pos)
        return self._frame, reward, True, False, {}
