"""The arena experiment's evaluation episodes: whose seeds they take, where they start.

A deterministic policy in a race without noise drives the same trajectory from the
same start, so the episodes only differ (and validation only measures something the
test does not) when the starts differ: random poses drawn from disjoint seed ranges.
"""

from __future__ import annotations

import argparse
import dataclasses
from itertools import combinations
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

from experiments import multi_seed
from racing import make_env
from robust_marl.errors import ConfigError


def load_tool() -> ModuleType:
    from experiments import robust_experiment

    return robust_experiment


def tiny_settings(rx: ModuleType, tmp_path: Path, **changes: Any) -> Any:
    s = rx.Settings(
        rx.read_preset(), steps=100, batch_size=32, hidden=32, learning_starts=50,
        episode_steps=30, eval_episodes=3, nature_episodes=0, nature_steps=10,
        eval_seed=123, log_every=50, out=str(tmp_path), select_episodes=3,
    )  # fmt: skip
    return dataclasses.replace(s, **changes)


def test_test_validation_and_nature_seeds_are_disjoint(tmp_path: Path) -> None:
    rx = load_tool()
    p = argparse.ArgumentParser()
    multi_seed.add_job_arguments(p, jobs=1, eval_episodes=5, eval_seed=50_000)
    defaults = p.parse_args([])
    width = rx.SEED_RANGE_WIDTH
    for n_test, n_nature, n_val, seed in (
        (defaults.eval_episodes, defaults.nature_episodes, 3, defaults.eval_seed),
        (width, width, width, 0),
        (2, 0, 1, 7),
    ):
        s = tiny_settings(
            rx, tmp_path, eval_episodes=n_test, nature_episodes=n_nature,
            select_episodes=n_val, eval_seed=seed,
        )  # fmt: skip
        seeds = {split: set(rx.episode_seeds(s, split)) for split in rx.SEED_OFFSETS}
        assert len(seeds["test"]) == n_test and len(seeds["validation"]) == n_val
        assert len(seeds["nature"]) == n_nature
        for a, b in combinations(seeds, 2):
            assert seeds[a].isdisjoint(seeds[b]), (a, b)
        ranges = rx.seed_ranges(s)
        assert ranges["test"] == [seed, seed + n_test - 1]
    # More episodes than a range holds would run into the next split's seeds.
    s = tiny_settings(rx, tmp_path, select_episodes=width + 1)
    with pytest.raises(ConfigError, match="validation episodes must be in"):
        rx.episode_seeds(s, "validation")
    with pytest.raises(ConfigError, match="episode split must be one of"):
        rx.episode_seeds(s, "training")


def test_random_starts_make_the_episodes_of_a_deterministic_policy_differ(
    tmp_path: Path,
) -> None:
    rx = load_tool()
    s = tiny_settings(rx, tmp_path)
    env = make_env("multicar", **rx.env_options(s))
    policy = rx.build_learner("maddpg", env, 0, s)
    env.close()
    test = rx.evaluate(policy, s, 0, None, nature=False)
    assert test["seed"] == rx.episode_seeds(s, "test").start and test["episodes"] == 3
    spread = rx.episode_spread(test, rx.return_measures(s, nature=False))
    for row in test["agents"].values():
        assert row["nominal"]["std"] > 1e-3 and row["nominal"]["ci95"] > 0
    assert spread["nominal"] > 1e-3 and spread["worst_fixed"] > 1e-3
    # Same seeds, same episodes: the spread is over starts, not run-to-run noise.
    assert rx.evaluate(policy, s, 0, None, nature=False) == test
    # Validation plays other starts, so its score is not the test score.
    val = rx.evaluate(policy, s, 0, None, nature=False, split="validation")
    assert rx.per_seed(val, "nominal") != rx.per_seed(test, "nominal")
    # From the fixed grid every episode is one trajectory: no spread at all, and
    # "validation on other seeds" scores exactly the test episodes.
    grid = dataclasses.replace(s, random_start=False)
    fixed = rx.evaluate(policy, grid, 0, None, nature=False)
    for row in fixed["agents"].values():
        assert row["nominal"]["std"] == pytest.approx(0.0, abs=1e-9)
    fixed_val = rx.evaluate(policy, grid, 0, None, nature=False, split="validation")
    assert rx.per_seed(fixed_val, "nominal") == pytest.approx(rx.per_seed(fixed, "nominal"))
