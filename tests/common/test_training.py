"""The training loop and its callbacks."""

import json
from pathlib import Path

import pytest

from robust_marl.algos.maddpg import MADDPG, MADDPGConfig
from robust_marl.algos.ppo import PPO, PPOConfig, make_vector_env
from robust_marl.common.episodes import evaluator
from robust_marl.common.toy_envs import MeetAtTargetEnv, ReachTargetEnv
from robust_marl.common.training import (
    Callback,
    CheckpointCallback,
    EvalCallback,
    MetricsLogger,
    StepReport,
    TrainContext,
    crossed,
    train,
)


def test_crossed() -> None:
    assert crossed(99, 100, 100) and crossed(90, 130, 100) and not crossed(100, 199, 100)
    assert not crossed(0, 10, 0)


def test_logger_rows_are_namespaced_and_written(tmp_path: Path) -> None:
    env = MeetAtTargetEnv()
    learner = MADDPG.from_env(env, MADDPGConfig(batch_size=16, learning_starts=150, train_every=5))
    log = MetricsLogger(every=100, path=tmp_path / "m.jsonl")
    seen: list[dict] = []
    log.sink = seen.append
    train(learner, env, 300, callbacks=[log], progress=True)
    steps = [r["global_step"] for r in log.rows]
    assert steps == [100.0, 200.0, 300.0]
    assert log.rows[0]["charts/episodic_length"] == 10.0
    assert "losses/critic/agent_0" not in log.rows[0]  # no updates before learning_starts
    assert "losses/critic/agent_0" in log.rows[2] and "losses/actor/agent_1" in log.rows[2]
    assert "charts/episodic_return/agent_0" in log.rows[2]
    lines = [json.loads(x) for x in (tmp_path / "m.jsonl").read_text().splitlines()]
    assert lines == log.rows == seen


def test_eval_can_stop_training_and_checkpoints_are_written(tmp_path: Path) -> None:
    env = make_vector_env([ReachTargetEnv] * 2)
    learner = PPO.from_env(env, PPOConfig(num_steps=16, update_epochs=1, num_minibatches=2))
    calls: list[int] = []

    def evaluate(lrn: PPO) -> dict[str, float]:
        calls.append(lrn.global_step)
        return {"step": float(lrn.global_step)}

    ev = EvalCallback(evaluate, every=64, stop_when=lambda r: r["eval/step"] >= 128)
    ck = CheckpointCallback(tmp_path / "ck.pt", every=96)
    result = train(learner, env, 10_000, callbacks=[ev, ck])
    assert result.stopped_early and result.global_step == 128
    assert calls == [64, 128]
    assert ck.saved_at == [96, 128]
    assert result.last["eval/step"] == 128.0
    assert PPO.from_checkpoint(tmp_path / "ck.pt", env).global_step == 128


def test_evaluator_runs_deterministic_episodes() -> None:
    env = MeetAtTargetEnv()
    learner = MADDPG.from_env(env)
    ev = evaluator(MeetAtTargetEnv(), episodes=3, seed=5, parallel=True)
    a, b = ev(learner), ev(learner)
    assert a == b and a["length"] == 10.0 and set(a) >= {"return", "return/agent_0"}


def test_callback_order_and_budget() -> None:
    events: list[str] = []

    class Recorder(Callback):
        def on_start(self, ctx: TrainContext) -> None:
            events.append(f"start@{ctx.step}")

        def on_report(self, ctx: TrainContext, report: StepReport) -> None:
            events.append("r")

        def on_end(self, ctx: TrainContext) -> None:
            events.append(f"end@{ctx.step}")

    env = MeetAtTargetEnv()
    learner = MADDPG.from_env(env, MADDPGConfig(learning_starts=10_000))
    train(learner, env, 5, callbacks=[Recorder()])
    assert events == ["start@0", "r", "r", "r", "r", "r", "end@5"]
    with pytest.raises(ValueError, match="total_steps"):
        train(learner, env, -1)


class ProgressRecorder(Callback):
    """Every progress and report call, in order."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, int, int, int]] = []

    def on_progress(self, ctx: TrainContext, phase: str, done: int, total: int) -> None:
        self.calls.append((phase, done, total, ctx.step))

    def on_report(self, ctx: TrainContext, report: StepReport) -> None:
        self.calls.append(("report", report.steps, 0, ctx.step))


def test_a_ppo_advance_reports_progress_before_its_report() -> None:
    """Collection every 8 vector steps (x 2 envs), then each update epoch, then the report;
    the rollout is counted in ``ctx.step`` once complete."""
    env = make_vector_env([ReachTargetEnv] * 2)
    learner = PPO.from_env(env, PPOConfig(num_steps=20, update_epochs=3, num_minibatches=2))
    rec = ProgressRecorder()
    train(learner, env, 80, callbacks=[rec])
    first = [
        ("collect", 16, 40, 0), ("collect", 32, 40, 0), ("collect", 40, 40, 0),
        ("update", 1, 3, 40), ("update", 2, 3, 40), ("update", 3, 3, 40), ("report", 40, 0, 40),
    ]  # fmt: skip
    assert rec.calls[:7] == first
    assert [c[0] for c in rec.calls[7:]] == [c[0] for c in first]
    assert getattr(learner, "progress_sink", None) is None  # the hook is taken back


def test_maddpg_reports_each_update_of_a_round() -> None:
    env = MeetAtTargetEnv()
    cfg = MADDPGConfig(batch_size=8, learning_starts=10, train_every=5, updates_per_round=2)
    learner = MADDPG.from_env(env, cfg)
    rec = ProgressRecorder()
    train(learner, env, 15, callbacks=[rec])
    updates = [c for c in rec.calls if c[0] == "update"]
    expected = [("update", 1, 2, 10), ("update", 2, 2, 10), ("update", 1, 2, 15)]
    assert updates == [*expected, ("update", 2, 2, 15)]
    assert rec.calls.index(("update", 2, 2, 10)) + 1 == rec.calls.index(("report", 1, 0, 10))
