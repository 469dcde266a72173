"""PPO: learning on a task with a known optimum, the CNN path, determinism, checkpoints."""

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

from robust_marl.algos.ppo import PPO, PPOConfig, make_vector_env
from robust_marl.common.episodes import gym_episodes
from robust_marl.common.nets import CNNSpec
from robust_marl.common.toy_envs import DotEnv, ReachTargetEnv
from robust_marl.common.training import train
from tests.common.helpers import flat_params, optimal_total

EVAL_SEEDS = 10_000


def optimal_fraction(learner: PPO, episodes: int = 50) -> float:
    env = ReachTargetEnv()
    best = optimal_total(env, episodes, EVAL_SEEDS)
    return sum(e["return"] for e in gym_episodes(learner, env, episodes, EVAL_SEEDS)) / best


def reach_cfg(seed: int = 0, **kw: object) -> PPOConfig:
    base: dict = dict(num_steps=64, gamma=0.9, lr=1e-3, seed=seed)
    base.update(kw)
    return PPOConfig(**base)


@pytest.mark.slow
def test_ppo_reaches_95_percent_of_optimum() -> None:
    env = make_vector_env([ReachTargetEnv] * 8)
    learner = PPO.from_env(env, reach_cfg(seed=1))
    before = optimal_fraction(learner)
    result = train(learner, env, total_steps=20_480)
    after = optimal_fraction(learner)
    assert result.global_step == 20_480
    assert before < 0.8
    assert after >= 0.95, f"PPO reached {after:.3f} of optimal"


@pytest.mark.slow
def test_ppo_cnn_learns_to_report_the_dot() -> None:
    env = make_vector_env([DotEnv] * 8)
    cnn = CNNSpec(channels=(8, 16), kernels=(3, 3), strides=(2, 2), out_dim=32)
    learner = PPO.from_env(env, PPOConfig(num_steps=16, lr=1e-3, cnn=cnn, shared_encoder=True))
    ev = DotEnv()
    before = np.mean([e["return"] for e in gym_episodes(learner, ev, 100, EVAL_SEEDS)])
    train(learner, env, 3_072)
    after = np.mean([e["return"] for e in gym_episodes(learner, ev, 100, EVAL_SEEDS)])
    assert before < 0.6 and after > 0.8, (before, after)


def test_same_seed_same_params() -> None:
    params = []
    for seed in (0, 0, 1):
        env = make_vector_env([ReachTargetEnv] * 4)
        learner = PPO.from_env(env, reach_cfg(seed=seed, num_steps=50, update_epochs=2))
        train(learner, env, 2_000)
        params.append(flat_params(learner.net))
    assert learner.global_step == 2_000
    assert np.array_equal(params[0].numpy(), params[1].numpy())
    assert not np.array_equal(params[0].numpy(), params[2].numpy())


def test_save_load_act_and_resume(tmp_path: Path) -> None:
    env = make_vector_env([ReachTargetEnv] * 4)
    a = PPO.from_env(env, reach_cfg(num_steps=32, update_epochs=2))
    train(a, env, 1_024)
    path = a.save(tmp_path / "ppo.pt")
    b = PPO.from_checkpoint(path, make_vector_env([ReachTargetEnv] * 4))
    assert np.array_equal(flat_params(a.net).numpy(), flat_params(b.net).numpy())
    single = ReachTargetEnv()
    for k in range(5):
        obs, _ = single.reset(seed=k)
        assert np.array_equal(a.act(obs), b.act(obs))
        assert single.action_space.contains(a.act(obs))
    # Both continue from step 1024 with identical learner state and RNG streams.
    assert b.global_step == 1_024 and b.updates == a.updates
    assert a.rng.bit_generator.state == b.rng.bit_generator.state
    train(b, make_vector_env([ReachTargetEnv] * 4), 2_048)
    assert b.global_step == 2_048 and b.updates == a.updates + 8
    assert not np.array_equal(flat_params(a.net).numpy(), flat_params(b.net).numpy())


