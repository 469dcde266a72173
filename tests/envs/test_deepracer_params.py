"""The params a DeepRacer reward file receives: when it is called and what the keys hold."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from racing.envs.race_env import RaceEnv

# A reward file written the way DeepRacer's widely shared racing-line rewards are: it
# keeps state between calls in a module-level object, takes the episode's first
# waypoint when ``steps == 1`` and compares against it on every later call. Called at
# steps = 0 it would compare an int with None and raise TypeError.
STATEFUL_REWARD = """
class _Lap:
    def __init__(self):
        self.first_index = None

    def __call__(self, params):
        closest = params["closest_waypoints"][1]
        if params["steps"] == 1:
            self.first_index = closest
        behind = closest < self.first_index  # TypeError if steps == 1 was never seen
        return 1.0 if not behind else 0.5


_lap = _Lap()


def reward_function(params):
    return float(_lap(params))
"""


def test_first_reward_call_is_at_steps_1_as_in_deepracer(tmp_path: Path) -> None:
    src = tmp_path / "racing_line.py"
    src.write_text(STATEFUL_REWARD)
    env = RaceEnv("reInvent2019_track", observation="state", reward=str(src))
    for episode in range(2):
        env.reset(seed=episode)
        for _ in range(5):
            _, reward, term, trunc, _ = env.step(env.action_map.encode(0.0, 1.0))
            assert reward in (1.0, 0.5)
            assert not (term or trunc)
    env.close()


def test_reward_function_sees_steps_from_1() -> None:
    seen: list[int] = []

    def record(params: dict) -> float:
        seen.append(params["steps"])
        return 1.0

    env = RaceEnv("oval", observation="state", reward=record, random_start=False)
    _, info = env.reset(seed=0)
    assert seen == [] and info["params"]["steps"] == 0  # the start is not judged
    for _ in range(3):
        env.step(env.action_map.encode(0.0, 1.0))
    env.reset(seed=1)
    env.step(env.action_map.encode(0.0, 1.0))
    assert seen == [1, 2, 3, 1]
    env.close()


@pytest.mark.parametrize("steps", [1, 7])
def test_sim_time_is_the_simulated_seconds_of_the_episode(steps: int) -> None:
    env = RaceEnv("oval", observation="state", random_start=False, control_hz=15.0)
    _, info = env.reset(seed=0)
    assert isinstance(info["params"]["sim_time"], float) and info["params"]["sim_time"] == 0.0
    for _ in range(steps):
        _, _, _, _, info = env.step(env.action_map.encode(0.0, 1.0))
    assert info["params"]["sim_time"] == pytest.approx(steps / 15.0)
    env.close()


def test_no_objects_give_deepracers_defaults() -> None:
    env = RaceEnv("oval", observation="state")
    _, info = env.reset(seed=0)
    _, _, _, _, info = env.step(env.action_map.encode(0.0, 1.0))
    p = info["params"]
    assert p["closest_objects"] == [0, 0]
    assert p["objects_location"] == [] and p["object_in_camera"] is False
    env.close()


def test_a_car_that_left_the_race_stays_in_the_others_objects_lists() -> None:
    from racing.envs.multicar_env import MultiCarRaceEnv

    def head_to_head(params: dict) -> float:
        # Indexes the objects lists by closest_objects, as head-to-head rewards do.
        ahead = params["closest_objects"][1]
        ox, oy = params["objects_location"][ahead]
        return 1.0 + 0.0 * params["objects_speed"][ahead] * (ox + oy)

    env = MultiCarRaceEnv("reInvent2019_track", observation="state", reward=head_to_head)
    env.reset(seed=0)
    # car_0 drives straight off at the first bend; car_1 circles on the road.
    straight, circle = env.action_map.encode(0.0, 1.0), env.action_map.encode(30.0, 2.0)
    left_at = None
    for t in range(120):
        actions = {a: (straight if a == "car_0" else circle) for a in env.agents}
        _, rewards, terms, _, infos = env.step(actions)
        if terms.get("car_0"):
            left_at = t
            exit_xy = (infos["car_0"]["params"]["x"], infos["car_0"]["params"]["y"])
        if left_at is not None and t >= left_at + 3:
            break
    assert left_at is not None and env.agents == ["car_1"]
    p = infos["car_1"]["params"]
    assert rewards["car_1"] == 1.0
    assert len(p["objects_location"]) == 1 and p["objects_speed"] == [0.0]
    assert p["objects_location"][0] == pytest.approx(exit_xy)
    assert p["other_cars"] == []  # the race keys list the cars still racing
    env.close()


SHAPELY_REWARD = """
from shapely.geometry import LineString, Point


def reward_function(params):
    # The road as a buffer of half the track width around the centre line.
    road = LineString(params["waypoints"]).buffer(params["track_width"] / 2)
    return 1.0 if road.contains(Point(params["x"], params["y"])) else 1e-3
"""


def test_a_reward_file_may_use_shapely(tmp_path: Path) -> None:
    src = tmp_path / "shapely_reward.py"
    src.write_text(SHAPELY_REWARD)
    env = RaceEnv("oval", observation="state", reward=str(src), random_start=False)
    rewards = []
    for lateral in (0.0, 2.0):  # on the centre line; 2 m off it, beyond the border
        x, y, yaw = env.track.pose_at(np.array([1.0]), np.array([lateral]))
        env.reset(seed=0, options={"poses": [float(x[0]), float(y[0]), float(yaw[0])]})
        _, reward, _, _, info = env.step(env.action_map.encode(0.0, 0.5))
        rewards.append(reward)
        assert info["params"]["is_offtrack"] is (lateral > 0)
    assert rewards == [1.0, 1e-3]
    env.close()
