"""``race export RUN --onnx``: onnxruntime on the exported actor gives the torch actor's actions."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import pytest

from racing.experiment.cli.main import main
from racing.experiment.config.presets import load_preset
from racing.experiment.runs.env_factory import make_eval_env
from racing.experiment.runs.learner_factory import restore_learner
from racing.experiment.runs.run_dir import find_run
from tests.budgets import TINY_MADDPG, TINY_PPO, sets
from tests.experiment.episodes import recorded_episode

# Every test here trains a run to export.
pytestmark = pytest.mark.slow


def test_exported_ppo_actor_matches_torch_on_camera_and_state(tmp_path: Path) -> None:
    run = tmp_path / "camera_state"
    options = [
        *TINY_PPO,
        "env.observation=camera_state",
        "env.camera.width=64",
        "env.camera.height=48",
    ]
    argv = ["train", "--preset", "demo", "--out", str(run), "--no-progress"]
    assert main([*argv, *sets(options)]) == 0
    out = tmp_path / "actor.onnx"
    assert main(["export", str(run), "--onnx", str(out)]) == 0
    observations, actions, amap = recorded_episode(run, 25)
    session = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    assert [i.name for i in session.get_inputs()] == ["camera", "state"]
    assert session.get_inputs()[0].type == "tensor(uint8)"
    batch = {k: np.stack([o[k] for o in observations]) for k in ("camera", "state")}
    got_action, got_command = session.run(None, batch)
    want = np.stack([np.asarray(a, dtype=np.float32) for a in actions])
    assert want.std(axis=0).min() > 1e-3  # a real, varying policy, not a constant
    np.testing.assert_allclose(got_action, want, rtol=0, atol=1e-5)
    commands = np.array([amap(a) for a in want])
    np.testing.assert_allclose(got_command, commands, rtol=0, atol=1e-4)
    # One observation at a time gives the same (the batch axis is dynamic).
    one = session.run(None, {k: v[:1] for k, v in batch.items()})[0]
    np.testing.assert_allclose(one[0], want[0], atol=1e-5)
    meta = {p.key: p.value for p in onnx.load(str(out)).metadata_props}
    inputs = json.loads(meta["inputs"])
    assert inputs[0]["name"] == "camera" and "scaled to [0, 1] inside" in inputs[0]["meaning"]
    assert inputs[0]["shape"] == ["N", 48, 64, 1] and inputs[1]["dtype"] == "float32"
    assert json.loads(meta["state_features"])[0] and meta["observation"] == "camera_state"
    assert json.loads(meta["camera"])["width"] == 64
    assert json.loads(meta["command_high"])[1] == pytest.approx(3.0)


def test_exported_maddpg_actor_matches_torch(tmp_path: Path) -> None:
    run = tmp_path / "maddpg"
    argv = ["train", "--preset", "stage3_multicar_maddpg", "--out", str(run), "--no-progress"]
    assert main([*argv, *sets(TINY_MADDPG)]) == 0
    out = tmp_path / "actor.onnx"
    assert main(["export", str(run), "--onnx", str(out)]) == 0
    cfg_path, ckpt = find_run(run)
    config = load_preset(cfg_path)
    env = make_eval_env(config)
    learner = restore_learner(config, ckpt, env)
    obs, _ = env.reset(seed=0)
    session = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    for _ in range(20):
        want = learner.act(obs)
        got = session.run(None, {session.get_inputs()[0].name: obs["car_0"][None]})[0][0]
        np.testing.assert_allclose(got, want["car_0"], atol=1e-5)
        obs, *_ = env.step({a: want[a] for a in env.agents})
        if "car_0" not in env.agents:  # car_0's race is over (a crash ends it)
            obs, _ = env.reset()
    env.close()
    assert main(["export", str(run), "--onnx", str(out), "--agent", "car_9"]) == 2
