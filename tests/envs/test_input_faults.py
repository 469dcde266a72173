"""Bad inputs to the envs are refused in one line with the env's own error type."""

from __future__ import annotations

import numpy as np
import pytest

from racing.envs.multicar_env import MultiCarRaceEnv
from racing.envs.race_env import RaceEnv
from racing.errors import RacingError
from racing.sensing.camera_config import CameraConfig


def _one_line(info: pytest.ExceptionInfo[RacingError]) -> str:
    assert "\n" not in str(info.value)
    return str(info.value)


@pytest.mark.parametrize("action", [[1, 2], float("nan"), 1.7, "abc"])
def test_bad_discrete_actions_are_refused(action: object) -> None:
    env = RaceEnv("oval", observation="state", action_space="discrete")
    env.reset(seed=0)
    with pytest.raises(RacingError, match="discrete action must be one whole number") as info:
        env.step(action)
    _one_line(info)
    env.step(np.int64(1))
    env.step(1.0)  # a whole number as a float is that index
    env.close()


@pytest.mark.parametrize("pose", ["abc", [np.nan, 0.0, 0.0], [1.0, 2.0]])
def test_bad_reset_poses_are_refused(pose: object) -> None:
    env = RaceEnv("oval", observation="state")
    with pytest.raises(RacingError, match=r'options\["poses"\] must be \(x, y, yaw\)') as info:
        env.reset(options={"poses": pose})
    _one_line(info)
    env.close()


def test_pettingzoo_step_needs_every_live_agents_action() -> None:
    env = MultiCarRaceEnv("oval", observation="state", num_cars=2)
    env.reset(seed=0)
    action = np.zeros(2, dtype=np.float32)
    for actions in ({}, {"car_0": action}):
        with pytest.raises(RacingError, match=r"missing \[.*'car_1'\]") as info:
            env.step(actions)
        _one_line(info)
    env.step({"car_0": action, "car_1": action})
    with pytest.raises(RacingError, match=r'options\["poses"\] must be 2 rows'):
        env.reset(options={"poses": [[0.0, 0.0, 0.0]]})
    env.close()


@pytest.mark.parametrize(
    ("options", "problem"),
    [
        ({"near": 5.0, "far": 1.0}, "0 < near < far"),
        ({"width": 10000, "height": 10000}, "8 to 1024 pixels"),
    ],
)
def test_bad_cameras_are_refused(options: dict[str, float], problem: str) -> None:
    with pytest.raises(RacingError, match=problem):
        CameraConfig(**options)  # type: ignore[arg-type]


@pytest.mark.parametrize("stack", [-2, 0, 1000])
def test_bad_frame_stacks_are_refused(stack: int) -> None:
    with pytest.raises(RacingError, match="frame_stack must be 1 to 16 frames") as info:
        RaceEnv("oval", frame_stack=stack)
    _one_line(info)


@pytest.mark.parametrize(
    ("obstacles", "problem"),
    [
        ({"placement": "explicit", "positions": [(0.0, "inner")]}, "from a car's start"),
        (
            {"placement": "explicit", "positions": [(40.0, "inner"), (40.1, "inner")]},
            "boxes 0 and 1 overlap",
        ),
        ({"count": 1, "size": (50.0, 50.0)}, "at most 2 m"),
        ({"count": 1, "size": (0.5, 1.9)}, "no room to pass"),
    ],
)
def test_boxes_that_crash_every_episode_are_refused(obstacles: dict, problem: str) -> None:
    with pytest.raises(RacingError, match=problem) as info:
        env = RaceEnv("oval", observation="state", obstacles=obstacles, random_start=False)
        env.reset(seed=0)
    _one_line(info)
