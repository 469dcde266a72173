"""Replay storage for multi-agent transitions, frugal with camera frames.

Layout: a ring of *slots*. A slot holds every agent's observation (and the
env's ``state()`` when the critic uses it); the transition that starts at slot
``i`` also stores the joint action, rewards, per-agent termination flags and
optional extras (for example reward-term vectors) at ``i``, and its next
observation is the observation held in slot ``i + 1``. So each frame is stored
once, not once as ``obs`` and again as ``next_obs``. When an episode ends
(termination or truncation) its final observation takes one extra slot that
starts no transition, and the next episode starts in a fresh slot.

Images stay ``uint8``; the encoders normalise them. Sampling takes an explicit
``np.random.Generator`` and returns a :class:`MultiAgentBatch` of tensors.

Episodes are joint: the caller ends the episode (and resets the env) when any
agent terminates or is truncated, since a centralised critic needs every
agent's observation at every step.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

import numpy as np
import torch
from gymnasium import spaces

from robust_marl.common.nets import ObsTensor, is_image_space
from robust_marl.errors import ConfigError

#: Per-agent extras: name -> (shape, dtype), stored per transition.
ExtraSpecs = Mapping[str, tuple[tuple[int, ...], Any]]


class MultiAgentBatch(NamedTuple):
    """A sampled minibatch; every mapping is keyed by agent id.

    ``actions`` are in [-1, 1] (the learners' scale); ``terminated`` is 1.0
    where the agent's episode really ended (no bootstrap) and 0.0 otherwise,
    truncations included. ``extras[name][agent]`` holds extra per-transition
    data such as reward-term vectors.
    """

    obs: dict[str, ObsTensor]
    actions: dict[str, torch.Tensor]
    rewards: dict[str, torch.Tensor]
    next_obs: dict[str, ObsTensor]
    terminated: dict[str, torch.Tensor]
    state: torch.Tensor | None
    next_state: torch.Tensor | None
    extras: dict[str, dict[str, torch.Tensor]]


class _ObsStore:
    """Arrays for one observation space: one array per Dict key ("" if not a Dict)."""

    def __init__(self, space: spaces.Space, capacity: int) -> None:
        self.space = space
        parts = space.spaces if isinstance(space, spaces.Dict) else {"": space}
        self.arrays: dict[str, np.ndarray] = {}
        for key, sub in parts.items():
            if not isinstance(sub, spaces.Box):
                raise ConfigError(f"replay buffer supports Box or Dict of Box, got {sub!r}")
            dtype = np.uint8 if is_image_space(sub) else np.float32
            self.arrays[key] = np.zeros((capacity, *sub.shape), dtype=dtype)

    def write(self, slot: int, obs: Any) -> None:
        if "" in self.arrays:
            self.arrays[""][slot] = obs
        else:
            for key, arr in self.arrays.items():
                arr[slot] = obs[key]

    def read(self, idx: np.ndarray) -> ObsTensor:
        if "" in self.arrays:
            return torch.from_numpy(self.arrays[""][idx])
        return {key: torch.from_numpy(arr[idx]) for key, arr in sorted(self.arrays.items())}


class MultiAgentReplayBuffer:
    """Ring buffer of joint transitions (see the module docstring for the layout).

    Args:
        agents: agent ids, in a fixed order.
        obs_spaces: observation space per agent (Box vector, uint8 image Box, or Dict).
        action_dims: action width per agent.
        capacity: number of slots (a transition needs one; an episode end one more).
        state_dim: width of the env's ``state()`` vector, or None to not store it.
        extra_specs: per-agent extras stored per transition, name -> (shape, dtype).
    """

    def __init__(
        self,
        agents: Sequence[str],
        obs_spaces: Mapping[str, spaces.Space],
        action_dims: Mapping[str, int],
        capacity: int,
        state_dim: int | None = None,
        extra_specs: ExtraSpecs | None = None,
    ) -> None:
        if capacity < 2:
            raise ConfigError(f"replay capacity must be at least 2, got {capacity}")
        self.agents = list(agents)
        self.capacity = int(capacity)
        self._obs = {a: _ObsStore(obs_spaces[a], capacity) for a in self.agents}
        self._act = {a: np.zeros((capacity, action_dims[a]), np.float32) for a in self.agents}
        self._rew = {a: np.zeros(capacity, np.float32) for a in self.agents}
        self._term = {a: np.zeros(capacity, np.float32) for a in self.agents}
        self._state = None if state_dim is None else np.zeros((capacity, state_dim), np.float32)
        self._extras = {
            name: {a: np.zeros((capacity, *shape), dtype) for a in self.agents}
            for name, (shape, dtype) in (extra_specs or {}).items()
        }
        self._valid = np.zeros(capacity, dtype=bool)
        self._cursor = 0
        self._open: int | None = None  # slot holding the current (not yet acted on) obs
        self._high = 0  # slots [0, _high) have been written (the ring fills from 0)

    # ---------------------------------------------------------------- writing
    def _write_obs(self, obs: Mapping[str, Any], state: np.ndarray | None) -> int:
        slot = self._cursor
        self._valid[slot] = False  # whatever transition started here is overwritten
        for a in self.agents:
            self._obs[a].write(slot, obs[a])
        if self._state is not None:
            if state is None:
                raise ConfigError("this buffer stores state(): pass state and next_state")
            self._state[slot] = state
        self._cursor = (slot + 1) % self.capacity
        self._high = max(self._high, slot + 1)
        return slot

    def add(
        self,
        obs: Mapping[str, Any],
        actions: Mapping[str, np.ndarray],
        rewards: Mapping[str, float],
        next_obs: Mapping[str, Any],
        terminated: Mapping[str, bool],
        truncated: Mapping[str, bool],
        state: np.ndarray | None = None,
        next_state: np.ndarray | None = None,
        extras: Mapping[str, Mapping[str, Any]] | None = None,
    ) -> None:
        """Store one joint step; ``actions`` in [-1, 1].

        ``obs`` must be the ``next_obs`` of the previous call unless that call
        ended the episode (it is then not written again). The episode ends
        when any agent is terminated or truncated.
        """
        slot = self._write_obs(obs, state) if self._open is None else self._open
        for a in self.agents:
            self._act[a][slot] = actions[a]
            self._rew[a][slot] = rewards[a]
            self._term[a][slot] = float(bool(terminated[a]))
        for name, per_agent in self._extras.items():
            if extras is None or name not in extras:
                raise ConfigError(f"replay buffer expects extras[{name!r}] for every step")
            for a in self.agents:
                per_agent[a][slot] = extras[name][a]
        nxt = self._write_obs(next_obs, next_state)
        self._valid[slot] = True
        done = any(bool(terminated[a]) or bool(truncated[a]) for a in self.agents)
        self._open = None if done else nxt

    def end_segment(self) -> None:
        """Close the open episode here without ending it: the next :meth:`add` starts a
        new slot. Rollout workers send episodes in chunks that interleave in the ring
        (:mod:`robust_marl.algos.ray_learners`); the last next-observation of a chunk
        then takes the extra slot an episode end takes, and stays sampled as the
        next observation of the chunk's last transition."""
        self._open = None

    # --------------------------------------------------------------- sampling
    def __len__(self) -> int:
        return int(self._valid.sum())

    def sample(self, batch_size: int, rng: np.random.Generator) -> MultiAgentBatch:
        """Uniform sample (with replacement) of stored transitions."""
        valid = np.flatnonzero(self._valid)
        if valid.size == 0:
            raise ConfigError("cannot sample from an empty replay buffer")
        idx = valid[rng.integers(0, valid.size, size=batch_size)]
        return self.gather(idx)

    def gather(self, idx: np.ndarray) -> MultiAgentBatch:
        """The batch of transitions starting at slots ``idx``."""
        nxt = (idx + 1) % self.capacity

        def t(arr: np.ndarray, i: np.ndarray) -> torch.Tensor:
            return torch.from_numpy(arr[i])

        return MultiAgentBatch(
            obs={a: self._obs[a].read(idx) for a in self.agents},
            actions={a: t(self._act[a], idx) for a in self.agents},
            rewards={a: t(self._rew[a], idx) for a in self.agents},
            next_obs={a: self._obs[a].read(nxt) for a in self.agents},
            terminated={a: t(self._term[a], idx) for a in self.agents},
            state=None if self._state is None else t(self._state, idx),
            next_state=None if self._state is None else t(self._state, nxt),
            extras={
                name: {a: t(arr, idx) for a, arr in per.items()}
                for name, per in self._extras.items()
            },
        )

    # ------------------------------------------------------------ accounting
    def _all_arrays(self) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {"valid": self._valid}
        for a in self.agents:
            for key, arr in self._obs[a].arrays.items():
                out[f"obs/{a}/{key}"] = arr
            out[f"act/{a}"] = self._act[a]
            out[f"rew/{a}"] = self._rew[a]
            out[f"term/{a}"] = self._term[a]
            for name, per in self._extras.items():
                out[f"extra/{name}/{a}"] = per[a]
        if self._state is not None:
            out["state"] = self._state
        return out

    @property
    def nbytes(self) -> int:
        """Bytes held by all storage arrays."""
        return sum(int(arr.nbytes) for arr in self._all_arrays().values())

    @property
    def bytes_per_transition(self) -> float:
        """Storage bytes per slot (a transition needs one slot; episode ends one more)."""
        return self.nbytes / self.capacity

    # ------------------------------------------------------------ checkpoint
    def state_dict(self) -> dict[str, Any]:
        """Contents as tensors and ints (safe for ``torch.load(weights_only=True)``).

        Only the slots written so far are saved: early in a run a checkpoint holds
        what was collected, not the whole allocated capacity."""
        high = self._high
        return {
            "arrays": {k: torch.from_numpy(v[:high].copy()) for k, v in self._all_arrays().items()},
            "cursor": self._cursor,
            "open": -1 if self._open is None else self._open,
            "written": high,
        }

    def load_state_dict(self, sd: Mapping[str, Any]) -> None:
        """Restore contents saved by :meth:`state_dict` (shapes must match)."""
        arrays = self._all_arrays()
        saved = sd["arrays"]
        if set(saved) != set(arrays):
            raise ConfigError("replay buffer checkpoint has different fields than this buffer")
        # Checkpoints hold the written prefix (older ones the whole capacity).
        high = int(sd.get("written", self.capacity))
        if not 0 <= high <= self.capacity:
            raise ConfigError(
                f"replay buffer checkpoint holds {high} slots; this buffer has {self.capacity}"
            )
        for k, arr in arrays.items():
            src = saved[k].numpy()
            if src.shape != (high, *arr.shape[1:]) or src.dtype != arr.dtype:
                raise ConfigError(
                    f"replay buffer field {k!r}: checkpoint has {src.shape} {src.dtype}, "
                    f"buffer has {arr.shape} {arr.dtype}"
                )
            arr[:high] = src
            arr[high:] = 0
        self._high = high
        self._cursor = int(sd["cursor"])
        self._open = None if int(sd["open"]) < 0 else int(sd["open"])
