"""Checkpoints written by earlier versions of the learners still load and act alike.

``tests/data/checkpoints`` holds tiny version 1 files of every learner kind
(made by its ``make_checkpoints.py`` with the code of that time) and the
actions they gave; here the current code loads each and must give the same
actions, bit for bit. Then the learner, saved again, writes the current layout.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

from robust_marl.algos.base import Learner
from robust_marl.algos.maddpg import MADDPG
from robust_marl.algos.mappo import MAPPO
from robust_marl.algos.ppo import PPO, make_vector_env
from robust_marl.common.checkpoint import STATE_KEYS, VERSION, load_checkpoint
from robust_marl.common.toy_envs import DotEnv, MeetAtTargetEnv, ReachTargetEnv
from robust_marl.robust.learner import RobustMADDPG
from tests.robust.games import TwoWeightingGame

DATA = Path(__file__).resolve().parents[1] / "data" / "checkpoints"
EXPECTED: dict[str, Any] = json.loads((DATA / "expected.json").read_text())
FILES = sorted(k for k in EXPECTED if k.endswith(".pt"))


CLASSES: dict[str, type[Learner]] = {
    "ppo_state.pt": PPO,
    "ppo_camera.pt": PPO,
    "mappo.pt": MAPPO,
    "maddpg.pt": MADDPG,
    "robust_maddpg.pt": RobustMADDPG,
}


def env_for(name: str) -> Any:
    """A fresh env of the kind the reference file was trained on."""
    if name == "ppo_state.pt":
        return make_vector_env([ReachTargetEnv])
    if name == "ppo_camera.pt":
        return make_vector_env([DotEnv])
    if name == "robust_maddpg.pt":
        return TwoWeightingGame(offset_range=0.5)
    return MeetAtTargetEnv(horizon=3)


def restore(path: Path, name: str) -> Learner:
    return CLASSES[name].from_checkpoint(path, env_for(name))


def actions_of(learner: Learner, name: str) -> list[Any]:
    probes = EXPECTED[name]["probes"]
    if isinstance(learner, PPO):
        dtype = np.uint8 if name == "ppo_camera.pt" else np.float32
        return np.asarray(learner.act_batch(np.asarray(probes, dtype=dtype))).tolist()
    assert isinstance(learner, MAPPO | MADDPG)
    out = []
    for p in probes:
        act = learner.act({a: np.asarray(o, np.float32) for a, o in p.items()})
        out.append({a: np.asarray(x).tolist() for a, x in act.items()})
    return out


def test_the_reference_files_are_the_old_layout() -> None:
    assert EXPECTED["format_version"] == 1 < VERSION
    for name in FILES:
        raw = torch.load(DATA / name, map_location="cpu", weights_only=True)
        assert raw["version"] == 1
        assert ("net" in raw["state"]) == name.startswith("ppo")
        assert (DATA / name).stat().st_size < 64_000


@pytest.mark.parametrize("name", FILES)
def test_an_old_checkpoint_loads_and_acts_as_recorded(name: str, tmp_path: Path) -> None:
    learner = restore(DATA / name, name)
    want = EXPECTED[name]
    assert (learner.global_step, learner.updates) == (want["global_step"], want["updates"])
    assert actions_of(learner, name) == want["actions"]
    if isinstance(learner, RobustMADDPG):
        got = [
            learner.nature_point(a, [np.array([0.2, -0.2], np.float32)]).tolist()
            for a in learner.learning
        ]
        assert got == want["nature"]
    # Saved again, it writes the one current layout, and that loads to the same actions.
    path = learner.save(tmp_path / name)
    data = load_checkpoint(path)
    assert data["version"] == VERSION and tuple(data["state"]) == STATE_KEYS
    if isinstance(learner, RobustMADDPG):  # the old file's uncertainty set says "kind"
        old = torch.load(DATA / name, map_location="cpu", weights_only=True)
        assert old["config"]["uncertainty"]["kind"] == "hull"
        assert data["config"]["uncertainty"]["shape"] == "hull"
        assert "kind" not in data["config"]["uncertainty"]
    assert set(data["state"]["modules"]) == set(learner.modules())
    again = restore(path, name)
    assert actions_of(again, name) == want["actions"]
