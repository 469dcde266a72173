"""M3DDPG: epsilon = 0 is MADDPG bit for bit; on a game with a closed-form minimax
answer it and MADDPG settle where their analyses say, far apart."""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pytest

from robust_marl.algos.m3ddpg import M3DDPG, M3DDPGConfig
from robust_marl.algos.maddpg import MADDPG, MADDPGConfig
from robust_marl.common.toy_envs import MeetAtTargetEnv
from robust_marl.common.training import train
from tests.common.helpers import module_params, same_params
from tests.robust.games import TwoAgentLineGame, settled_actions

TD3 = {"twin_critics": True, "target_noise": 0.1, "target_noise_clip": 0.3, "policy_delay": 2}


def small(cls: type, seed: int = 0, **kw: Any) -> Any:
    base: dict[str, Any] = dict(
        batch_size=32, learning_starts=200, buffer_size=5_000, train_every=4, seed=seed
    )
    base.update(kw)
    return cls(**base)


@pytest.mark.parametrize("extra", [{}, TD3], ids=["maddpg", "td3"])
def test_epsilon_zero_is_maddpg_bit_for_bit(extra: dict) -> None:
    env_a, env_b = MeetAtTargetEnv(), MeetAtTargetEnv()
    plain = MADDPG.from_env(env_a, small(MADDPGConfig, **extra))
    minimax = M3DDPG.from_env(env_b, small(M3DDPGConfig, epsilon=0.0, **extra))
    assert same_params(module_params(plain.modules()), module_params(minimax.modules()))
    train(plain, env_a, 1_000)
    train(minimax, env_b, 1_000)
    assert plain.updates == minimax.updates > 100
    assert same_params(module_params(plain.modules()), module_params(minimax.modules()))
    # And a positive epsilon changes the learning (the test above can fail).
    moved = M3DDPG.from_env(env_b, small(M3DDPGConfig, epsilon=0.05, **extra))
    train(moved, env_b, 1_000)
    assert not same_params(module_params(plain.modules()), module_params(moved.modules()))


def test_worst_others_moves_only_the_others_down_the_critic() -> None:
    env = MeetAtTargetEnv()
    learner = M3DDPG.from_env(env, small(M3DDPGConfig, epsilon=0.1, learning_starts=50))
    train(learner, env, 120)
    batch = learner.sample_batch(16)
    x = learner.critic_inputs(batch, nxt=False)
    critic = learner.critics["agent_0"]
    moved = learner.worst_others(critic, x, batch.actions, "agent_0")
    assert moved["agent_0"] is batch.actions["agent_0"]
    step = (moved["agent_1"] - batch.actions["agent_1"]).abs()
    inside = batch.actions["agent_1"].abs() < 0.9  # away from the clip at +-1
    assert np.allclose(step[inside].detach().numpy(), 0.1, atol=1e-6)
    q0 = critic(x, learner.joint_action(batch.actions))
    q1 = critic(x, learner.joint_action(moved))
    drop = (q1 - q0).detach().numpy()
    assert drop.mean() < 0 and (drop <= 1e-6).mean() >= 0.9  # a step down the gradient


def test_config_and_checkpoint(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"M3DDPGConfig.epsilon must be in \[0, 2\]"):
        M3DDPGConfig(epsilon=-0.1)
    env = MeetAtTargetEnv()
    with pytest.raises(ValueError, match="needs an M3DDPGConfig"):
        M3DDPG.from_env(env, MADDPGConfig())
    a = M3DDPG.from_env(env, small(M3DDPGConfig, epsilon=0.05, learning_starts=50))
    train(a, env, 100)
    path = a.save(tmp_path / "m3.pt")
    b = M3DDPG.from_checkpoint(path, MeetAtTargetEnv())
    assert b.config.epsilon == 0.05
    assert same_params(module_params(a.modules()), module_params(b.modules()))
    with pytest.raises(ValueError, match="checkpoint is for 'M3DDPG'"):
        MADDPG.from_checkpoint(path, env)


class BilinearGame(TwoAgentLineGame):
    """One step, no observation to speak of: agent i plays a_i in [-1, 1] and earns

        r_i = -(a_i - c)^2 + b * a_i * a_j.

    MADDPG's fixed point is the Nash equilibrium: ``a_i = c + b a_j / 2``, so
    ``a = c / (1 - b / 2)`` for both. M3DDPG's actor maximises ``r_i`` at
    ``a_j - epsilon * sign(dr_i/da_j) = a_j - epsilon`` (``b a_i > 0`` there), so
    ``a_i = c + b (a_j - epsilon) / 2``: ``a = (c - b epsilon / 2) / (1 - b / 2)``.
    """

    metadata: ClassVar[dict[str, Any]] = {"name": "bilinear_game_v0", "render_modes": []}

    def __init__(self, c: float = 0.4, b: float = 1.0) -> None:
        super().__init__()
        self.c, self.b = c, b

    def observed(self) -> float:
        return 0.0

    def nash(self) -> float:
        return self.c / (1.0 - self.b / 2.0)

    def minimax(self, epsilon: float) -> float:
        return (self.c - self.b * epsilon / 2.0) / (1.0 - self.b / 2.0)

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        self._start(seed)
        return self._obs(), {a: {} for a in self.agents}

    def step(self, actions: dict[str, np.ndarray]) -> tuple[dict, dict, dict, dict, dict]:
        a = self._joint_action(actions)
        rewards = {
            g: -((a[i] - self.c) ** 2) + self.b * a[i] * a[1 - i] for i, g in enumerate(self.agents)
        }
        agents, self.agents = self.agents, []
        return self._finish_step(rewards, {g: {} for g in agents}, agents, True, False)


# Exploration noise 0.2: M3DDPG evaluates the critic epsilon = 0.3 below the others'
# replayed actions, so the critic must have seen actions that far away (with noise
# 0.1 its extrapolation there pulls the answer to 0.42 - 0.44).
GAME: dict[str, Any] = dict(
    batch_size=64, learning_starts=200, buffer_size=500, gamma=0.0, actor_hidden=(32,),
    critic_hidden=(32, 32), actor_lr=2e-3, critic_lr=3e-3, noise_std=0.2, train_every=2, seed=0,
)  # fmt: skip
EPSILON = 0.3
TOL = 0.06


@pytest.mark.slow
def test_m3ddpg_and_maddpg_settle_at_their_closed_forms() -> None:
    env = BilinearGame()
    nash, minimax = env.nash(), env.minimax(EPSILON)
    assert abs(nash - minimax) > 3 * TOL  # (0.8 and 0.5)
    plain = settled_actions(MADDPG.from_env(env, MADDPGConfig(**GAME)), env, 3_000)[0]
    robust = settled_actions(
        M3DDPG.from_env(env, M3DDPGConfig(epsilon=EPSILON, **GAME)), env, 3_000
    )[0]
    assert np.all(np.abs(plain - nash) < TOL), (plain, nash)
    assert np.all(np.abs(robust - minimax) < TOL), (robust, minimax)
