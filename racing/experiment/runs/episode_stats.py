"""Wrappers that record every finished episode's DeepRacer metrics for the run log."""

from __future__ import annotations

import multiprocessing
import signal
from collections.abc import Callable, Mapping
from contextlib import AbstractContextManager, nullcontext
from typing import Any

import gymnasium as gym
import numpy as np

from racing.envs.multicar_env import MultiCarRaceEnv
from racing.errors import RacingError
from racing.sim.quiet import quiet_native_output

#: Entered around every env step and reset (a stop signal may cut them short there).
Guard = Callable[[], AbstractContextManager[None]]

#: The largest reward magnitude training accepts. Far above any shaped reward (the
#: built-in terms give at most a few tens a step), far below where float32 returns,
#: advantages and squared value errors overflow (3.4e38): a reward beyond it is a bug
#: in the reward or its weights, and would fill the networks with NaN.
REWARD_BOUND = 1e6


def check_reward(reward: float, step: int, what: str) -> None:
    """One line naming the reward and the step when ``reward`` is beyond REWARD_BOUND."""
    if not abs(reward) <= REWARD_BOUND:
        raise RacingError(
            f"{what}: reward {reward:.6g} at episode step {step} is beyond the bound "
            f"|r| <= {REWARD_BOUND:g} training accepts; scale the reward or its weights down"
        )


#: The info key under which an env stepping in another process hands its finished
#: episode's record to :class:`EpisodeRecords` (a list given to a subprocess stays there).
RECORD_KEY = "episode_record"


class EpisodeStats(gym.Wrapper[Any, Any, Any, Any]):
    """Records each finished episode's DeepRacer metrics into a shared list; with
    ``sink=None`` (an env in a subprocess) into the last step's ``info[RECORD_KEY]``.

    The info it passes up holds only that record: nothing a training loop reads comes
    from a sub-env's info (the vector env adds ``final_obs`` itself), and a vector env
    merges every key of every sub-env's info into arrays at each step, which for the
    race's info (the DeepRacer params dict, the reward terms) costs more than the
    camera's render. ``keep_info``: pass the env's info up unchanged instead."""

    def __init__(
        self,
        env: gym.Env[Any, Any],
        sink: list[dict[str, float]] | None,
        guard: Guard | None = None,
        reward_name: str = "env.reward",
        keep_info: bool = False,
    ) -> None:
        super().__init__(env)
        self.sink = sink
        self.guard = guard
        self.reward_name = reward_name
        self.keep_info = keep_info
        self._ret = 0.0
        self._steps = 0

    def reset(self, **kwargs: Any) -> Any:
        """Reset the env and the episode's return."""
        self._ret = 0.0
        self._steps = 0
        with self.guard() if self.guard is not None else nullcontext():
            obs, info = self.env.reset(**kwargs)
        return obs, info if self.keep_info else {}

    def step(self, action: Any) -> Any:
        """Step the env; when the episode ends, append its record to ``sink``."""
        with self.guard() if self.guard is not None else nullcontext():
            obs, reward, term, trunc, info = self.env.step(action)
        self._steps += 1
        check_reward(float(reward), self._steps, self.reward_name)
        self._ret += float(reward)
        out: dict[str, Any] = info if self.keep_info else {}
        if term or trunc:
            record = episode_record(info, self._ret)
            if self.sink is None:
                out = {**out, RECORD_KEY: record}
            else:
                self.sink.append(record)
        return obs, reward, term, trunc, out


def stats_in_subprocess(
    make: Callable[[], gym.Env[Any, Any]], reward_name: str = "env.reward"
) -> Callable[[], gym.Env[Any, Any]]:
    """The constructor of ``make()``'s env wrapped in EpisodeStats for a process of its
    own (an AsyncVectorEnv worker): records go up through the infos, to an
    :class:`EpisodeRecords` around the vector env; the parent handles stop signals."""

    def build() -> gym.Env[Any, Any]:
        # Ctrl-C reaches the whole process group: a worker it killed would fail the
        # step in flight, so workers ignore it and the parent stops, saves and closes
        # them. SIGTERM ends a worker (the parent terminates it so), not the stop
        # handler a forked worker inherits from the parent. (The vector env also calls
        # this once in the parent, for the spaces: the parent keeps its handlers.)
        if multiprocessing.parent_process() is not None:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            signal.signal(signal.SIGTERM, signal.SIG_DFL)
        with quiet_native_output():
            env = make()
        return EpisodeStats(env, None, reward_name=reward_name)

    return build


