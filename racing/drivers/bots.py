"""Fixed policies that drive cars the env does not expose (stage 2 opponents).

A bot is a controller ``bot(race, car_index) -> (steering deg, speed m/s)`` with
a ``reset(rng)`` called at every episode start with the env's own RNG, so bot
behaviour is part of the env's seeded randomness.

- :class:`LaneBot`: follows the inner or outer lane at a set speed and changes
  lanes every few seconds (interval drawn from the RNG), like DeepRacer's bots;
  it slows to a car ahead in its lane and does not change into a lane beside a
  car (``keep_distance``), so bots of different speeds do not ram each other.
- :class:`PolicyBot`: any frozen policy, a callable from the car's own
  observation (state vector or camera image) to an env action, so a trained
  checkpoint can be the opponent.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from racing.drivers.pure_pursuit import pure_pursuit
from racing.errors import RacingError, dataclass_options

if TYPE_CHECKING:
    from racing.race.view import RaceView

LaneChoice = Literal["inner", "outer", "random"]


@dataclass(frozen=True)
class LaneBotConfig:
    """A lane-following bot: speed (m/s), starting lane, lane changes every
    ``change_interval`` seconds (uniform in the range), or never."""

    speed: float = 1.0
    lane: LaneChoice = "random"
    lane_changes: bool = True
    change_interval: tuple[float, float] = (3.0, 6.0)
    lookahead: float = 0.6
    # Metres (centre to centre, along the track) below which the bot slows to the
    # car ahead in its lane, and within which it does not change into a lane that
    # holds a car; 0 turns both off (the bot then drives into whatever is there).
    keep_distance: float = 0.8

    def __post_init__(self) -> None:
        if not 0.1 <= self.speed <= 4.0:
            raise RacingError(
                f"bot speed must be within DeepRacer's [0.1, 4] m/s, got {self.speed}"
            )
        if self.lane not in ("inner", "outer", "random"):
            raise RacingError(f"bot lane must be 'inner', 'outer' or 'random', got {self.lane!r}")
        if self.keep_distance < 0:
            raise RacingError(f"bot keep_distance must be >= 0, got {self.keep_distance}")
        lo, hi = self.change_interval
        if not 0 < lo <= hi:
            raise RacingError(
                f"bot change_interval must be 0 < low <= high seconds, got {self.change_interval}"
            )


class LaneBot:
    """Follows a lane with pure pursuit; switches lane every few seconds."""

    def __init__(self, config: LaneBotConfig | None = None) -> None:
        self.config = config or LaneBotConfig()
        self.lane: Literal["inner", "outer"] = "inner"
        self._rng: np.random.Generator | None = None
        self._next_change = 0

    def reset(self, rng: np.random.Generator, control_hz: float = 15.0) -> None:
        """Start an episode: pick the lane ("random" draws it from ``rng``), time its switch."""
        cfg = self.config
        self._rng = rng
        self._hz = control_hz
        self.lane = (
            cfg.lane if cfg.lane != "random" else ("inner" if rng.random() < 0.5 else "outer")
        )
        self._next_change = self._draw_interval()

    def _draw_interval(self) -> int:
        assert self._rng is not None
        lo, hi = self.config.change_interval
        return max(1, round(self._rng.uniform(lo, hi) * self._hz))

    def __call__(self, race: RaceView, index: int) -> tuple[float, float]:
        if self._rng is None:
            raise RuntimeError("LaneBot.reset(rng) must be called before driving")
        cfg = self.config
        steps = race.steps(index)
        if cfg.lane_changes and steps >= self._next_change:
            other: Literal["inner", "outer"] = "outer" if self.lane == "inner" else "inner"
            if self._lane_clear(race, index, other):
                self.lane = other
                self._next_change = steps + self._draw_interval()
            else:  # a car beside us in that lane: look again in a second
                self._next_change = steps + max(1, round(self._hz))
        st = race.car_state(index)
        track = race.track
        lane = self.lane
        steer, speed = pure_pursuit(
            track,
            st.x,
            st.y,
            st.yaw,
            speed=cfg.speed,
            lateral=lambda d: float(track.lane_lateral(lane, d)),
            lookahead=cfg.lookahead,
        )
        return steer, self._following_speed(race, index, speed)

    def _neighbours(self, race: RaceView, index: int) -> list[tuple[float, float, float]]:
        """(gap along the track, lateral offset, speed) of the other cars still racing
        within ``keep_distance`` ahead or behind (gap > 0: ahead)."""
        reach = self.config.keep_distance
        if reach <= 0:
            return []
        track = race.track
        me = race.projection(index).projection_distance
        out = []
        for j in range(race.num_cars):
            if j == index or not race.active(j):
                continue
            proj = race.projection(j)
            gap = proj.projection_distance - me
            if track.closed:
                gap = (gap + track.length / 2) % track.length - track.length / 2
            if abs(gap) < reach:
                out.append((gap, proj.lateral, race.car_state(j).speed))
        return out

    def _lane_clear(self, race: RaceView, index: int, lane: Literal["inner", "outer"]) -> bool:
        """No other car within ``keep_distance`` of us in ``lane``."""
        me = race.projection(index).projection_distance
        target = float(race.track.lane_lateral(lane, me))
        width = race.car_spec.width
        return all(abs(lat - target) > 1.5 * width for _, lat, _ in self._neighbours(race, index))

    def _following_speed(self, race: RaceView, index: int, speed: float) -> float:
        """The lane speed, or the speed of a car ahead in our lane within reach."""
        own_lat = race.projection(index).lateral
        width = race.car_spec.width
        car_len = race.car_spec.length
        for gap, lat, other_speed in self._neighbours(race, index):
            if gap > 0 and abs(lat - own_lat) < 1.5 * width:
                # Close the gap no faster than the car ahead; almost stop when touching.
                speed = min(speed, other_speed if gap > car_len + 0.1 else 0.1)
        return speed


Policy = Callable[[Any], Any]


@dataclass(eq=False)
class PolicyBot:
    """A car driven by a frozen policy on its own observation.

    ``observation`` is "state" (the privileged feature vector) or "camera" (the
    car's camera, needs a camera in the race; ``frame_stack`` frames as channels).
    ``policy(obs)`` returns an env action, decoded by ``action_map`` (the env's
    :class:`~racing.envs.race_env.ActionMap`) into (steering, speed).
    """

    policy: Policy
    action_map: Callable[[Any], tuple[float, float]]
    observation: Literal["state", "camera"] = "state"
    frame_stack: int = 1

    def __post_init__(self) -> None:
        if self.observation not in ("state", "camera"):
            raise RacingError(
                f"PolicyBot observation must be 'state' or 'camera', got {self.observation!r}"
            )
        self._frames: deque[Any] = deque(maxlen=self.frame_stack)

    def reset(self, rng: np.random.Generator, control_hz: float = 15.0) -> None:
        """Start an episode: drop the stacked frames, so the first camera view fills the stack."""
        self._frames.clear()

    def observe(self, race: RaceView, index: int) -> Any:
        """What the bot sees, as its policy was trained on: features, or stacked camera frames."""
        if self.observation == "state":
            return race.features(index)
        frame = race.camera_image(index)
        if not self._frames:
            self._frames.extend([frame] * self.frame_stack)
        else:
            self._frames.append(frame)
        return np.concatenate(list(self._frames), axis=2)

    def __call__(self, race: RaceView, index: int) -> tuple[float, float]:
        return self.action_map(self.policy(self.observe(race, index)))


Bot = LaneBot | PolicyBot


def make_bot(bot: Any, action_map: Callable[[Any], tuple[float, float]] | None = None) -> Bot:
    """A bot from a preset value: a bot, a LaneBotConfig, a dict of LaneBotConfig fields,
    or a dict ``{"policy": callable, "observation": "state" | "camera", "frame_stack": k}``
    for a frozen policy (its actions decoded with ``action_map``)."""
    if isinstance(bot, LaneBot | PolicyBot):
        return bot
    if isinstance(bot, LaneBotConfig):
        return LaneBot(bot)
    if isinstance(bot, dict) and "policy" in bot:
        if action_map is None:
            raise RacingError("a policy bot needs the env's action map to decode its actions")
        extra = sorted(set(bot) - {"policy", "observation", "frame_stack"})
        if extra:
            raise RacingError(
                f"unknown policy-bot option(s) {extra}; valid: policy, observation, frame_stack"
            )
        return PolicyBot(
            bot["policy"],
            action_map,
            bot.get("observation", "state"),
            int(bot.get("frame_stack", 1)),
        )
    if isinstance(bot, dict):
        fields = dataclass_options(LaneBotConfig, bot, "bot")
        if "change_interval" in fields:
            fields["change_interval"] = tuple(fields["change_interval"])
        return LaneBot(LaneBotConfig(**fields))
    raise RacingError(
        f"a bot must be a LaneBot, PolicyBot, LaneBotConfig or dict, got {type(bot).__name__}"
    )
