"""``race export --deepracer`` and ``--onnx`` for discrete and continuous camera runs: the
exported graph gives the torch policy's actions, and ``import-deepracer`` reads the
folder back."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import onnxruntime as ort
import pytest

from racing.experiment.cli.main import main
from racing.experiment.config.presets import load_preset
from racing.experiment.io.deepracer_model import NETWORKS, preset_from_model
from racing.experiment.runs.run_dir import find_run
from tests.budgets import TINY_PPO, sets
from tests.experiment.episodes import recorded_episode

pytestmark = pytest.mark.slow

SHALLOW = "learner.cnn={channels=[32,64,64],kernels=[8,4,3],strides=[4,2,1],out_dim=512}"
CAMERA = ["env.observation=camera", "env.camera.width=64", "env.camera.height=48", SHALLOW]


def _train(out: Path, *extra: str) -> Path:
    argv = ["train", "--preset", "demo", "--out", str(out), "--no-progress"]
    assert main([*argv, *sets([*TINY_PPO, *CAMERA, *extra])]) == 0
    return out


@pytest.mark.parametrize("space", ["discrete", "continuous"])
def test_deepracer_folder_matches_the_policy_and_imports_back(
    tmp_path: Path, space: str, capsys: pytest.CaptureFixture[str]
) -> None:
    run = _train(tmp_path / space, f"env.action_space={space!r}".replace("'", '"'))
    folder = tmp_path / "model"
    assert main(["export", str(run), "--deepracer", str(folder)]) == 0
    assert "no TensorFlow model.pb" in capsys.readouterr().out
    assert sorted(p.name for p in folder.iterdir()) == [
        "README.md", "hyperparameters.json", "model.onnx", "model_metadata.json",
    ]  # fmt: skip
    meta = json.loads((folder / "model_metadata.json").read_text())
    assert set(meta) == {"action_space", "sensor", "neural_network", "training_algorithm",
                         "action_space_type", "version"}  # fmt: skip
    assert meta["action_space_type"] == space and meta["sensor"] == ["FRONT_FACING_CAMERA"]
    assert meta["neural_network"] == "DEEP_CONVOLUTIONAL_NETWORK_SHALLOW"
    assert meta["training_algorithm"] == "clipped_ppo"
    # The graph gives the torch policy's actions, frame by frame and as a batch.
    observations, actions, amap = recorded_episode(run, 20)
    frames = np.stack(observations)
    session = ort.InferenceSession(str(folder / "model.onnx"), providers=["CPUExecutionProvider"])
    outputs = session.run(None, {"camera": frames})
    commands = np.array([amap(a) for a in actions])
    if space == "discrete":
        index, command, probs = outputs
        assert [o.name for o in session.get_outputs()] == ["action", "command", "probabilities"]
        np.testing.assert_array_equal(index, np.array(actions, dtype=np.int64))
        np.testing.assert_allclose(probs.sum(-1), 1.0, atol=1e-5)
        table = [[a["steering_angle"], a["speed"]] for a in meta["action_space"]]
        assert [a["index"] for a in meta["action_space"]] == list(range(len(table)))
        np.testing.assert_allclose(np.array(table)[index], command, atol=1e-6)
    else:
        got, command = outputs
        np.testing.assert_allclose(got, np.stack(actions), atol=1e-5)
        assert meta["action_space"]["speed"] == {"low": 0.5, "high": 3.0}
    np.testing.assert_allclose(command, commands, atol=1e-4)
    # import-deepracer reads the folder back: the same env action space, camera, network
    # and PPO settings as the run.
    config = load_preset(find_run(run)[0])
    preset = preset_from_model(folder, track="oval")
    env, learner = preset["env"], preset["learner"]
    assert env["observation"] == "camera" and env["frame_stack"] == config["env"]["frame_stack"]
    if space == "discrete":
        assert env["action_space"] == [list(map(float, r)) for r in amap.table]
    else:
        assert env["action_space"] == "continuous" and env["speed_range"] == [0.5, 3.0]
        assert env["steering_range"] == [float(amap.low[0]), float(amap.high[0])]
    assert learner["cnn"] == NETWORKS["DEEP_CONVOLUTIONAL_NETWORK_SHALLOW"]
    for ours, theirs in (("lr", "lr"), ("gamma", "gamma"), ("ent_coef", "ent_coef")):
        assert learner[theirs] == pytest.approx(config["learner"][ours])
    assert learner["update_epochs"] == config["learner"]["update_epochs"]
    assert main(["import-deepracer", str(folder), "--track", "oval"]) == 0


def test_a_state_policy_is_no_deepracer_model(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = tmp_path / "state"
    argv = ["train", "--preset", "demo", "--out", str(run), "--no-progress"]
    assert main([*argv, *sets(TINY_PPO)]) == 0
    assert main(["export", str(run), "--deepracer", str(tmp_path / "m")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "camera" in err[0]
    assert not (tmp_path / "m").exists()
    assert main(["export", str(run)]) == 2
    assert "--onnx" in capsys.readouterr().err
