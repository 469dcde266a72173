"""The experiments' shared reporting: one number per seed, interval cells, tables."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from experiments.reporting import (
    cross_play_table,
    finished_results,
    interval_cell,
    per_seed,
    train_minutes,
)
from robust_marl.robust.experiments import job_dir

RESULT = {
    "agents": {
        "car_0": {
            "nominal": {"mean": 1.0},
            "points": {"wet": {"mean": -2.0}},
            "info": {"crash": 3},
        },
        "car_1": {"nominal": {"mean": 3.0}, "points": {"wet": {"mean": 4.0}}, "info": {"crash": 0}},
    }
}


def test_per_seed_is_the_mean_over_agents_of_the_named_measure() -> None:
    assert per_seed(RESULT, "nominal") == 2.0
    assert per_seed(RESULT, "points/wet") == 1.0
    assert per_seed(RESULT, "info/crash") == 1.5


def test_per_seed_reads_the_spread_over_episodes_with_the_std_prefix() -> None:
    spread = {
        "agents": {
            "car_0": {"nominal": {"mean": 1.0, "std": 0.5}, "points": {"wet": {"std": 2.0}}},
            "car_1": {"nominal": {"mean": 3.0, "std": 1.5}, "points": {"wet": {"std": 0.0}}},
        }
    }
    assert per_seed(spread, "std/nominal") == 1.0
    assert per_seed(spread, "std/points/wet") == 1.0
    # One episode (std None), a result stored without a spread, an info measure: refused.
    with pytest.raises(ValueError, match="no std"):
        per_seed({"agents": {"car_0": {"nominal": {"mean": 1.0, "std": None}}}}, "std/nominal")
    with pytest.raises(ValueError, match="no std"):
        per_seed(RESULT, "std/nominal")
    with pytest.raises(ValueError, match="no per-episode spread"):
        per_seed(RESULT, "std/info/crash")


def test_interval_cells_and_the_cross_play_table() -> None:
    assert interval_cell({"mean": 1.234, "ci95": 0.5}) == "1.23 ± 0.50"
    assert interval_cell({"mean": -1.0, "ci95": None}) == "-1.00 ± n/a"
    table = cross_play_table(
        {"a~b": {"nominal": {"mean": 1.0, "ci95": 0.1}}}, {"nominal": "nominal return"}
    )
    assert table.splitlines() == ["| team | nominal return |", "|---|---|", "| a~b | 1.00 ± 0.10 |"]


def test_finished_results_skip_unfinished_jobs_and_minutes_average_them(tmp_path: Path) -> None:
    for seed, secs in ((0, 60.0), (2, 180.0)):
        d = job_dir(tmp_path, "m", seed)
        d.mkdir(parents=True)
        (d / "result.json").write_text(json.dumps({"method": "m", "train_seconds": secs}))
    results = finished_results(tmp_path, [("m", 0), ("m", 1), ("m", 2)])
    assert [r["train_seconds"] for r in results] == [60.0, 180.0]
    assert train_minutes(results, ["m", "other"]) == {"m": pytest.approx(2.0)}
