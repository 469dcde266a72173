"""Write the tiny reference checkpoints of every learner kind, with the actions they give.

Run from the repository root (``PYTHONPATH=. python tests/data/checkpoints/make_checkpoints.py``).
Each learner is tiny (8-unit layers), trained a few env steps on a toy env, and
saved; ``expected.json`` records, per file, fixed probe observations and the
deterministic actions the saved learner gives on them, plus its step counters.
``tests/algos/test_checkpoint_compat.py`` loads every file with the current code
and checks the same actions come back, so a change of the checkpoint layout
that forgets a migration fails there. The files are never rewritten by the tests:
they stand for checkpoints users already have on disk.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from robust_marl.algos.maddpg import MADDPG, MADDPGConfig
from robust_marl.algos.mappo import MAPPO, MAPPOConfig
from robust_marl.algos.ppo import PPO, PPOConfig, make_vector_env
from robust_marl.common.checkpoint import VERSION
from robust_marl.common.nets import CNNSpec
from robust_marl.common.toy_envs import DotEnv, MeetAtTargetEnv, ReachTargetEnv
from robust_marl.common.training import train
from robust_marl.robust.learner import RobustMADDPG, RobustMADDPGConfig
from tests.robust.games import TERM_NAMES, TwoWeightingGame

HERE = Path(__file__).resolve().parent
TINY_CNN = CNNSpec(channels=(2,), kernels=(4,), strides=(4,), out_dim=8)


def _probes(space_shape: tuple[int, ...], n: int, seed: int, image: bool) -> np.ndarray:
    rng = np.random.default_rng(seed)
    if image:
        return rng.integers(0, 256, size=(n, *space_shape), dtype=np.uint8)
    return rng.uniform(-1.0, 1.0, size=(n, *space_shape)).astype(np.float32)


def _tolist(x: np.ndarray) -> Any:
    return np.asarray(x).tolist()


def ppo_state() -> dict[str, Any]:
    env = make_vector_env([ReachTargetEnv])
    cfg = PPOConfig(num_steps=4, update_epochs=1, num_minibatches=2, hidden=(8,), seed=3)
    learner = PPO.from_env(env, cfg)
    train(learner, env, 8)
    learner.save(HERE / "ppo_state.pt")
    probes = _probes((2,), 3, 10, image=False)
    return {
        "probes": _tolist(probes),
        "actions": _tolist(learner.act_batch(probes)),
        "global_step": learner.global_step,
        "updates": learner.updates,
    }


def ppo_camera() -> dict[str, Any]:
    env = make_vector_env([DotEnv])
    cfg = PPOConfig(
        num_steps=4, update_epochs=1, num_minibatches=2, hidden=(8,), cnn=TINY_CNN,
        shared_encoder=True, seed=4,
    )  # fmt: skip
    learner = PPO.from_env(env, cfg)
    train(learner, env, 4)
    learner.save(HERE / "ppo_camera.pt")
    probes = _probes((16, 16, 1), 2, 11, image=True)
    return {
        "probes": _tolist(probes),
        "actions": _tolist(learner.act_batch(probes)),
        "global_step": learner.global_step,
        "updates": learner.updates,
    }


def _joint_probes(agents: list[str], shape: tuple[int, ...], n: int, seed: int) -> list[dict]:
    rng = np.random.default_rng(seed)
    return [
        {a: rng.uniform(-1.0, 1.0, size=shape).astype(np.float32) for a in agents} for _ in range(n)
    ]


def _joint_record(learner: Any, probes: list[dict]) -> dict[str, Any]:
    acts = [learner.act(p) for p in probes]
    return {
        "probes": [{a: _tolist(o) for a, o in p.items()} for p in probes],
        "actions": [{a: _tolist(x) for a, x in act.items()} for act in acts],
        "global_step": learner.global_step,
        "updates": learner.updates,
    }


def _trained_joint(
    cls: Any, env: Any, cfg: Any, steps: int, file: str, shape: tuple[int, ...], seed: int
) -> tuple[Any, dict[str, Any]]:
    """A PettingZoo learner trained ``steps`` env steps, saved as ``file``, and its record
    on probe observations of ``shape`` drawn with ``seed``."""
    learner = cls.from_env(env, cfg)
    train(learner, env, steps)
    learner.save(HERE / file)
    return learner, _joint_record(learner, _joint_probes(env.possible_agents, shape, 3, seed))


def mappo() -> dict[str, Any]:
    cfg = MAPPOConfig(
        num_steps=4, update_epochs=1, num_minibatches=2, actor_hidden=(8,), critic_hidden=(8,),
        seed=5,
    )  # fmt: skip
    return _trained_joint(MAPPO, MeetAtTargetEnv(horizon=3), cfg, 8, "mappo.pt", (2,), 12)[1]


def maddpg() -> dict[str, Any]:
    cfg = MADDPGConfig(
        batch_size=4, buffer_size=8, learning_starts=4, actor_hidden=(8,), critic_hidden=(8,),
        seed=6,
    )  # fmt: skip
    return _trained_joint(MADDPG, MeetAtTargetEnv(horizon=3), cfg, 6, "maddpg.pt", (2,), 13)[1]


def robust() -> dict[str, Any]:
    env = TwoWeightingGame(offset_range=0.5)
    cfg = RobustMADDPGConfig(
        batch_size=4, buffer_size=8, learning_starts=4, actor_hidden=(8,), critic_hidden=(8,),
        critic_input="state", term_names=TERM_NAMES,
        nominal_weights={"first": 0.9, "second": 0.1},
        uncertainty={"kind": "hull", "vertices": {"A": {"first": 1.0}, "B": {"second": 1.0}}},
        nature_hidden=(), term_critic_hidden=(8,), seed=7,
    )  # fmt: skip
    learner, rec = _trained_joint(RobustMADDPG, env, cfg, 6, "robust_maddpg.pt", (1,), 14)
    rec["nature"] = [
        _tolist(learner.nature_point(a, [np.array([0.2, -0.2], np.float32)]))
        for a in learner.learning
    ]
    return rec


def main() -> None:
    expected = {
        "format_version": VERSION,
        "ppo_state.pt": ppo_state(),
        "ppo_camera.pt": ppo_camera(),
        "mappo.pt": mappo(),
        "maddpg.pt": maddpg(),
        "robust_maddpg.pt": robust(),
    }
    (HERE / "expected.json").write_text(json.dumps(expected, indent=1) + "\n")
    for name in sorted(HERE.glob("*.pt")):
        print(f"{name.name}: {name.stat().st_size:,} bytes")


if __name__ == "__main__":
    main()
