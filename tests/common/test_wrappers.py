"""One-agent ParallelEnv view of a Gymnasium env: DDPG through MADDPG."""

import numpy as np
import pytest

from robust_marl.algos.maddpg import MADDPG, MADDPGConfig
from robust_marl.common.episodes import gym_episodes, parallel_episodes
from robust_marl.common.toy_envs import DotEnv, ReachTargetEnv
from robust_marl.common.training import train
from robust_marl.common.wrappers import CLEAN_KEY, RewardNoise, SingleAgentParallelEnv
from robust_marl.errors import ConfigError
from tests.common.helpers import optimal_total


def test_wrapper_mirrors_the_gym_env() -> None:
    env = SingleAgentParallelEnv(ReachTargetEnv())
    ref = ReachTargetEnv()
    obs, _ = env.reset(seed=4)
    ref_obs, _ = ref.reset(seed=4)
    assert np.array_equal(obs["agent_0"], ref_obs) and np.array_equal(env.state(), ref_obs)
    for _ in range(10):
        o, r, te, tr, _ = env.step({"agent_0": np.array([0.1], np.float32)})
        ro, rr, rte, rtr, _ = ref.step(np.array([0.1], np.float32))
        assert np.array_equal(o["agent_0"], ro) and r["agent_0"] == rr
        assert (te["agent_0"], tr["agent_0"]) == (rte, rtr)
    assert tr["agent_0"] and env.agents == []
    with pytest.raises(ValueError, match="vector observation"):
        SingleAgentParallelEnv(DotEnv()).state()


@pytest.mark.slow
def test_single_agent_maddpg_learns_reach_target() -> None:
    env = SingleAgentParallelEnv(ReachTargetEnv())
    cfg = MADDPGConfig(batch_size=64, learning_starts=300, gamma=0.9, tau=0.02, actor_lr=3e-3,
                       critic_lr=3e-3, critic_input="state", seed=0)  # fmt: skip
    learner = MADDPG.from_env(env, cfg)
    train(learner, env, 1_500)
    ev = ReachTargetEnv()
    best = optimal_total(ev, 30, 500)
    got = sum(e["return"] for e in parallel_episodes(learner, SingleAgentParallelEnv(ev), 30, 500))
    assert got / best >= 0.9

    class Single:  # MADDPG's joint act, seen as a single-env policy
        def act(self, obs: np.ndarray, explore: bool = False) -> np.ndarray:
            return learner.act({"agent_0": obs}, explore)["agent_0"]

    same = sum(e["return"] for e in gym_episodes(Single(), ReachTargetEnv(), 30, 500))
    assert same == pytest.approx(got)


# ---------------------------------------------------------------- reward noise
def _spread(lam: float, width: float = 2.0) -> RewardNoise:
    from mpe2 import simple_spread_v3

    env = simple_spread_v3.parallel_env(N=2, continuous_actions=True, max_cycles=25)
    return RewardNoise(env, lam, width)


def _rollout(env: RewardNoise, seed: int, episodes: int = 2) -> list[tuple[dict, dict]]:
    """(rewards, infos) of every step, actions from a seeded RNG."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(episodes):
        env.reset(seed=seed + k)
        while env.agents:
            acts = {a: rng.uniform(0, 1, env.action_space(a).shape).astype(np.float32)
                    for a in env.agents}  # fmt: skip
            _, rew, _, _, infos = env.step(acts)
            out.append((rew, infos))
    return out


def test_reward_noise_stays_inside_its_truncation() -> None:
    env = _spread(0.7, width=1.5)
    steps = _rollout(env, 3)
    dev = [r[a] - i[a][CLEAN_KEY] for r, i in steps for a in r]
    assert len(dev) == 100 and max(abs(d) for d in dev) <= 1.5 * 0.7
    assert np.std(dev) > 0.1  # it is noise, not a constant
    for r, i in steps:
        for a in r:
            assert i[a]["reward_terms"] == {"reward": r[a], "offset": 1.0}


def test_reward_noise_has_the_truncated_normal_moments() -> None:
    """Mean 0 and the closed-form variance 1 - 2 c phi(c) / (2 Phi(c) - 1)."""
    from scipy.stats import norm

    env, c = _spread(1.0, width=1.0), 1.0
    env.reset(seed=0)
    z = np.array([env.sample(0.0) for _ in range(40_000)])
    var = 1 - 2 * c * norm.pdf(c) / (2 * norm.cdf(c) - 1)
    assert abs(z.mean()) < 0.01 and abs(z.var() - var) < 0.01
    assert np.abs(z).max() <= 1.0 and np.abs(z).max() > 0.99


def test_reward_noise_same_seed_same_noise() -> None:
    a, b = _rollout(_spread(0.5), 11), _rollout(_spread(0.5), 11)
    assert [r for r, _ in a] == [r for r, _ in b]
    c = _rollout(_spread(0.5), 12)
    clean_a = [i["agent_0"][CLEAN_KEY] for _, i in a]
    assert [r for r, _ in a] != [r for r, _ in c] and clean_a != [
        i["agent_0"][CLEAN_KEY] for _, i in c
    ]
    # The noise follows the reset seed, not what ran before it.
    env = _spread(0.5)
    _rollout(env, 5)
    assert [r for r, _ in _rollout(env, 11)] == [r for r, _ in a]


def test_reward_noise_lambda_zero_is_the_identity() -> None:
    from mpe2 import simple_spread_v3

    bare = simple_spread_v3.parallel_env(N=2, continuous_actions=True, max_cycles=25)
    wrapped = _spread(0.0)
    rng = np.random.default_rng(0)
    bare.reset(seed=4)
    wrapped.reset(seed=4)
    for _ in range(25):
        acts = {a: rng.uniform(0, 1, 5).astype(np.float32) for a in bare.possible_agents}
        _, r0, _, _, _ = bare.step(acts)
        _, r1, _, _, i1 = wrapped.step(acts)
        assert r1 == {a: float(v) for a, v in r0.items()}
        assert all(i1[a][CLEAN_KEY] == r1[a] for a in r1)
    assert np.array_equal(wrapped.state(), bare.state())


def test_reward_noise_refuses_bad_levels() -> None:
    with pytest.raises(ConfigError, match="lam must be finite and >= 0"):
        _spread(-0.1)
    with pytest.raises(ConfigError, match="width must be finite and > 0"):
        _spread(0.1, width=0.0)
