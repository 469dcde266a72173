"""MAPPO: learning on a two-agent game with a known optimum, the shared actor's batched
forward pass, departed agents masked, checkpoints round-trip, bad settings."""

from pathlib import Path

import numpy as np
import pytest

from robust_marl.algos.mappo import MAPPO, MAPPOConfig
from robust_marl.common.episodes import parallel_episodes
from robust_marl.common.nets import CNNSpec
from robust_marl.common.toy_envs import DotParallelEnv, MeetAtTargetEnv
from robust_marl.common.training import train
from tests.common.helpers import module_params, same_params

EVAL_SEEDS = 10_000


def small_cfg(**kw: object) -> MAPPOConfig:
    base: dict[str, object] = {
        "num_steps": 100,
        "update_epochs": 4,
        "num_minibatches": 2,
        "actor_lr": 3e-3,
        "critic_lr": 3e-3,
        "actor_hidden": (32,),
        "critic_hidden": (32, 32),
        "init_log_std": -1.0,
        "seed": 0,
    }
    base.update(kw)
    return MAPPOConfig(**base)  # type: ignore[arg-type]


def mean_return(learner: MAPPO, episodes: int = 20) -> float:
    env = MeetAtTargetEnv()
    return float(
        np.mean([e["return"] for e in parallel_episodes(learner, env, episodes, EVAL_SEEDS)])
    )


@pytest.mark.slow
@pytest.mark.parametrize("share", [True, False], ids=["one-actor", "per-agent"])
def test_mappo_learns_to_meet_at_the_target(share: bool) -> None:
    env = MeetAtTargetEnv()
    learner = MAPPO.from_env(env, small_cfg(share_actor=share))
    before = mean_return(learner)
    train(learner, env, 1000)
    after = mean_return(learner)
    # Standing still earns about 4.7 of an optimum of about 9.4 on these episodes.
    assert before < 5.2 and after > before + 1.0, (before, after)


def test_the_shared_actor_acts_for_all_agents_in_one_forward_pass() -> None:
    env = DotParallelEnv()
    cnn = CNNSpec(channels=(8,), kernels=(3,), strides=(2,), out_dim=16)
    learner = MAPPO.from_env(env, small_cfg(cnn=cnn))
    calls: list[int] = []
    net = learner.actor_for(env.possible_agents[0])
    handle = net.register_forward_hook(lambda _m, args, _out: calls.append(args[0].shape[0]))
    obs, _ = env.reset(seed=0)
    joint = learner.act(obs)
    handle.remove()
    assert calls == [len(env.possible_agents)]  # one batch with every agent in it
    for a in env.possible_agents:  # and the same actions as one agent at a time
        np.testing.assert_allclose(joint[a], learner.act({a: obs[a]})[a], atol=1e-5)


def test_departed_agents_are_masked_and_the_rest_still_learn() -> None:
    class OneLeavesEarly(MeetAtTargetEnv):
        """agent_1 is terminated after 3 steps; agent_0 plays on to the horizon."""

        def step(self, actions):  # type: ignore[no-untyped-def]
            acts = {a: actions.get(a, np.zeros(1, np.float32)) for a in self.possible_agents}
            obs, rew, term, trunc, info = super().step(acts)
            present = set(actions)
            if self._t == 3 and "agent_1" in present:
                term["agent_1"] = True
            out = tuple({a: d[a] for a in d if a in present} for d in (obs, rew, term, trunc, info))
            if self._t >= 3:
                self.agents = [a for a in self.agents if a != "agent_1"]
            return out  # type: ignore[return-value]

    env = OneLeavesEarly()
    learner = MAPPO.from_env(env, small_cfg(num_steps=40))
    data, episodes = learner.collect(env)
    alive = data["alive"]
    assert alive[:, 0].all()  # agent_0 acts in every step
    # agent_1 acts in steps 0-2 of each 10-step episode only, and its advantages there only.
    expected = np.array([t % 10 < 3 for t in range(40)], np.float32)
    np.testing.assert_array_equal(alive[:, 1], expected)
    assert np.all(data["adv"][alive[:, 1] == 0, 1] == 0)
    assert len(episodes) == 4
    assert learner.update(data)["losses/value"] >= 0


def test_same_seed_same_run_and_save_load_round_trip(tmp_path: Path) -> None:
    runs = []
    for _ in range(2):
        env = MeetAtTargetEnv()
        learner = MAPPO.from_env(env, small_cfg())
        train(learner, env, 200)
        runs.append(learner)
    assert same_params(module_params(runs[0].modules()), module_params(runs[1].modules()))
    path = runs[0].save(tmp_path / "mappo.pt")
    back = MAPPO.from_checkpoint(path, MeetAtTargetEnv())
    assert back.global_step == 200 and back.updates == runs[0].updates
    assert same_params(module_params(runs[0].modules()), module_params(back.modules()))
    obs, _ = MeetAtTargetEnv().reset(seed=3)
    for a, act in runs[0].act(obs).items():
        np.testing.assert_array_equal(act, back.act(obs)[a])
    # Training on from the checkpoint continues exactly as the original does.
    env_a, env_b = MeetAtTargetEnv(), MeetAtTargetEnv()
    runs[0]._obs = None
    train(runs[0], env_a, 300)
    train(back, env_b, 300)
    assert same_params(module_params(runs[0].modules()), module_params(back.modules()))


def test_bad_settings_and_checkpoints_are_one_line(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="num_steps"):
        MAPPOConfig(num_steps=0)
    no_state = MeetAtTargetEnv()
    del no_state.state_space
    with pytest.raises(ValueError, match="state_space"):
        MAPPO.from_env(no_state)
    path = MAPPO.from_env(MeetAtTargetEnv(), small_cfg()).save(tmp_path / "a.pt")
    other = MAPPO.from_env(MeetAtTargetEnv(), small_cfg(actor_hidden=(16,)))
    with pytest.raises(ValueError, match="config"):
        other.load(path)
