"""The arena experiment's checkpoint selection (``python -m experiments.robust_experiment --select-every``)."""

from __future__ import annotations

import argparse
from pathlib import Path
from types import ModuleType

import pytest

from racing import make_env
from racing.experiment.config.presets import load_preset
from robust_marl.algos.maddpg import MADDPG


def load_tool() -> ModuleType:
    from experiments import robust_experiment

    return robust_experiment


def test_each_method_is_chosen_by_its_own_objective() -> None:
    rx = load_tool()
    assert rx.selection_metric("maddpg") == "nominal"
    assert rx.selection_metric("robust") == "worst_fixed"
    assert rx.selection_metric("arena_center_heavy") == "points/center_heavy"


@pytest.mark.slow
def test_the_scored_checkpoint_is_the_best_validated_one(tmp_path: Path) -> None:
    rx = load_tool()
    s = rx.Settings(
        rx.read_preset(), steps=450, batch_size=32, hidden=32, learning_starts=100,
        episode_steps=40, eval_episodes=1, nature_episodes=1, nature_steps=10,
        eval_seed=123, log_every=150, out=str(tmp_path), select_every=150, select_episodes=2,
    )  # fmt: skip
    result = rx.train_job("maddpg", 0, s)
    sel = result["selection"]
    history = sel["history"]
    assert [h["step"] for h in history] == [150, 300, 450]
    scores = [h["score"] for h in history]
    best = max(scores)
    # The best score, the later one of a tie.
    assert sel["best_score"] == best
    assert sel["best_step"] == max(h["step"] for h in history if h["score"] == best)
    # best.pt is the policy that scored it: validating it again gives the same score.
    job = rx.job_dir(s.out, "maddpg", 0)
    env = make_env("multicar", **rx.env_options(s))
    chosen = MADDPG.from_checkpoint(job / "best.pt", env)
    env.close()
    assert chosen.global_step == sel["best_step"]
    again = rx.evaluate(chosen, s, 0, None, nature=False, split="validation")
    assert rx.per_seed(again, "nominal") == pytest.approx(best, abs=1e-9)
    assert sel["seeds"] == rx.seed_ranges(s)["validation"]
    assert all(h["std"] is not None and h["std"] >= 0 for h in history)
    # And it is the checkpoint the job was scored with, not the last one.
    scored = rx.evaluate(chosen, s, 0, None, nature=False)
    assert scored["agents"]["car_0"]["nominal"] == result["agents"]["car_0"]["nominal"]


def load_student_tool() -> ModuleType:
    from experiments import arena_camera_students

    return arena_camera_students


@pytest.mark.slow
def test_a_camera_student_of_an_arena_job_is_scored_in_every_arena(tmp_path: Path) -> None:
    rx = load_tool()
    tool = load_student_tool()
    s = rx.Settings(
        rx.read_preset(), steps=300, batch_size=32, hidden=32, learning_starts=100,
        episode_steps=40, eval_episodes=1, nature_episodes=0, nature_steps=10,
        eval_seed=123, log_every=150, out=str(tmp_path / "exp"),
    )  # fmt: skip
    rx.train_job("arena_center_heavy", 0, s)
    args = argparse.Namespace(steps=128, iterations=1, updates_per_sample=1, distill_batch_size=32)
    r = tool.student_job(rx, s, "arena_center_heavy", 0, args, tmp_path / "students")
    # The teacher's config.toml is the job's race: its arena's reward, its episode length.
    job = rx.job_dir(s.out, "arena_center_heavy", 0)
    teacher = load_preset(job / "config.toml")
    assert teacher["env"]["reward"] == rx.arenas(s)["center_heavy"]
    assert teacher["env"]["max_steps"] == 40 and teacher["env"]["observation"] == "state"
    # The student drove from the camera and was scored like the state policies.
    student = load_preset(tmp_path / "students" / "arena_center_heavy_s0" / "config.toml")
    assert student["env"]["observation"] == "camera"
    for agent in ("car_0", "car_1"):
        row = r["agents"][agent]
        assert set(row["points"]) == {*rx.arenas(s), "nominal"}
        assert row["worst_fixed"]["mean"] <= min(p["mean"] for p in row["points"].values()) + 1e-9
