"""experiments/winnable_starts.py: the lap time that wins a stage 2 race from a random start."""

from __future__ import annotations

import pytest

from experiments.winnable_starts import needed_lap_times
from racing.errors import RacingError
from racing.experiment.config.presets import load_preset


def test_the_lap_to_win_is_the_tightest_bots_bound_and_leads_lie_within_half_a_lap() -> None:
    config = load_preset("stage2_camera_teacher", [])
    rows = needed_lap_times(config, seed=40000, episodes=4)
    assert [r["seed"] for r in rows] == [40000, 40001, 40002, 40003]
    length = 17.794  # reInvent 2018's centre line, metres
    speeds = [b["speed"] for b in config["env"]["bots"]]
    for r in rows:
        assert len(r["leads_m"]) == len(speeds)
        assert all(-length / 2 - 1e-3 <= lead < length / 2 + 1e-3 for lead in r["leads_m"])
        bounds = [(length - lead) / v for lead, v in zip(r["leads_m"], speeds, strict=True)]
        assert r["lap_to_win_s"] == pytest.approx(min(bounds), abs=1e-2)
    # Random starts differ from seed to seed; the same seed gives the same start.
    assert len({tuple(r["leads_m"]) for r in rows}) == 4
    assert needed_lap_times(config, seed=40001, episodes=1)[0] == rows[1]


def test_a_race_without_bots_is_refused_in_one_line() -> None:
    with pytest.raises(RacingError, match="stage 2 question"):
        needed_lap_times(load_preset("stage1_camera_teacher", []), seed=0, episodes=1)
