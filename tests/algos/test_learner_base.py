"""The learner base: one checkpoint layout, ``policy(agent)``, warm starts, clear errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from robust_marl.algos.base import Learner
from robust_marl.algos.maddpg import MADDPG, MADDPGConfig
from robust_marl.algos.mappo import MAPPO, MAPPOConfig
from robust_marl.algos.ppo import PPO, PPOConfig, make_vector_env
from robust_marl.common.checkpoint import STATE_KEYS, load_checkpoint, save_checkpoint
from robust_marl.common.toy_envs import MeetAtTargetEnv, ReachTargetEnv
from robust_marl.common.training import train
from robust_marl.robust.learner import RobustMADDPG, RobustMADDPGConfig
from tests.robust.games import TERM_NAMES, TwoWeightingGame

TINY_MADDPG = dict(batch_size=8, learning_starts=16, buffer_size=64, actor_hidden=(8,))


def test_policy_is_what_the_learner_acts_with() -> None:
    env = MeetAtTargetEnv()
    obs, _ = env.reset(seed=1)
    maddpg = MADDPG.from_env(env, MADDPGConfig(**TINY_MADDPG))  # type: ignore[arg-type]
    mappo = MAPPO.from_env(env, MAPPOConfig(num_steps=8, share_actor=False))
    unit = maddpg.act_unit(obs)
    raw, _ = mappo.act_unit(obs)
    for a in env.possible_agents:
        x = torch.as_tensor(obs[a])[None]
        with torch.no_grad():
            assert np.array_equal(maddpg.policy(a)(x)[0].numpy(), unit[a])
            assert np.array_equal(mappo.policy(a)(x)[0].numpy(), raw[a])
        assert maddpg.policy_obs_space(a) is env.observation_space(a)
        assert maddpg.action_scaler(a) is maddpg.scalers[a]
    assert maddpg.policy() is maddpg.actors["agent_0"]  # None: the first agent
    assert mappo.policy("agent_1") is mappo.actor_for("agent_1")
    with pytest.raises(ValueError, match="unknown agent 'car_9'"):
        maddpg.policy("car_9")
    venv = make_vector_env([ReachTargetEnv])
    ppo = PPO.from_env(venv, PPOConfig(num_steps=4, hidden=(8,)))
    batch = np.array([[0.1, -0.3], [0.5, 0.2]], np.float32)
    with torch.no_grad():
        mean = ppo.policy("car_0")(torch.as_tensor(batch)).numpy()
    scaler = ppo.action_scaler()
    assert np.array_equal(scaler.to_env(mean), ppo.act_batch(batch))
    assert set(ppo.modules()) == {"net"} and ppo.modules()["net"] is ppo.net


def _robust_cfg(**kw: object) -> RobustMADDPGConfig:
    return RobustMADDPGConfig(
        critic_input="state", term_names=TERM_NAMES, nominal_weights={"first": 0.9, "second": 0.1},
        uncertainty={"shape": "hull", "vertices": {"A": {"first": 1.0}, "B": {"second": 1.0}}},
        **TINY_MADDPG, **kw,  # type: ignore[arg-type]
    )  # fmt: skip


@pytest.mark.parametrize("kind", ["PPO", "MAPPO", "MADDPG", "RobustMADDPG"])
def test_every_learner_saves_the_one_layout(kind: str, tmp_path: Path) -> None:
    learner: Learner
    if kind == "PPO":
        env = make_vector_env([ReachTargetEnv])
        learner = PPO.from_env(env, PPOConfig(num_steps=4, num_minibatches=2, hidden=(8,)))
    elif kind == "MAPPO":
        env = MeetAtTargetEnv(horizon=3)
        learner = MAPPO.from_env(env, MAPPOConfig(num_steps=4, num_minibatches=2))
    elif kind == "MADDPG":
        env = MeetAtTargetEnv(horizon=3)
        learner = MADDPG.from_env(env, MADDPGConfig(**TINY_MADDPG))  # type: ignore[arg-type]
    else:
        env = TwoWeightingGame()
        learner = RobustMADDPG.from_env(env, _robust_cfg())
    train(learner, env, 24)
    path = learner.save(tmp_path / "x.pt")
    state = load_checkpoint(path, kind)["state"]
    assert tuple(state) == STATE_KEYS
    assert set(state["modules"]) == set(learner.modules())
    assert set(state["optimizers"]) == set(learner.optimizers())
    assert (state["buffer"] is None) == (kind in ("PPO", "MAPPO"))
    back = type(learner).from_checkpoint(path, env)
    for k, m in learner.modules().items():
        sd = back.modules()[k].state_dict()
        assert all(torch.equal(v, sd[n]) for n, v in m.state_dict().items()), k
    assert back.global_step == learner.global_step and back.updates == learner.updates


def test_warm_start_and_missing_modules_are_clear(tmp_path: Path) -> None:
    env = TwoWeightingGame()
    donor = MADDPG.from_env(env, MADDPGConfig(critic_input="state", **TINY_MADDPG))  # type: ignore[arg-type]
    train(donor, env, 24)
    path = donor.save(tmp_path / "donor.pt", include_buffer=False)
    robust = RobustMADDPG.from_env(env, _robust_cfg())
    with pytest.raises(ValueError, match="a MADDPG checkpoint cannot warm-start RobustMADDPG"):
        robust.load_modules(path)
    loaded = robust.load_modules(path, kinds=("MADDPG", "RobustMADDPG"))
    assert set(loaded) == set(donor.modules())
    mine, theirs = robust.actors["agent_0"], donor.actors["agent_0"]
    for p, q in zip(mine.parameters(), theirs.parameters(), strict=True):
        assert torch.equal(p, q)
    # A checkpoint that lacks one of the learner's networks is refused by name.
    data = load_checkpoint(path)
    del data["state"]["modules"]["critic/agent_1"]
    save_checkpoint(path, {k: v for k, v in data.items() if k not in ("format", "version")})
    with pytest.raises(ValueError, match=r"module\(s\) \['critic/agent_1'\] missing"):
        MADDPG.from_checkpoint(path, env)
