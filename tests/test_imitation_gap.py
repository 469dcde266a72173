"""experiments/imitation_gap.py: the student's error binned by how far the nearest box or car is."""

from __future__ import annotations

import numpy as np
import pytest

from experiments.imitation_gap import by_box_distance, by_car_gap


def test_errors_are_binned_by_the_nearest_boxs_distance_and_none() -> None:
    near = np.array([[-0.3, 0.5], [1.5, np.inf], [3.9, np.inf]])  # (steps, envs) metres
    error = np.array([[[0.1, 0.0], [0.3, 0.0]], [[0.5, 0.2], [0.0, 0.0]], [[0.9, 0.0], [0.2, 0.1]]])
    rows = {r["box_m"]: r for r in by_box_distance(near, error, horizon=4.0)}
    assert list(rows) == ["0-1", "1-2", "3-4", "none"]  # an empty bin (2-3) is left out
    # A box just behind the car's centre counts with the nearest bin.
    assert rows["0-1"]["share"] == pytest.approx(2 / 6, abs=1e-4)
    assert rows["0-1"]["student_error"] == pytest.approx([0.2, 0.0])
    assert rows["1-2"]["student_error"] == pytest.approx([0.5, 0.2])
    assert rows["none"]["share"] == pytest.approx(2 / 6, abs=1e-4)
    assert rows["none"]["student_error"] == pytest.approx([0.1, 0.05])
    assert sum(r["share"] for r in rows.values()) == pytest.approx(1.0, abs=1e-3)


def test_errors_are_binned_by_the_nearest_cars_gap_behind_ahead_and_none() -> None:
    near = np.array([[-0.7, 0.2], [2.5, np.inf]])  # (steps, envs) metres; < 0 alongside
    error = np.array([[[0.4, 0.1], [0.2, 0.0]], [[0.6, 0.0], [0.1, 0.1]]])
    rows = {r["car_m"]: r for r in by_car_gap(near, error)}
    assert list(rows) == ["behind", "0-1", "2-3", "none"]
    assert rows["behind"]["student_error"] == pytest.approx([0.4, 0.1])
    assert rows["2-3"]["share"] == pytest.approx(0.25, abs=1e-4)
    assert sum(r["share"] for r in rows.values()) == pytest.approx(1.0, abs=1e-3)
