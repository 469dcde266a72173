"""Vehicle dynamics as pure functions: DeepRacer's command clipping and the drivetrain.

Nothing here touches PyBullet, so the model is testable alone (as f1tenth_gym keeps
its dynamic models): :class:`~racing.sim.world.World` calls :func:`drivetrain_step`
every physics sub-step, whether PyBullet integrates the bodies or the cars coast.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class CarConfig:
    """Physical size and limits of a car (DeepRacer defaults)."""

    length: float = 0.30
    width: float = 0.20
    height: float = 0.12
    wheelbase: float = 0.165
    mass: float = 1.5
    max_steering_deg: float = 30.0
    min_speed: float = 0.1
    max_speed: float = 4.0
    max_accel: float = 8.0  # m/s^2, how fast the speed follows its command
    steering_rate_deg: float = 360.0  # deg/s, servo speed


@dataclass
class CarState:
    """Kinematic state of one car after the latest step."""

    x: float
    y: float
    yaw: float  # radians
    speed: float  # forward speed, m/s
    steering_deg: float  # current wheel angle
    vx: float
    vy: float
    yaw_rate: float


def clip_action(steering_deg: float, speed: float, car: CarConfig) -> tuple[float, float]:
    """DeepRacer's clipping of a (steering angle, speed) command."""
    steer = min(max(float(steering_deg), -car.max_steering_deg), car.max_steering_deg)
    spd = min(max(float(speed), car.min_speed), car.max_speed)
    return steer, spd


def drivetrain_step(
    steer: float, speed: float, target: tuple[float, float], car: CarConfig, dt: float
) -> tuple[float, float, float]:
    """One sub-step of ``dt`` seconds: (steering deg, speed, yaw rate) after it.

    The steering servo and the speed follow the commanded ``target`` (steering deg,
    speed) at their rate limits (``car.steering_rate_deg``, ``car.max_accel``); the
    yaw rate is the kinematic bicycle's, ``v tan(delta) / wheelbase``.
    """
    max_dsteer = car.steering_rate_deg * dt
    max_dv = car.max_accel * dt
    steer += min(max(target[0] - steer, -max_dsteer), max_dsteer)
    speed += min(max(target[1] - speed, -max_dv), max_dv)
    return steer, speed, speed * math.tan(math.radians(steer)) / car.wheelbase
