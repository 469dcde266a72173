"""Tables and figures of the reward-noise grid."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from robust_marl.robust.noise_report import grid_table, plot_settings_curves
from robust_marl.robust.reward_noise import summarise_grid


def _run(algo: str, seed: int, score: float, cpu: float | None) -> dict[str, Any]:
    r: dict[str, Any] = {"scenario": "s", "lam": 1.0, "algo": algo, "seed": seed,
                         "clean": {"good": score}, "noisy": {"good": score},
                         "train_seconds": 120.0}  # fmt: skip
    if cpu is not None:
        r["train_cpu_seconds"] = cpu
    return r


def test_grid_table_reports_cpu_minutes_only_where_every_run_has_them() -> None:
    runs = [_run("maddpg", s, 1.0 + s, 60.0) for s in range(2)]
    runs += [_run("robust", 0, 2.0, 30.0), _run("robust", 1, 2.5, None)]
    rows = {line.split(" | ")[1]: line for line in grid_table(summarise_grid(runs)).splitlines()
            if line.startswith("| 1 |")}  # fmt: skip
    # train min, then train CPU min, are the last two columns.
    assert rows["MADDPG"].endswith("| 2.00 ± 0.00 | 1.00 ± 0.00 |")
    assert rows["R-MADDPG"].endswith("| 2.00 ± 0.00 | - |")


def test_plot_settings_curves_writes_a_figure(tmp_path: Path) -> None:
    curve = [{"step": 1000 * k, "good": -20.0 + k} for k in range(1, 4)]
    runs = {
        "with cpu": {"curve": curve, "train_cpu_seconds": 30.0, "env_steps": 3000},
        "wall only": {"curve": curve, "env_steps": 3000},
    }
    path = tmp_path / "curves.png"
    plot_settings_curves(runs, path)
    assert path.stat().st_size > 1000
