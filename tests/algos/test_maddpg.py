"""MADDPG: learning on a game with a known optimum, determinism, resume, frozen agents."""

from pathlib import Path

import numpy as np
import pytest
import torch

from robust_marl.algos.maddpg import MADDPG, MADDPGConfig
from robust_marl.common.episodes import parallel_episodes
from robust_marl.common.nets import CNNSpec
from robust_marl.common.toy_envs import DotParallelEnv, MeetAtTargetEnv
from robust_marl.common.training import CheckpointCallback, train
from tests.common.helpers import module_params, optimal_total, same_params

EVAL_SEEDS = 10_000  # evaluation episodes never reuse training seeds


def optimal_fraction(learner: MADDPG, episodes: int = 50) -> float:
    """Evaluated return as a fraction of the analytic optimum, over the same episodes."""
    env = MeetAtTargetEnv()
    best = optimal_total(env, episodes, EVAL_SEEDS)
    got = sum(e["return"] for e in parallel_episodes(learner, env, episodes, EVAL_SEEDS))
    return got / best


TD3 = {"twin_critics": True, "target_noise": 0.1, "target_noise_clip": 0.3, "policy_delay": 2}


@pytest.mark.slow
@pytest.mark.parametrize(
    ("critic_input", "extra"),
    [("obs", {}), ("state", {}), ("obs", TD3)],
    ids=["obs", "state", "obs-td3"],
)
def test_maddpg_reaches_95_percent_of_optimum(critic_input: str, extra: dict) -> None:
    cfg = MADDPGConfig(
        batch_size=128, learning_starts=500, buffer_size=20_000, gamma=0.9, tau=0.02,
        actor_lr=3e-3, critic_lr=3e-3, critic_input=critic_input, seed=1, **extra,
    )  # fmt: skip
    env = MeetAtTargetEnv()
    learner = MADDPG.from_env(env, cfg)
    before = optimal_fraction(learner)
    train(learner, env, total_steps=2_000)
    after = optimal_fraction(learner)
    assert before < 0.8  # the untrained policy is far from the optimum
    assert after >= 0.95, f"{critic_input} critic reached {after:.3f} of optimal"


def small_cfg(seed: int = 0, **kw: object) -> MADDPGConfig:
    base: dict = dict(
        batch_size=32, learning_starts=200, buffer_size=5_000, train_every=4, seed=seed
    )
    base.update(kw)
    return MADDPGConfig(**base)


@pytest.mark.slow
@pytest.mark.parametrize("extra", [{}, TD3], ids=["maddpg", "td3"])
def test_same_seed_same_params_and_resume_is_exact(tmp_path: Path, extra: dict) -> None:
    ckpt = tmp_path / "run.pt"
    env = MeetAtTargetEnv()
    a = MADDPG.from_env(env, small_cfg(**extra))
    cb = CheckpointCallback(ckpt, every=1_000, at_end=False)
    train(a, env, 1_000, callbacks=[cb])  # 100 whole episodes: a boundary
    train(a, env, 2_000)
    b = MADDPG.from_env(MeetAtTargetEnv(), small_cfg(**extra))
    train(b, b_env := MeetAtTargetEnv(), 2_000)
    assert b_env is not env
    assert same_params(module_params(a.modules()), module_params(b.modules()))
    init = MADDPG.from_env(MeetAtTargetEnv(), small_cfg(**extra))
    assert not same_params(module_params(a.modules()), module_params(init.modules()))
    # Resume from the checkpoint taken at step 1000: continues exactly.
    r = MADDPG.from_checkpoint(ckpt, MeetAtTargetEnv())
    assert r.global_step == 1_000
    train(r, MeetAtTargetEnv(), 2_000)
    assert same_params(module_params(a.modules()), module_params(r.modules()))


def test_frozen_agent_is_bit_identical_after_training(tmp_path: Path) -> None:
    env = MeetAtTargetEnv()
    donor = MADDPG.from_env(env, small_cfg(seed=5))
    train(donor, env, 400)
    donor.save(tmp_path / "donor.pt")
    learner = MADDPG.from_env(env, small_cfg(seed=6, frozen=("agent_1",)))
    learner.load_actor("agent_1", tmp_path / "donor.pt", source_agent="agent_0")
    assert same_params(
        module_params({"x": learner.actors["agent_1"]}),
        module_params({"x": donor.actors["agent_0"]}),
    )
    frozen_before = module_params({"x": learner.actors["agent_1"]})
    learner_before = module_params({"x": learner.actors["agent_0"]})
    assert "agent_1" not in learner.critics
    train(learner, env, 1_000)
    assert same_params(module_params({"x": learner.actors["agent_1"]}), frozen_before)
    assert not same_params(module_params({"x": learner.actors["agent_0"]}), learner_before)
    # A frozen agent acts with its policy, without exploration noise.
    obs, _ = env.reset(seed=3)
    acts = [learner.act(obs, explore=True)["agent_1"] for _ in range(3)]
    assert all(np.array_equal(acts[0], x) for x in acts)