class EpisodeRecords:
    """A vector env whose sub-envs (``EpisodeStats(env, None)`` in subprocesses) hand
    their finished episodes' records up through the step's info: appends them to
    ``sink`` in sub-env order, so the log reads as with envs in this process.

    A stop signal does not cut a step short here (no guard): the step in flight is
    the workers' and takes milliseconds, and the training loop stops after it. A step
    that an exception left half-read (a second signal) cannot be waited for, so
    ``close`` then terminates the workers instead of asking them to close."""

    def __init__(self, venv: Any, sink: list[dict[str, float]]) -> None:
        self.venv = venv
        self.sink = sink
        self.broken = False

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_"):
            raise AttributeError(name)
        return getattr(self.venv, name)

    def _collect(self, out: tuple[Any, ...]) -> tuple[Any, ...]:
        final = out[-1].get("final_info", {})
        records = final.get(RECORD_KEY)
        if records:
            for i in np.flatnonzero(final[f"_{RECORD_KEY}"]):
                self.sink.append({k: float(v[i]) for k, v in records.items() if k[0] != "_"})
        return out

    def _call(self, method: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        try:
            return method(*args, **kwargs)
        except BaseException:
            self.broken = True
            raise

    def reset(self, **kwargs: Any) -> Any:
        """Reset every sub-env."""
        return self._call(self.venv.reset, **kwargs)

    def step(self, actions: Any) -> tuple[Any, ...]:
        """Step every sub-env; collect the records of the episodes that ended."""
        return self._collect(self._call(self.venv.step, actions))

    def step_wait(self, **kwargs: Any) -> tuple[Any, ...]:
        """The pending step's results; collect the records of the episodes that ended."""
        return self._collect(self._call(self.venv.step_wait, **kwargs))

    def close(self) -> None:
        """Close the vector env and its subprocesses (terminated if a call broke off)."""
        self.venv.close(terminate=self.broken)


class ParallelEpisodeStats:
    """The same for a PettingZoo ParallelEnv; everything else is the wrapped env's.

    ``until="any"``: an episode ends, for the MADDPG learner, when any agent is
    done; every agent's metrics are recorded then. ``until="all"``: the race goes
    on until every agent is done (MAPPO, DAgger), and each agent is recorded
    when its own episode ends.
    """

    def __init__(
        self,
        env: MultiCarRaceEnv,
        sink: list[dict[str, float]],
        guard: Guard | None = None,
        until: str = "any",
        reward_name: str = "env.reward",
    ) -> None:
        if until not in ("any", "all"):
            raise ValueError(f"until must be 'any' or 'all', got {until!r}")
        self.env = env
        self.sink = sink
        self.guard = guard
        self.until = until
        self.reward_name = reward_name
        self._ret: dict[str, float] = {}
        self._steps = 0

    def __getattr__(self, name: str) -> Any:
        return getattr(self.env, name)

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        """Reset the env and every agent's return."""
        self._ret = dict.fromkeys(self.env.possible_agents, 0.0)
        self._steps = 0
        with self.guard() if self.guard is not None else nullcontext():
            return self.env.reset(seed=seed, options=options)

    def step(self, actions: dict[str, Any]) -> Any:
        """Step the env; append the records of the agents whose episode ended (see above)."""
        with self.guard() if self.guard is not None else nullcontext():
            obs, rewards, terms, truncs, infos = self.env.step(actions)
        self._steps += 1
        for a, r in rewards.items():
            check_reward(float(r), self._steps, f"{self.reward_name} ({a})")
            self._ret[a] = self._ret.get(a, 0.0) + float(r)
        done = [a for a in infos if terms.get(a) or truncs.get(a)]
        for a in done if self.until == "all" else (list(infos) if done else []):
            self.sink.append(episode_record(infos[a], self._ret.get(a, 0.0)))
        return obs, rewards, terms, truncs, infos


def episode_record(info: Mapping[str, Any], ret: float) -> dict[str, float]:
    """One finished episode for the training log: return, completion, lap, crashes, off-tracks."""
    return {
        "return": ret,
        "completion_pct": float(info["completion_pct"]),
        "lap_complete": float(info["episode_status"] == "lap_complete"),
        "crashes": float(info["crash_count"]),
        "offtrack": float(info["offtrack_count"]),
    }
