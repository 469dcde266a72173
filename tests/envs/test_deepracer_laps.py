"""A pure-pursuit car laps every one of DeepRacer's 127 tracks in the env, at DeepRacer's top speed."""

from __future__ import annotations

import numpy as np
import pytest

from racing import make_env
from racing.drivers.pure_pursuit import pure_pursuit
from racing.envs.race_env import RaceEnv
from racing.experiment.config.presets import load_preset
from racing.sim.dynamics import CarConfig
from racing.sim.track import deepracer_track_names
from tests.paths import DEEPRACER_ROUTES as ROUTES

NAMES = sorted(p.stem for p in ROUTES.glob("*.npy"))
SPEED = 4.0  # DeepRacer's maximum: the hardest pace for the follower, and the fewest steps


@pytest.mark.parametrize("name", NAMES)
def test_pure_pursuit_laps_the_deepracer_track(name: str) -> None:
    env = RaceEnv(name, observation="state", random_start=False, speed_range=(0.1, 4.0))
    # Loaded by its DeepRacer name, rows unchanged (waypoint indices are DeepRacer's).
    assert env.track.name == name and env.track.closed is (name != "Straight_track")
    np.testing.assert_array_equal(env.track.to_array(), np.load(ROUTES / f"{name}.npy"))
    env.reset(seed=0)
    info: dict = {}
    limit = int(2 * env.track.length / SPEED * 15) + 50
    for _ in range(limit):
        st = env.race.car_state(0)
        action = pure_pursuit(env.track, st.x, st.y, st.yaw, speed=SPEED)
        _, _, term, trunc, info = env.step(env.action_map.encode(*action))
        if term or trunc:
            break
    env.close()
    # DeepRacer's rule for a lap: completed without going off the track (at 4 m/s the
    # follower may clip a border with one wheel for a step, as on Tokyo's chicane).
    assert info["episode_status"] == "lap_complete"
    assert info["offtrack_count"] == 0
    assert info["completion_pct"] == pytest.approx(100.0)
    # No faster than top speed all the way; no slower than 10 % over it plus the start
    # from standing (the time lost reaching 4 m/s at the drivetrain's rate) and one step.
    ideal = env.track.length / SPEED
    start_loss = SPEED / (2 * CarConfig().max_accel)
    assert ideal - 1 / 15 <= info["lap_time"] <= 1.1 * ideal + start_loss + 1 / 15


def test_tracks_are_selected_by_deepracer_name() -> None:
    assert deepracer_track_names() == NAMES
    env = make_env(track="reInvent2019_track", observation="state")
    assert env.track.name == "reInvent2019_track"
    env.close()
    config = load_preset("demo", ["env.track=Tokyo_Training_track"])
    assert config["env"]["track"] == "Tokyo_Training_track"
    with pytest.raises(ValueError, match="did you mean 'Tokyo_Training_track'"):
        load_preset("demo", ["env.track=Tokyo_Training_trak"])
