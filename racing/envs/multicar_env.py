"""Stage 3: multi-car racing as a PettingZoo ParallelEnv."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from numpy.typing import NDArray
from pettingzoo import ParallelEnv

from racing.envs.actions import reset_poses
from racing.envs.car_sensors import CarSensors, car_info, spec_observation_space
from racing.envs.copies import RebuiltOnCopy
from racing.envs.observations import (
    ObservationName,
)
from racing.envs.spec import MultiCarSpec, build_race
from racing.errors import RacingError
from racing.race.core import RaceCore
from racing.race.view import RaceView
from racing.rewards.terms import RewardConfig, make_reward_config
from racing.sensing.features import CAR_FEATURE_DIM, FEATURE_BOUND
from racing.sim.track import Track


class MultiCarRaceEnv(RebuiltOnCopy, ParallelEnv[str, Any, Any]):
    """## Description

    N learner cars race in one PyBullet world (default 2, tested up to 4 and
    more), each seeing only its own on-car camera (or state vector) and driving
    with its own action; optional bot cars (stage 2's lane-following or frozen
    policies) race with them but are not agents. Car-to-car and car-to-box
    contacts are real PyBullet contacts.

    ## Agents, spaces

    ``possible_agents = ["car_0", ..., "car_{N-1}"]``. Per agent: the observation
    and action spaces of :class:`~racing.envs.race_env.RaceEnv` (same options).
    ``state()`` is the privileged global state, the "god camera": for
    every car (learners, then bots) its feature vector
    (:data:`~racing.sensing.features.CAR_FEATURE_NAMES`) followed by a "still racing" flag
    (a car out of the race reads as all zeros), flattened, float32, shape
    ``state_space.shape``.

    ## Rewards

    Per agent, the weighting of its reward terms (``info[agent]["reward_terms"]``),
    with the race terms ``overtake`` and ``crash`` (contacts with other cars)
    filled; ``reward`` is one reward for all agents, or a list with one per agent.
    ``info[agent]["params"]`` is the DeepRacer params dict plus the race keys of
    :func:`racing.rewards.params.race_fields` (other cars' relative position, heading,
    speed, progress gap; race position).

    ## Start, episode end

    A starting grid at waypoint 0 (``random_start=False``, default): car 0 in
    front, each next car ``grid_spacing`` metres behind, alternating lanes
    (``start_slots``: the grid slot of each car, learners then bots, 0 = front); or
    random spaced positions. An agent is terminated by its own lap complete,
    off-track, crash, reversed or immobilised; its car is then taken off the
    track. All remaining agents are truncated at ``max_steps``. ``info`` holds
    race position, overtakes (cumulative), completion %, lap time, crash and
    off-track counts.

    ## Arguments

    The fields of :class:`~racing.envs.spec.MultiCarSpec` (those of
    :class:`~racing.envs.spec.RaceSpec` plus ``num_cars``, ``grid_spacing`` and
    ``start_slots``), documented there once, or ``spec=MultiCarSpec(...)``;
    ``render_mode`` (``"rgb_array"``: a top-down frame of the whole track).

    ## Version History

    * v1 (``metadata["name"] = "multicar_race_v1"``): the cars are dark, each of its
      own hue: the bright red and blue of cars 0 and 1 had the road's gray in the
      camera (``tests/sensing/test_camera_contrast.py``), so neither camera car could
      see the other on the road. Dynamics and state observations are unchanged.
    * v0 (``metadata["name"] = "multicar_race_v0"``): the first release. Since:
      ``start_slots`` (a learner can start behind the bots); the options moved
      into ``MultiCarSpec`` and the race is read through ``env.race`` (a
      ``RaceView``), with the same dynamics and observations.
    """

    metadata = {"render_modes": ["rgb_array"], "name": "multicar_race_v1", "render_fps": 15}  # noqa: RUF012

    def __init__(
        self,
        track: str | Path | Track | Sequence[str] = MultiCarSpec.track,
        *,
        render_mode: str | None = None,
        spec: MultiCarSpec | None = None,
        **options: Any,
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise RacingError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        # The options live in one place, MultiCarSpec; the env adapts the race to PettingZoo.
        self.spec_options = spec or MultiCarSpec.from_options({"track": track, **options})
        opts = self.spec_options
        num_cars = opts.num_cars
        if num_cars < 1:
            raise RacingError(f"num_cars must be >= 1, got {num_cars}")
        self.num_learners = num_cars
        self.possible_agents = [f"car_{i}" for i in range(num_cars)]
        self.agents: list[str] = []
        self.observation_name: ObservationName = opts.observation
        self._obs_space = spec_observation_space(opts)
        reward = opts.reward
        if isinstance(reward, list):
            if len(reward) != num_cars:
                raise RacingError(
                    f"reward list needs one entry per car ({num_cars}), got {len(reward)}"
                )
            rewards = [make_reward_config(r) for r in reward]
        elif isinstance(reward, str | Path) and str(reward).endswith(".py"):
            # A reward file per car: DeepRacer imports a racer's file for its one agent, so
            # module-level state (a first waypoint, a timing window) must not mix cars.
            rewards = [make_reward_config(reward) for _ in range(num_cars)]
        else:
            one = make_reward_config(reward)
            rewards = [RewardConfig(dict(one.weights), one.function) for _ in range(num_cars)]
        self.reward_configs = rewards
        race = build_race(opts, rewards)
        self.track = race.track
        self.action_map = race.action_map
        self.core: RaceCore | None = race.core
        total = race.core.config.num_cars
        self.state_space = spaces.Box(
            -FEATURE_BOUND, FEATURE_BOUND, shape=(total * (CAR_FEATURE_DIM + 1),), dtype=np.float32
        )
        self._sensors = CarSensors(race.core, opts)
        self._overtakes = dict.fromkeys(self.possible_agents, 0)
        self.np_random, _ = seeding.np_random(None)
        self._map: Any = None

    @property
    def race(self) -> RaceView:
        """A read-only view of the race (cars, track, metrics), for drivers and tools."""
        return self._require_core().view

    # PettingZoo requires the same space object on every call: these return stored objects.
    def observation_space(self, agent: str) -> spaces.Space[Any]:
        """Every agent's observation space (all cars see the same observation); unknown agents raise."""
        self._check_agent(agent)
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Space[Any]:
        """Every agent's action space (what ``action_map`` decodes); unknown agents raise."""
        self._check_agent(agent)
        return self.action_map.space

    def _check_agent(self, agent: str) -> None:
        if agent not in self.possible_agents:
            raise RacingError(f"unknown agent {agent!r}; agents are {self.possible_agents}")

    def _require_core(self) -> RaceCore:
        if self.core is None:
            raise RuntimeError("the env is closed")
        return self.core

    # ------------------------------------------------------------------ API
    def _observe(self, i: int, fresh: bool) -> Any:
        return self._sensors.observe(self._require_core(), i, fresh, self.np_random)

    def _info(self, i: int) -> dict[str, Any]:
        return car_info(self._require_core(), i, self._overtakes[self.possible_agents[i]])

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """Start a race; reseeds when ``seed`` is given.

        ``options["poses"]`` (one (x, y, yaw) row a car) fixes the grid instead of drawing it.
        """
        if seed is not None:
            self.np_random, _ = seeding.np_random(seed)
        core = self._require_core()
        core.reset(self.np_random, reset_poses(options, core.config.num_cars))
        self.agents = list(self.possible_agents)
        self._overtakes = dict.fromkeys(self.possible_agents, 0)
        obs = {a: self._observe(i, fresh=True) for i, a in enumerate(self.possible_agents)}
        infos = {a: self._info(i) for i, a in enumerate(self.possible_agents)}
        return obs, infos

    def step(
        self, actions: dict[str, Any]
    ) -> tuple[dict[str, Any], dict[str, float], dict[str, bool], dict[str, bool], dict[str, Any]]:
        """Advance one control step; ``actions`` holds one action per agent in ``agents``.

        Agents that terminate or are truncated are parked off the track and leave ``agents``.
        """
        core = self._require_core()
        if not self.agents:
            raise RuntimeError("no agents left: call reset()")
        unknown = sorted(set(actions) - set(self.agents))
        if unknown:
            raise RacingError(f"actions for agents that are not racing: {unknown}")
        # PettingZoo's parallel API: step() takes an action for every agent in `agents`.
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise RacingError(
                f"step needs an action for every racing agent; missing {missing} "
                f"(racing: {self.agents})"
            )
        commands = {}
        for a in self.agents:
            commands[self.possible_agents.index(a)] = self.action_map(actions[a])
        core.step(commands)
        core.retire_fallen_bots()
        truncate_all = core.truncated()
        obs, rewards, terms, truncs, infos = {}, {}, {}, {}, {}
        for a in self.agents:
            i = self.possible_agents.index(a)
            self._overtakes[a] += int(core.terms[i]["overtake"])
            obs[a] = self._observe(i, fresh=False)
            rewards[a] = float(core.reward[i])
            terms[a] = core.terminated(i)
            truncs[a] = truncate_all and not terms[a]
            infos[a] = self._info(i)
        for a in list(self.agents):
            if terms[a] or truncs[a]:
                core.park(self.possible_agents.index(a))
        self.agents = [a for a in self.agents if not (terms[a] or truncs[a])]
        return obs, rewards, terms, truncs, infos

    def state(self) -> NDArray[np.float32]:
        """Global state for centralised critics: each car's features and an "in the race" flag."""
        core = self._require_core()
        parts = []
        for i in range(core.config.num_cars):
            if core.trackers[i].active:
                parts.append(core.features(i))
                parts.append(np.ones(1, dtype=np.float32))
            else:
                # A car out of the race (finished, crashed) is parked far off the track;
                # its features would be meaningless, so it reads as zeros, flag 0.
                parts.append(np.zeros(CAR_FEATURE_DIM + 1, dtype=np.float32))
        return np.concatenate(parts)

    def render(self) -> NDArray[np.uint8] | None:
        """A top-down RGB frame of the whole track with every car."""
        if self.render_mode != "rgb_array":
            return None
        core = self._require_core()
        if self._map is None:
            from racing.render.topdown import TopDownMap  # drawing code only when rendering

            self._map = TopDownMap(self.track)
        return np.ascontiguousarray(self._map.draw(core.view)[:, :, ::-1])
