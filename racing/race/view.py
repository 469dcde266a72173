"""A read-only view of a race: what drivers, renderers and wrappers may look at.

Bots, the video renderer and API wrappers used to reach into the race core
(``core.trackers[i]``, ``core.world``), which tied every one of them to the
core's internals and made the drivers and the core import each other. A
:class:`RaceView` answers the questions they ask and nothing else; the core
hands one out (:attr:`~racing.race.core.RaceCore.view`) and drivers receive it
every step. :class:`Driver` is the interface the core calls for cars it drives
itself, so the core never imports a concrete driver. The view reads the core
through :class:`RaceSource`, the part of the core it needs, so this module does
not import the core (the core imports it to hand views out).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from racing.sim.dynamics import CarConfig, CarState
    from racing.sim.track import PointProjection, Track
    from racing.sim.world import World, WorldConfig


class CarProgress(Protocol):
    """What the view reads of one car's tracker."""

    @property
    def active(self) -> bool: ...

    @property
    def steps(self) -> int: ...


class RaceSettings(Protocol):
    """What the view reads of the race's configuration."""

    @property
    def num_cars(self) -> int: ...

    @property
    def world(self) -> WorldConfig: ...


class RaceSource(Protocol):
    """The part of :class:`~racing.race.core.RaceCore` a :class:`RaceView` reads."""

    @property
    def track(self) -> Track: ...

    @property
    def config(self) -> RaceSettings: ...

    @property
    def world(self) -> World: ...

    @property
    def trackers(self) -> Sequence[CarProgress]: ...

    @property
    def params(self) -> Sequence[dict[str, Any]]: ...

    def projection(self, index: int) -> PointProjection: ...

    def race_position(self, index: int) -> int: ...

    def features(self, index: int) -> NDArray[np.float32]: ...

    def camera_image(self, index: int) -> NDArray[np.uint8]: ...

    def metrics(self, index: int) -> dict[str, Any]: ...


class RaceView:
    """Read-only access to one race (wraps a :class:`~racing.race.core.RaceCore`)."""

    __slots__ = ("_core",)

    def __init__(self, core: RaceSource) -> None:
        self._core = core

    @property
    def track(self) -> Track:
        """The track being raced."""
        return self._core.track

    @property
    def num_cars(self) -> int:
        """Every car in the race: learners, then bots."""
        return self._core.config.num_cars

    @property
    def car_spec(self) -> CarConfig:
        """Size and limits of the cars."""
        return self._core.config.world.car

    @property
    def control_hz(self) -> float:
        """Control steps per simulated second."""
        return self._core.config.world.control_hz

    @property
    def world(self) -> World:
        """The PyBullet world, for renderers that draw it (do not step or move it)."""
        return self._core.world

    @property
    def started(self) -> bool:
        """Whether the race has been reset at least once."""
        return bool(self._core.trackers)

    def car_state(self, index: int) -> CarState:
        """Pose and velocity of a car after the latest step."""
        return self._core.world.car_state(index)

    def projection(self, index: int) -> PointProjection:
        """A car's position projected onto the track (distance along it, lateral offset)."""
        return self._core.projection(index)

    def active(self, index: int) -> bool:
        """Whether a car is still racing (not finished, crashed out or parked)."""
        return self._core.trackers[index].active

    def steps(self, index: int) -> int:
        """Control steps a car has driven this episode."""
        return self._core.trackers[index].steps

    def race_position(self, index: int) -> int:
        """1-based position in the race (1 = leading)."""
        return self._core.race_position(index)

    def params(self, index: int) -> dict[str, Any]:
        """The DeepRacer params dict of a car after the latest step."""
        return self._core.params[index]

    def features(self, index: int) -> NDArray[np.float32]:
        """The privileged feature vector of a car."""
        return self._core.features(index)

    def camera_image(self, index: int) -> NDArray[np.uint8]:
        """A car's own camera frame (needs a race with a camera)."""
        return self._core.camera_image(index)

    def metrics(self, index: int) -> dict[str, Any]:
        """A car's episode metrics so far (completion %, lap time, crashes, ...)."""
        return self._core.metrics(index)


class Driver(Protocol):
    """A controller the race drives a car with (a lane bot, a frozen policy, ...)."""

    def reset(self, rng: np.random.Generator, control_hz: float = 15.0) -> None:
        """Start a new episode (draw any randomness from ``rng``)."""

    def __call__(self, race: RaceView, index: int) -> tuple[float, float]:
        """The (steering deg, speed m/s) command for car ``index`` this step."""
