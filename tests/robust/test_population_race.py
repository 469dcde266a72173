"""The held-out opponent population race (``python -m experiments.population_race``):
opponents outside the learner's uncertainty set, race starts of their own, the win
rule, and a tiny run end to end that resumes."""

from __future__ import annotations

import dataclasses
import json
from itertools import combinations
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest

from racing.rewards.terms import TERM_NAMES
from robust_marl.errors import ConfigError
from robust_marl.robust.experiments import job_dir, run_jobs, write_json


def tools() -> tuple[ModuleType, ModuleType]:
    from experiments import population_race, robust_experiment

    return population_race, robust_experiment


def tiny_arena_settings(rx: ModuleType, out: Path | str, **changes: Any) -> Any:
    s = rx.Settings(
        rx.read_preset(), steps=150, batch_size=32, hidden=32, learning_starts=50,
        episode_steps=30, eval_episodes=2, nature_episodes=1, nature_steps=5,
        eval_seed=123, log_every=50, out=str(out),
    )  # fmt: skip
    return dataclasses.replace(s, **changes)


def test_no_opponent_reward_lies_in_the_learners_uncertainty_set(tmp_path: Path) -> None:
    pr, rx = tools()
    hull = rx.hull(tiny_arena_settings(rx, tmp_path))
    assert len(pr.OPPONENTS) >= 3
    verdicts = pr.held_out(hull, pr.OPPONENTS)
    for name, v in verdicts.items():
        assert v == {"in_hull": False, "in_span": False}, name
    pr.check_held_out(hull, pr.OPPONENTS)
    # No two opponents are the same reward up to scale.
    vecs = {n: np.array([w.get(t, 0.0) for t in TERM_NAMES]) for n, w in pr.OPPONENTS.items()}
    for a, b in combinations(vecs, 2):
        cos = vecs[a] @ vecs[b] / np.linalg.norm(vecs[a]) / np.linalg.norm(vecs[b])
        assert cos < 0.99, (a, b)
    # The check does fail: a vertex, the mean of two vertices, twice a vertex.
    v = {n: dict(zip(TERM_NAMES, w.tolist(), strict=True)) for n, w in hull.points().items()}
    mid = {t: (v["progress_heavy"][t] + v["center_heavy"][t]) / 2 for t in TERM_NAMES}
    double = {t: 2 * x for t, x in v["collision_averse"].items()}
    inside = pr.held_out(hull, {"vertex": v["nominal"], "mid": mid, "double": double})
    assert inside["vertex"] == {"in_hull": True, "in_span": True}
    assert inside["mid"] == {"in_hull": True, "in_span": True}
    assert inside["double"] == {"in_hull": False, "in_span": True}
    with pytest.raises(ConfigError, match=r"\['double'\] lie in the learner's uncertainty"):
        pr.check_held_out(hull, {**pr.OPPONENTS, "double": double})


def test_race_seeds_are_disjoint_from_the_arenas_episodes(tmp_path: Path) -> None:
    pr, rx = tools()
    width = rx.SEED_RANGE_WIDTH
    for n_arena, n_race, seed in ((5, 20, 50_000), (width, width, 0), (2, 1, 7)):
        s = tiny_arena_settings(
            rx, tmp_path, eval_episodes=n_arena, nature_episodes=n_arena,
            select_episodes=n_arena, eval_seed=seed,
        )  # fmt: skip
        race = set(pr.race_seeds(s, n_race))
        assert len(race) == n_race
        for split in rx.SEED_OFFSETS:
            assert race.isdisjoint(rx.episode_seeds(s, split)), split
    with pytest.raises(ConfigError, match="--episodes must be in"):
        pr.race_seeds(s, width + 1)
    with pytest.raises(ConfigError, match="--episodes must be in"):
        pr.race_seeds(s, 0)
    # Opponent seeds never equal a learner seed (learner seeds are below the base).
    assert min(pr.opponent_seeds(3)) == pr.OPPONENT_SEED_BASE
    with pytest.raises(SystemExit, match=r"--seeds must be in \[1, 100\]"):
        pr.main(["--arena", str(tmp_path), "--seeds", "101"])
    with pytest.raises(SystemExit, match="--episodes must be >= 2"):
        pr.main(["--arena", str(tmp_path), "--episodes", "1"])


def test_the_win_rule() -> None:
    pr, _ = tools()

    def car(pct: float, time: float | None = None) -> dict[str, Any]:
        return {"completion_pct": pct, "lap_time": time}

    # Both finished: the faster race time wins, whatever the completion says.
    assert pr.race_outcome(car(100.0, 20.0), car(100.0, 21.5)) == 1.0
    assert pr.race_outcome(car(100.0, 22.0), car(100.0, 21.5)) == 0.0
    assert pr.race_outcome(car(100.0, 20.0), car(100.0, 20.0)) == 0.5
    # One finished: it wins, even against a car that drove as far.
    assert pr.race_outcome(car(100.0, 30.0), car(100.0)) == 1.0
    assert pr.race_outcome(car(99.0), car(100.0, 40.0)) == 0.0
    # Neither: the further completion wins; equal is a tie.
    assert pr.race_outcome(car(45.0), car(30.0)) == 1.0
    assert pr.race_outcome(car(10.0), car(30.0)) == 0.0
    assert pr.race_outcome(car(0.0), car(0.0)) == 0.5


