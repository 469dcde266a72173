"""DeepRacer model folders (model_metadata.json + hyperparameters.json) become presets."""

from __future__ import annotations

import json
import math
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pytest
import torch

from racing.experiment.cli.main import main
from racing.experiment.config.presets import load_preset
from racing.experiment.io.deepracer_model import NETWORKS, DeepRacerModelError, preset_from_model
from racing.sim.track import get_track
from tests.budgets import TINY_PPO, sets
from tests.paths import REPO

DATA = REPO / "tests" / "data"
DISCRETE = DATA / "deepracer_discrete"
CONTINUOUS = DATA / "deepracer_continuous_lidar"


def test_discrete_camera_model() -> None:
    preset = preset_from_model(DISCRETE)
    env, learner = preset["env"], preset["learner"]
    meta = json.loads((DISCRETE / "model_metadata.json").read_text())
    assert env["action_space"] == [[a["steering_angle"], a["speed"]] for a in meta["action_space"]]
    assert env["observation"] == "camera" and "lidar" not in env and "camera" not in env
    assert env["reward"] == "center_line" and env["frame_stack"] == 1
    assert learner["name"] == "ppo"
    assert (learner["lr"], learner["gamma"], learner["ent_coef"]) == (3e-4, 0.999, 0.01)
    assert learner["update_epochs"] == 10 and learner["value_loss"] == "huber"
    assert learner["cnn"]["channels"] == [32, 64, 64] and learner["cnn"]["strides"] == [4, 2, 1]
    # 20 episodes between trainings, each a lap of reInvent2019 at the mean speed (1.2 m/s).
    episode = math.ceil(get_track("reInvent2019_track").length / 1.2 * 15)
    rollout = learner["num_steps"] * learner["num_envs"]
    assert 20 * episode <= rollout < 20 * episode + learner["num_envs"]
    assert learner["num_minibatches"] == round(rollout / 64)
    assert preset["train"]["total_steps"] == 1000 * episode


def test_continuous_stereo_lidar_model_with_its_reward(tmp_path: Path) -> None:
    preset = preset_from_model(CONTINUOUS, track="oval")
    env, learner = preset["env"], preset["learner"]
    assert env["action_space"] == "continuous"
    assert env["steering_range"] == [-20.0, 20.0] and env["speed_range"] == [1.0, 3.0]
    assert env["observation"] == "camera_lidar" and env["lidar"] == {"output": "SECTOR_LIDAR"}
    assert env["camera"] == {"stereo": True} and env["frame_stack"] == 2 and env["track"] == "oval"
    assert Path(env["reward"]) == (CONTINUOUS / "reward_function.py").resolve()
    assert learner["value_loss"] == "mse" and learner["cnn"]["channels"] == [32, 32, 64, 64]
    assert learner["cnn"]["kernels"] == [5, 3, 3, 3] and learner["cnn"]["out_dim"] == 64
    # The index order of a discrete list is DeepRacer's "index", not the file order.
    shutil.copytree(DISCRETE, tmp_path / "m")
    meta = json.loads((DISCRETE / "model_metadata.json").read_text())
    meta["action_space"] = meta["action_space"][::-1]
    (tmp_path / "m" / "model_metadata.json").write_text(json.dumps(meta))
    assert preset_from_model(tmp_path / "m")["env"]["action_space"][0] == [-30.0, 0.8]


@pytest.mark.slow
def test_import_prints_a_preset_that_loads_and_trains(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["import-deepracer", str(CONTINUOUS), "--track", "oval"]) == 0
    text = capsys.readouterr().out
    assert text.startswith("# Imported from the DeepRacer model folder")
    tomllib.loads(text)
    my = tmp_path / "my.toml"
    my.write_text(text)
    config = load_preset(my)
    assert config["env"]["lidar"]["output"] == "SECTOR_LIDAR"
    assert config["learner"]["value_loss"] == "mse"
    # Trained directly: the discrete list drives PPO's categorical policy.
    out = tmp_path / "run"
    small = ["env.track=oval", "env.camera.width=64", "env.camera.height=48", *TINY_PPO]
    argv = ["train", "--deepracer-model", str(DISCRETE), "--out", str(out), "--no-progress"]
    assert main([*argv, *sets([*small, "learner.num_minibatches=2"])]) == 0
    saved = tomllib.loads((out / "config.toml").read_text())
    assert saved["env"]["action_space"][9] == [30.0, 1.6]
    assert saved["name"] == "deepracer_discrete"


@pytest.mark.parametrize(
    ("edit", "problem"),
    [
        (lambda m, h: m.pop("action_space"), "action_space must be a non-empty list"),
        (lambda m, h: m.update(training_algorithm="sac"), "training_algorithm = 'sac'"),
        (lambda m, h: m.update(sensor=["SONAR"]), "sensor 'SONAR'"),
        (lambda m, h: m.update(neural_network="RESNET"), "neural_network = 'RESNET'"),
        (lambda m, h: h.update(loss_type="l1"), "loss_type = 'l1'"),
        (lambda m, h: h.update(lr="fast"), "lr = 'fast' is not a number"),
        (lambda m, h: m["action_space"][0].pop("speed"), r"action_space\[0\] needs"),
    ],
)
def test_bad_model_files_say_file_and_key(tmp_path: Path, edit, problem: str) -> None:  # type: ignore[no-untyped-def]
    shutil.copytree(DISCRETE, tmp_path / "m")
    meta = json.loads((DISCRETE / "model_metadata.json").read_text())
    hyper = json.loads((DISCRETE / "hyperparameters.json").read_text())
    edit(meta, hyper)
    (tmp_path / "m" / "model_metadata.json").write_text(json.dumps(meta))
    (tmp_path / "m" / "hyperparameters.json").write_text(json.dumps(hyper))
    with pytest.raises(DeepRacerModelError, match=problem) as info:
        preset_from_model(tmp_path / "m")
    assert str(tmp_path / "m") in str(info.value) and "\n" not in str(info.value)


def test_missing_and_broken_files(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "m").mkdir()
    assert main(["import-deepracer", str(tmp_path / "m")]) == 2
    assert "model_metadata.json: file not found" in capsys.readouterr().err
    shutil.copy(DISCRETE / "model_metadata.json", tmp_path / "m")
    (tmp_path / "m" / "hyperparameters.json").write_text("{ not json")
    with pytest.raises(DeepRacerModelError, match=r"hyperparameters\.json: not valid JSON"):
        preset_from_model(tmp_path / "m")


@pytest.mark.parametrize("network", sorted(NETWORKS))
def test_every_deepracer_network_encodes_deepracers_camera_frame(network: str) -> None:
    """Each of DeepRacer's three networks builds on its 160x120 grayscale frame and gives
    its dense width; on 64x48 frames the deep one is refused in one line (too deep)."""
    from gymnasium import spaces

    from robust_marl.common.nets import CNNSpec, build_encoder
    from robust_marl.errors import ConfigError

    spec = CNNSpec.coerce(NETWORKS[network])
    for h, w in ((120, 160), (48, 64)):
        space = spaces.Box(0, 255, (h, w, 1), dtype=np.uint8)
        if network.endswith("_DEEP") and h == 48:
            with pytest.raises(ConfigError, match="too deep"):
                build_encoder(space, spec)
            continue
        out = build_encoder(space, spec)(torch.zeros(2, h, w, 1, dtype=torch.uint8))
        assert out.shape == (2, NETWORKS[network]["out_dim"])