def test_save_load_act_round_trip(tmp_path: Path) -> None:
    env = MeetAtTargetEnv()
    a = MADDPG.from_env(env, small_cfg(seed=3, critic_input="state"))
    train(a, env, 500)
    path = a.save(tmp_path / "a.pt", include_buffer=False)
    assert not list(tmp_path.glob(".*tmp"))  # atomic write left no temp file
    b = MADDPG.from_env(MeetAtTargetEnv(), small_cfg(seed=3, critic_input="state"))
    b.load(path)
    assert same_params(module_params(a.modules()), module_params(b.modules()))
    for k in range(5):
        obs, _ = env.reset(seed=100 + k)
        x, y = a.act(obs), b.act(obs)
        assert all(np.array_equal(x[ag], y[ag]) for ag in a.agents)
        assert all(env.action_space(ag).contains(x[ag]) for ag in a.agents)
    assert b.global_step == 500 and len(b.buffer) == 0  # buffer left out on request
    # Agents that left the episode are simply absent from the joint observation.
    only = a.act({"agent_1": obs["agent_1"]}, explore=True)
    assert set(only) == {"agent_1"}


def test_corrupt_or_mismatched_checkpoint_is_a_clear_error(tmp_path: Path) -> None:
    env = MeetAtTargetEnv()
    a = MADDPG.from_env(env, small_cfg())
    good = a.save(tmp_path / "good.pt", include_buffer=False)
    raw = good.read_bytes()
    (tmp_path / "cut.pt").write_bytes(raw[: len(raw) // 2])
    with pytest.raises(ValueError, match=r"cut\.pt: corrupt"):
        a.load(tmp_path / "cut.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint at all")
    with pytest.raises(ValueError, match="corrupt"):
        a.load(tmp_path / "junk.pt")
    with pytest.raises(ValueError, match="not found"):
        a.load(tmp_path / "missing.pt")
    other = MADDPG.from_env(env, small_cfg(actor_hidden=(32,)))
    with pytest.raises(ValueError, match="config mismatch at actor_hidden"):
        other.load(good)
    with pytest.raises(ValueError, match=r"actor/agent_0.*shape"):
        other.load_actor("agent_0", good)
    dots = MADDPG.from_env(DotParallelEnv(), small_cfg(cnn=CNNSpec((4,), (3,), (2,), 8)))
    with pytest.raises(ValueError, match="mismatch"):
        dots.load(good)


def test_bad_configuration_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match="critic_input"):
        MADDPGConfig(critic_input="god")
    with pytest.raises(ValueError, match="frozen agents"):
        MADDPG.from_env(MeetAtTargetEnv(), MADDPGConfig(frozen=("nobody",)))

    no_state = MeetAtTargetEnv()
    del no_state.state_space

    with pytest.raises(ValueError, match="state"):
        MADDPG.from_env(no_state, MADDPGConfig(critic_input="state"))


@pytest.mark.slow
@pytest.mark.parametrize("dict_obs", [False, True])
def test_cnn_actors_learn_to_report_the_dot(dict_obs: bool) -> None:
    env = DotParallelEnv(dict_obs=dict_obs)
    cnn = CNNSpec(channels=(8, 16), kernels=(3, 3), strides=(2, 2), out_dim=32)
    cfg = MADDPGConfig(
        batch_size=64, learning_starts=200, gamma=0.0, cnn=cnn, critic_input="state", seed=0
    )
    learner = MADDPG.from_env(env, cfg)
    ev = DotParallelEnv(dict_obs=dict_obs)
    before = np.mean([e["return"] for e in parallel_episodes(learner, ev, 100, EVAL_SEEDS)])
    train(learner, env, 600)
    after = np.mean([e["return"] for e in parallel_episodes(learner, ev, 100, EVAL_SEEDS)])
    # Always answering 0 earns 0.5 on average; reading the image is needed for more.
    assert before < 0.6 and after > 0.85, (before, after)


def test_td3_twin_targets_take_the_minimum_and_actors_wait_their_turn() -> None:
    env = MeetAtTargetEnv()
    learner = MADDPG.from_env(env, small_cfg(twin_critics=True, policy_delay=3, learning_starts=0))
    assert set(learner.critics2) == set(learner.learning)
    train(learner, env, 300)  # fills the buffer, some updates
    batch = learner.sample_batch()
    agent = learner.learning[0]
    nxt = learner.target_policy_actions(batch.next_obs)
    x_next = learner.critic_inputs(batch, nxt=True)
    joint = learner.joint_action(nxt)
    q1 = learner.target_critics[agent](x_next, joint)
    q2 = learner.target_critics2[agent](x_next, joint)
    assert not np.allclose(q1.numpy(), q2.numpy())  # two different critics
    reward = learner.reward_for(batch, agent)
    want = reward + learner.config.gamma * (1 - batch.terminated[agent]) * torch.minimum(q1, q2)
    got = learner.critic_target(batch, agent, reward, nxt)
    np.testing.assert_allclose(got.numpy(), want.numpy(), rtol=1e-6, atol=1e-6)
    # Actors and targets move only on every third update; critics on every one.
    while learner.updates % 3 != 1:
        learner.update()
    for _ in range(2):  # updates with updates % 3 == 1, 2: critics only
        before = module_params(learner.modules())
        learner.update()
        after = module_params(learner.modules())
        for key in before:
            moved = not np.array_equal(before[key], after[key])
            assert moved == key.startswith(("critic/", "critic2/")), key
    before = module_params(learner.modules())
    learner.update()  # updates % 3 == 0: everything
    after = module_params(learner.modules())
    assert all(not np.array_equal(before[k], after[k]) for k in before)
