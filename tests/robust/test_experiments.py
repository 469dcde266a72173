"""Experiment machinery: jobs resume from their results, paired tests, mixed teams."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from robust_marl.robust.experiments import (
    MixedTeam,
    paired_test,
    run_jobs,
    summarise,
    summary_table,
)

calls: list[tuple[str, int]] = []


def fake_job(method: str, seed: int, settings: Any) -> dict[str, Any]:
    calls.append((method, seed))
    if settings.get("fail") == (method, seed):
        raise RuntimeError("killed")
    return {"value": seed + (1.0 if method == "robust" else 0.0), "seed": 999}


def test_run_jobs_resumes_a_half_finished_experiment(tmp_path: Path) -> None:
    jobs = [(m, s) for s in range(3) for m in ("maddpg", "robust")]
    calls.clear()
    with pytest.raises(RuntimeError):
        run_jobs(fake_job, jobs, {"fail": ("maddpg", 1)}, tmp_path, log=lambda _: None)
    assert calls == jobs[:3]
    calls.clear()
    results = run_jobs(fake_job, jobs, {}, tmp_path, log=lambda _: None)
    assert calls == jobs[2:]  # the two finished jobs are loaded, not run again
    assert [(r["method"], r["seed"]) for r in results] == jobs  # the job's seed wins
    s = summarise(results, ["maddpg", "robust"], ["value"], lambda r, k: r[k], "robust")
    assert s["methods"]["robust"]["value"]["mean"] == pytest.approx(2.0)
    assert s["paired"]["maddpg"]["value"]["diff"]["mean"] == pytest.approx(1.0)
    assert s["paired"]["maddpg"]["value"]["p"] == 0.0  # the same difference on every seed
    table = summary_table(s, {"value": "a value"}, {"robust": "robust"}, "robust")
    assert "| a value | 1.00 ± 2.48 | 2.00 ± 2.48 | 1.00 ± 0.00 (p=0.000) |" in table


def test_paired_test_detects_a_shift_that_unpaired_intervals_miss() -> None:
    base = np.array([0.0, 10.0, 20.0, 30.0, 40.0])
    out = paired_test(base + 1.0 + np.array([0.1, -0.1, 0.05, -0.05, 0.0]), base)
    assert out["p"] < 1e-4 and out["diff"]["mean"] == pytest.approx(1.0)
    assert paired_test(base, base + np.array([1.0, -1.0, 0.5, -0.5, 0.0]))["p"] > 0.5


class Const:
    def __init__(self, v: float) -> None:
        self.v = v

    def act(self, obs: dict[str, Any], explore: bool = False) -> dict[str, np.ndarray]:
        return {a: np.full(2, self.v) for a in obs}


def test_mixed_team_takes_each_agent_from_its_learner() -> None:
    team = MixedTeam({"a": Const(1.0), "b": Const(2.0), "c": Const(2.0)})
    out = team.act({"a": 0, "b": 0})
    assert out["a"][0] == 1.0 and out["b"][0] == 2.0 and set(out) == {"a", "b"}