def test_the_arena_settings_are_read_as_the_arena_run_wrote_them(tmp_path: Path) -> None:
    pr, rx = tools()
    s = tiny_arena_settings(rx, "elsewhere", select_every=40, eval_episodes=4)
    with pytest.raises(ConfigError, match=r"no settings\.json or results\.json"):
        pr.read_arena(tmp_path)
    # robust_experiment's results.json keeps the settings in its meta ...
    meta = {"settings": rx.settings_dict(s), "preset": s.preset, "load_average": [1, 1, 1]}
    write_json(tmp_path / "results.json", {"meta": meta, "runs": []})
    assert pr.read_arena(tmp_path) == dataclasses.replace(s, out=str(tmp_path))
    # ... and settings.json, written before any job, is read first.
    other = dataclasses.replace(s, episode_steps=77)
    write_json(
        tmp_path / "settings.json", {"settings": rx.settings_dict(other), "preset": s.preset}
    )
    assert pr.read_arena(tmp_path) == dataclasses.replace(other, out=str(tmp_path))
    assert rx.checkpoint_name(pr.read_arena(tmp_path)) == "best.pt"


@pytest.fixture(scope="module")
def arena_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny arena run: maddpg and robust at seeds 0 and 1, as robust_experiment leaves it."""
    _, rx = tools()
    out = tmp_path_factory.mktemp("arena")
    s = tiny_arena_settings(rx, out)
    write_json(out / "settings.json", {"settings": rx.settings_dict(s), "preset": s.preset})
    jobs = [(m, seed) for seed in (0, 1) for m in ("maddpg", "robust")]
    run_jobs(rx.train_job, jobs, s, out, 1, log=lambda _: None)
    return out


@pytest.mark.slow
def test_a_tiny_race_writes_its_tables_and_resumes(
    arena_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pr, rx = tools()
    out = tmp_path / "race"
    argv = ["--arena", str(arena_run), "--seeds", "2", "--opponents", "aggressive",
            "--episodes", "2", "--jobs", "1", "--out", str(out)]  # fmt: skip
    pr.main(argv)
    first = json.loads((out / "results.json").read_text())
    table = (out / "table.md").read_text()
    assert "## Opponent `aggressive`" in table and "## All opponents" in table
    assert "robust − maddpg (p)" in table and "win rate" in table
    assert f"| aggressive | {pr.OPPONENT_SEED_BASE} |" in table
    # Every race job: 2 episodes of the race seeds against opponent seed 100.
    arena = pr.read_arena(arena_run)
    seeds = pr.race_seeds(arena, 2)
    races = first["races"]
    assert sorted((r["learner"], r["seed"]) for r in races) == [
        ("maddpg", 0), ("maddpg", 1), ("robust", 0), ("robust", 1)
    ]  # fmt: skip
    for r in races:
        assert r["race_seeds"] == [seeds.start, seeds.stop - 1]
        assert [e["seed"] for e in r["episodes"]] == list(seeds)
        for e in r["episodes"]:
            assert e["opponent_seed"] == pr.OPPONENT_SEED_BASE
            assert e["win"] in (0.0, 0.5, 1.0)
            assert 0.0 <= e["completion_pct"] <= 100.0 and e["crashes"] >= 0
            # The env rewarded car 0 with the nominal weighting of its terms.
            assert e["return_nominal"] == pytest.approx(e["env_return"], abs=1e-6)
            assert 1 <= e["length"] <= arena.episode_steps
        for k in pr.LABELS:
            assert r["means"][k] == pytest.approx(np.mean([e[k] for e in r["episodes"]]))
    # The tables' numbers: mean over seeds of the jobs' means.
    summary = first["summary"]
    for method in ("maddpg", "robust"):
        mine = [r["means"]["win"] for r in races if r["learner"] == method]
        cell = summary["aggressive"]["methods"][method]["win"]
        assert cell["mean"] == pytest.approx(np.mean(mine)) and cell["n"] == 2
        assert summary["overall"]["methods"][method]["win"]["mean"] == pytest.approx(cell["mean"])
    assert set(summary["aggressive"]["paired"]) == {"maddpg"}
    assert first["meta"]["held_out"]["aggressive"] == {"in_hull": False, "in_span": False}
    # The opponent trained on its own reward, at its own seed, into its own job.
    opp_dir = job_dir(out / "opponents", "aggressive", pr.OPPONENT_SEED_BASE)
    ckpt = job_dir(opp_dir, "maddpg", pr.OPPONENT_SEED_BASE) / rx.checkpoint_name(arena)
    assert ckpt.is_file() and (opp_dir / "result.json").is_file()
    assert first["opponents"][0]["reward"] == pr.OPPONENTS["aggressive"]
    stamp = ckpt.stat().st_mtime_ns
    capsys.readouterr()
    # Run again: every job is reused, nothing trains or races again.
    pr.main(argv)
    log = capsys.readouterr().out
    assert "1 of 1 jobs already done" in log and "4 of 4 jobs already done" in log
    assert ckpt.stat().st_mtime_ns == stamp
    assert json.loads((out / "results.json").read_text())["races"] == races
    # A lost race job is raced again, to the same episodes (same seeds, same result).
    lost = job_dir(out / "race", "robust~aggressive", 1) / "result.json"
    before = json.loads(lost.read_text())
    lost.unlink()
    pr.main(argv)
    assert "3 of 4 jobs already done" in capsys.readouterr().out
    again = json.loads(lost.read_text())
    assert again["episodes"] == before["episodes"]
    # A learner seed the arena run lacks is refused before anything trains.
    with pytest.raises(SystemExit, match=r"missing learner checkpoint.*maddpg_s2"):
        pr.main([*argv[:2], "--seeds", "3", *argv[4:]])