def test_checkpoint_errors(tmp_path: Path) -> None:
    env = make_vector_env([ReachTargetEnv] * 4)
    a = PPO.from_env(env, reach_cfg())
    path = a.save(tmp_path / "ppo.pt")
    raw = bytearray(path.read_bytes())
    raw[len(raw) // 3 : len(raw) // 3 + 64] = b"\x00" * 64
    (tmp_path / "bad.pt").write_bytes(bytes(raw))
    with pytest.raises(ValueError, match="corrupt"):
        a.load(tmp_path / "bad.pt")
    with pytest.raises(ValueError, match="config mismatch at hidden"):
        PPO.from_env(env, reach_cfg(hidden=(16,))).load(path)
    with pytest.raises(ValueError, match="spaces mismatch at num_envs"):
        PPO.from_env(make_vector_env([ReachTargetEnv] * 2), reach_cfg()).load(path)
    from robust_marl.algos.maddpg import MADDPG
    from robust_marl.common.toy_envs import MeetAtTargetEnv

    with pytest.raises(ValueError, match="is for 'PPO', expected 'MADDPG'"):
        MADDPG.from_env(MeetAtTargetEnv()).load(path)


def test_needs_same_step_autoreset() -> None:
    env = SyncVectorEnv([ReachTargetEnv] * 2, autoreset_mode=AutoresetMode.NEXT_STEP)
    with pytest.raises(ValueError, match="SAME_STEP"):
        PPO.from_env(env)


def test_async_vector_env_works() -> None:
    env = make_vector_env([ReachTargetEnv] * 2, asynchronous=True)
    try:
        learner = PPO.from_env(env, reach_cfg(num_steps=16, update_epochs=1))
        result = train(learner, env, 64)
        assert result.global_step == 64
    finally:
        env.close()


def test_learning_rate_anneals_linearly() -> None:
    env = make_vector_env([ReachTargetEnv] * 2)
    learner = PPO.from_env(env, reach_cfg(num_steps=16, update_epochs=1, anneal_lr_steps=128))
    lrs = []
    for steps in (32, 64, 96, 128, 160):
        report = learner.advance(env)
        lrs.append(report.metrics["charts/learning_rate"])
        assert learner.global_step == steps
    # The lr is set before each update from the steps collected so far.
    assert lrs == pytest.approx([1e-3 * max(0.0, 1 - s / 128) for s in (32, 64, 96, 128, 160)])


class _Choices(gym.ActionWrapper):
    """ReachTargetEnv driven through a table of moves, as DeepRacer's discrete action list."""

    MOVES = (-0.25, -0.1, -0.02, 0.0, 0.02, 0.1, 0.25)

    def __init__(self) -> None:
        super().__init__(ReachTargetEnv())
        self.action_space = gym.spaces.Discrete(len(self.MOVES))

    def action(self, action: object) -> np.ndarray:
        return np.array([self.MOVES[int(np.asarray(action))]], np.float32)


@pytest.mark.slow
def test_ppo_learns_with_a_discrete_action_list() -> None:
    env = make_vector_env([_Choices] * 8)
    learner = PPO.from_env(env, reach_cfg(seed=1))
    ev = _Choices()

    def fraction() -> float:
        best = 0.0
        for k in range(50):
            ev.reset(seed=EVAL_SEEDS + k)
            best += ev.unwrapped.optimal_return()
        return sum(e["return"] for e in gym_episodes(learner, ev, 50, EVAL_SEEDS)) / best

    before = fraction()
    action = learner.act(np.zeros(2, np.float32))
    assert action.dtype == np.int64 and 0 <= int(action) < len(_Choices.MOVES)
    train(learner, env, total_steps=20_480)
    after = fraction()
    assert before < 0.8
    assert after >= 0.9, f"discrete PPO reached {after:.3f} of optimal (moves are a grid)"
