"""Robust learner variants side by side: the paired differences come out with the right sign."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from experiments import robust_remedies as rr

MEASURES = ("nominal", "worst_fixed", "stepwise_worst")


def _job(run: Path, method: str, seed: int, value: float) -> None:
    """A result.json whose every measure is ``value`` for both agents."""
    row = {k: {"mean": value} for k in MEASURES}
    result = {"method": method, "seed": seed, "agents": {"agent_0": row, "agent_1": row}}
    (run / f"{method}_s{seed}").mkdir(parents=True)
    (run / f"{method}_s{seed}" / "result.json").write_text(json.dumps(result))


def test_variants_are_compared_with_maddpg_and_the_default_by_seed(tmp_path: Path) -> None:
    base, slow = tmp_path / "base", tmp_path / "slow"
    maddpg = [-10.0, -12.0, -11.0]
    for s, m in enumerate(maddpg):
        _job(base, "maddpg", s, m)
        _job(base, "robust", s, m - 4.0 - s)  # the default: 4, 5, 6 below MADDPG
        _job(slow, "robust", s, m - 1.0)  # a variant 1 below MADDPG on every seed
    runs = rr.parse_runs([f"default={base}", f"slow={slow}"])
    summary = rr.compare(rr.collect(runs, 3), list(runs), "default")
    assert summary["methods"]["maddpg"]["nominal"]["mean"] == pytest.approx(np.mean(maddpg))
    d = summary["minus_maddpg"]["default"]["stepwise_worst"]["diff"]
    assert d["mean"] == pytest.approx(-5.0) and d["ci95"] > 0
    # A constant difference is certain: p = 0; against the default it is +3, +4, +5.
    assert summary["minus_maddpg"]["slow"]["worst_fixed"]["diff"]["mean"] == pytest.approx(-1.0)
    assert summary["minus_maddpg"]["slow"]["worst_fixed"]["p"] == 0.0
    assert summary["minus_default"]["slow"]["nominal"]["diff"]["mean"] == pytest.approx(4.0)
    assert "default" not in summary["minus_default"]
    text = rr.table(summary, {"maddpg": "MADDPG"}, "default")
    assert "| slow | − default | +4.00 ±" in text and "| MADDPG | 3 | -11.00 ±" in text
    for bad, msg in (("slow", "LABEL=RUN_DIR"), (f"maddpg={base}", "other than maddpg"),
                     (f"x={tmp_path / 'none'}", "not a run directory")):  # fmt: skip
        with pytest.raises(SystemExit, match=msg):
            rr.parse_runs([bad])
