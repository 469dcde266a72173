"""RobustMADDPG: max-min answer on a game with a known solution, reduction to MADDPG, checkpoints."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

from robust_marl.algos.maddpg import MADDPG, MADDPGConfig
from robust_marl.common.checkpoint import load_checkpoint, save_checkpoint
from robust_marl.common.training import CheckpointCallback, train
from robust_marl.robust.config import nature_lr_at
from robust_marl.robust.learner import RobustMADDPG, RobustMADDPGConfig

from .games import (
    TERM_NAMES,
    AlternatingGame,
    TwoWeightingGame,
    nominal_equilibrium,
    robust_equilibrium,
    robust_nature,
    settled_actions,
)

NOMINAL = {"first": 0.9, "second": 0.1}
HULL = {"shape": "hull", "vertices": {"A": {"first": 1.0}, "B": {"second": 1.0}}}

# The game's hyper-parameters: the critic is the fastest learner (3e-3), then the
# actors (2e-3), then the natures (Adam, 2e-3 but with one input weight and a
# bias only, and reacting to replayed actions). A short buffer keeps nature's
# view of the actors recent; the small exploration noise shifts the robust
# answer by under 0.01 (nature sees noisy actions, and t_1 - t_2 is quadratic).
GAME_CFG: dict[str, Any] = dict(
    batch_size=64, learning_starts=200, buffer_size=500, gamma=0.0, critic_input="state",
    actor_hidden=(32,), critic_hidden=(32, 32), actor_lr=2e-3, critic_lr=3e-3,
    noise_std=0.1, train_every=2,
)  # fmt: skip
GAME_STEPS = 3_000
TOL_ACTION = 0.06  # per agent, on the action in [-1, 1]
TOL_NATURE = 0.1  # on nature's weight of the first term


def robust_cfg(**kw: Any) -> RobustMADDPGConfig:
    base: dict[str, Any] = dict(
        GAME_CFG, term_names=TERM_NAMES, nominal_weights=NOMINAL, uncertainty=HULL,
        nature_lr=2e-3, nature_hidden=(), seed=0,
    )  # fmt: skip
    base.update(kw)
    return RobustMADDPGConfig(**base)


@pytest.mark.slow
def test_robust_learner_finds_the_max_min_solution() -> None:
    env = TwoWeightingGame()
    robust = robust_equilibrium(env)
    nominal = nominal_equilibrium(env)
    assert np.min(np.abs(robust - nominal)) > 3 * TOL_ACTION  # the answers are far apart
    learner = RobustMADDPG.from_env(env, robust_cfg())
    got, natures = settled_actions(learner, env, GAME_STEPS)
    assert np.all(np.abs(got - robust) < TOL_ACTION), (got, robust)
    assert np.all(np.abs(np.array(natures) - robust_nature(env)) < TOL_NATURE), natures
    # Its worst-case reward is close to the max-min value, well above MADDPG's answer's.
    worst = np.min(env.terms(got), axis=1)
    best = np.min(env.terms(robust), axis=1)
    assert np.all(worst > best - 0.05) and np.all(worst > np.min(env.terms(nominal), axis=1))


# The bootstrapping game: gamma = 0.5 and truncated episodes, so Q = r + gamma Q'.
BOOT_GAMMA = 0.5
BOOT_STEPS = 1_400
TOL_VALUE = 0.06  # on Q_i(s, mu(s)) against the robust value V_i(s) (|V| up to 1.1)


@pytest.mark.slow
def test_robust_learner_bootstraps_to_the_robust_values() -> None:
    """Critics, actors and natures of a multi-step game (gamma > 0) against closed forms.

    Without the ``gamma V(s')`` term every value would be off by 0.09 to 0.56; a nature
    reading ``s'`` would pick the other state's saddle weight (1/3 vs 2/3).
    """
    env = AlternatingGame()
    values = env.robust_values(BOOT_GAMMA)
    stage = np.stack([env.stage_values(0), env.stage_values(1)])
    assert np.min(np.abs(values - stage)) > TOL_VALUE  # a critic with gamma = 0 would fail
    cfg = robust_cfg(gamma=BOOT_GAMMA, buffer_size=2_000, term_critic_hidden=(32, 32), seed=0)
    learner = RobustMADDPG.from_env(env, cfg)
    train(learner, env, BOOT_STEPS)
    for s in (0, 1):
        x = env.state_sign(s)
        obs = {a: np.array([x], np.float32) for a in env.possible_agents}
        act = learner.act(obs)
        a = np.array([float(act[g][0]) for g in env.possible_agents])
        assert np.all(np.abs(a - env.robust_equilibrium(s)) < TOL_ACTION), (s, a)
        state = torch.tensor([[x, -x]], dtype=torch.float32)
        joint = torch.tensor(a[None], dtype=torch.float32)
        with torch.no_grad():
            q = np.array([float(learner.critics[g]([state], joint)) for g in env.possible_agents])
        assert np.all(np.abs(q - values[s]) < TOL_VALUE), (s, q, values[s])
        nat = [
            learner.nature_point(g, [np.array([x, -x], np.float32)])[0] for g in env.possible_agents
        ]
        assert np.all(np.abs(np.array(nat) - env.robust_nature(s)) < TOL_NATURE), (s, nat)
        # The actors' worst-case stage reward is the max-min stage value.
        worst = np.min(env.terms(a, s), axis=1)
        assert np.all(np.abs(worst - env.stage_values(s)) < TOL_VALUE), (s, worst)


@pytest.mark.slow
def test_maddpg_finds_the_nominal_optimum_on_the_same_game() -> None:
    env = TwoWeightingGame()
    learner = MADDPG.from_env(env, MADDPGConfig(**GAME_CFG, seed=0))
    got, _ = settled_actions(learner, env, GAME_STEPS)
    assert np.all(np.abs(got - nominal_equilibrium(env)) < TOL_ACTION), got


def all_params(learner: MADDPG) -> dict[str, torch.Tensor]:
    return {
        k: torch.cat([p.detach().flatten().clone() for p in m.parameters()])
        for k, m in learner.modules().items()
    }


REDUCTION_CFG: dict[str, Any] = dict(
    GAME_CFG, batch_size=32, learning_starts=100, train_every=1, seed=4
)
REDUCTION_STEPS = 400


@pytest.fixture(scope="module")
def plain_params() -> dict[str, torch.Tensor]:
    """MADDPG trained on the game with a random offset per episode (varying inputs)."""
    plain = MADDPG.from_env(
        env := TwoWeightingGame(offset_range=0.5), MADDPGConfig(**REDUCTION_CFG)
    )
    train(plain, env, REDUCTION_STEPS)
    assert plain.updates == REDUCTION_STEPS - 100 + 1
    return all_params(plain)


@pytest.mark.parametrize(
    "spec",
    [{"shape": "nominal"}, {"shape": "box", "radii": 0.0}, {"shape": "ball", "radius": 0.0}],
)
def test_singleton_sets_reduce_to_maddpg_exactly(
    spec: dict, plain_params: dict[str, torch.Tensor]
) -> None:
    rob = RobustMADDPG.from_env(
        env := TwoWeightingGame(offset_range=0.5),
        RobustMADDPGConfig(
            **REDUCTION_CFG, term_names=TERM_NAMES, nominal_weights=NOMINAL, uncertainty=spec,
            nature_hidden=(8,),
        ),
    )  # fmt: skip
    natures_before = {k: v for k, v in all_params(rob).items() if k.startswith("nature/")}
    train(rob, env, REDUCTION_STEPS)
    r = all_params(rob)
    assert set(r) - set(plain_params) == {"nature/agent_0", "nature/agent_1"}
    for k, v in plain_params.items():
        assert torch.equal(v, r[k]), k
    for k, v in natures_before.items():  # a singleton nature has nothing to learn
        assert torch.equal(v, r[k]), k
    init = MADDPG.from_env(TwoWeightingGame(offset_range=0.5), MADDPGConfig(**REDUCTION_CFG))
    assert not torch.equal(all_params(init)["actor/agent_0"], plain_params["actor/agent_0"])


def test_a_real_set_changes_the_learning() -> None:
    cfg: dict[str, Any] = dict(REDUCTION_CFG, seed=4)
    plain = MADDPG.from_env(env := TwoWeightingGame(), MADDPGConfig(**cfg))
    rob = RobustMADDPG.from_env(
        env2 := TwoWeightingGame(),
        RobustMADDPGConfig(**cfg, term_names=TERM_NAMES, nominal_weights=NOMINAL, uncertainty=HULL),
    )
    train(plain, env, 150)
    train(rob, env2, 150)
    assert not torch.equal(all_params(plain)["critic/agent_0"], all_params(rob)["critic/agent_0"])


@pytest.mark.slow
def test_save_load_and_resume_are_exact(tmp_path: Path) -> None:
    env = TwoWeightingGame(offset_range=0.5)
    cfg = robust_cfg(batch_size=32, learning_starts=100, train_every=1, seed=2, nature_hidden=(8,))
    a = RobustMADDPG.from_env(env, cfg)
    ckpt = tmp_path / "robust.pt"
    train(a, env, 200, callbacks=[CheckpointCallback(ckpt, every=200, at_end=False)])
    train(a, env, 350)
    # Load into a fresh learner: identical networks, optimisers continue identically.
    r = RobustMADDPG.from_checkpoint(ckpt, TwoWeightingGame(offset_range=0.5))
    assert r.global_step == 200 and isinstance(r.config, RobustMADDPGConfig)
    assert r.config.uncertainty == HULL
    train(r, TwoWeightingGame(offset_range=0.5), 350)
    pa, pr = all_params(a), all_params(r)
    assert pa.keys() == pr.keys() and all(torch.equal(pa[k], pr[k]) for k in pa)
    # Save / load / act round trip without the buffer.
    path = a.save(tmp_path / "final.pt", include_buffer=False)
    b = RobustMADDPG.from_env(TwoWeightingGame(offset_range=0.5), cfg)
    b.load(path)
    for k in range(3):
        obs, _ = env.reset(seed=50 + k)
        x, y = a.act(obs), b.act(obs)
        assert all(np.array_equal(x[g], y[g]) for g in a.agents)
        assert np.array_equal(
            a.nature_point("agent_0", [env.state()]), b.nature_point("agent_0", [env.state()])
        )
    # A plain MADDPG checkpoint is not a robust one, nor one with another set.
    MADDPG.from_env(env, MADDPGConfig(**GAME_CFG)).save(tmp_path / "plain.pt")
    with pytest.raises(ValueError, match="expected 'RobustMADDPG'"):
        b.load(tmp_path / "plain.pt")
    other = RobustMADDPG.from_env(
        env, dataclasses.replace(cfg, uncertainty={"shape": "box", "radii": 0.1})
    )
    with pytest.raises(ValueError, match="config mismatch at uncertainty"):
        other.load(path)


def test_bad_configuration_is_a_clear_error() -> None:
    env = TwoWeightingGame()
    with pytest.raises(ValueError, match="needs a RobustMADDPGConfig"):
        RobustMADDPG.from_env(env, MADDPGConfig())
    with pytest.raises(ValueError, match="term_names is empty"):
        RobustMADDPGConfig()
    with pytest.raises(ValueError, match="unknown reward term"):
        robust_cfg(nominal_weights={"third": 1.0})
    with pytest.raises(ValueError, match="nature_lr"):
        robust_cfg(nature_lr=0.0)
    with pytest.raises(ValueError, match="nature_optimizer"):
        robust_cfg(nature_optimizer="rmsprop")
    with pytest.raises(ValueError, match="unknown agents"):
        RobustMADDPG.from_env(env, robust_cfg(agent_uncertainty={"nobody": {"shape": "nominal"}}))
    # Infos without the term table, or lacking a term, are named in the error.
    learner = RobustMADDPG.from_env(env, robust_cfg())
    with pytest.raises(ValueError, match="no 'reward_terms'"):
        learner.extras_from_infos({"agent_0": {}, "agent_1": {}})
    bad = {a: {"reward_terms": {"first": 1.0}} for a in env.possible_agents}
    with pytest.raises(ValueError, match=r"lacks term\(s\) \['second'\]"):
        learner.extras_from_infos(bad)


def test_per_agent_sets_and_frozen_agents() -> None:
    env = TwoWeightingGame()
    cfg = robust_cfg(
        frozen=("agent_1",), agent_uncertainty={"agent_0": {"shape": "box", "radii": 0.2}},
        learning_starts=50, nature_optimizer="sgd", nature_lr=0.1,
    )  # fmt: skip
    learner = RobustMADDPG.from_env(env, cfg)
    assert list(learner.natures) == ["agent_0"]
    assert learner.weight_sets["agent_0"].param_dim == 2
    assert isinstance(learner.nature_opts["agent_0"], torch.optim.SGD)
    before = all_params(learner)
    train(learner, env, 150)
    after = all_params(learner)
    assert torch.equal(after["actor/agent_1"], before["actor/agent_1"])
    assert not torch.equal(after["nature/agent_0"], before["nature/agent_0"])
    # The box nature's point stays in its box around the nominal weights.
    w = learner.nature_point("agent_0", [env.state()])
    assert np.all(np.abs(w - np.array([0.9, 0.1])) <= 0.2 + 1e-12)


@pytest.mark.slow
def test_singleton_set_with_td3_fixes_reduces_to_matd3_exactly() -> None:
    """TD3's options act the same inside the robust learner (twin critics, smoothing)."""
    td3 = dict(REDUCTION_CFG, twin_critics=True, target_noise=0.2, policy_delay=2)
    plain = MADDPG.from_env(env := TwoWeightingGame(offset_range=0.5), MADDPGConfig(**td3))
    train(plain, env, REDUCTION_STEPS)
    rob = RobustMADDPG.from_env(
        env := TwoWeightingGame(offset_range=0.5),
        RobustMADDPGConfig(
            **td3, term_names=TERM_NAMES, nominal_weights=NOMINAL,
            uncertainty={"shape": "nominal"}, nature_hidden=(8,),
        ),
    )  # fmt: skip
    train(rob, env, REDUCTION_STEPS)
    p, r = all_params(plain), all_params(rob)
    assert any(k.startswith("critic2/") for k in p)
    for k, v in p.items():
        assert torch.equal(v, r[k]), k


def test_nature_starts_at_the_nominal_vertex_when_asked() -> None:
    env = TwoWeightingGame()
    hull = dict(HULL, include_nominal=True)
    centre = RobustMADDPG.from_env(env, robust_cfg(uncertainty=hull))
    nominal = RobustMADDPG.from_env(env, robust_cfg(uncertainty=hull, nature_start="nominal"))
    s = [env.state()]
    # The hull {A = (1, 0), B = (0, 1), nominal = (0.9, 0.1)} has its centroid at
    # (0.633, 0.367); the nominal start puts NOMINAL_START_MASS = 0.95 on (0.9, 0.1)
    # and 0.025 on each other vertex: 0.95 * 0.9 + 0.025 = 0.88 (up to the 0.01-scaled
    # random last layer).
    assert centre.nature_point("agent_0", s)[0] == pytest.approx(1.9 / 3, abs=0.01)
    assert nominal.nature_point("agent_0", s)[0] == pytest.approx(0.88, abs=0.01)
    # Everything but the natures' last bias is initialised alike.
    a, b = all_params(centre), all_params(nominal)
    assert torch.equal(a["actor/agent_0"], b["actor/agent_0"])
    # A box's nature starts at the nominal point either way.
    box = {"shape": "box", "radii": 0.2}
    w = RobustMADDPG.from_env(env, robust_cfg(uncertainty=box, nature_start="nominal"))
    assert w.nature_point("agent_0", s) == pytest.approx([0.9, 0.1], abs=0.01)
    # A hull without the nominal vertex, or an unknown start, is a one-line error.
    with pytest.raises(ValueError, match="include_nominal = true"):
        robust_cfg(nature_start="nominal")
    with pytest.raises(ValueError, match="nature_start must be one of"):
        robust_cfg(nature_start="middle")


def test_an_exact_nature_plays_the_worst_case_of_the_term_critic() -> None:
    env = TwoWeightingGame(offset_range=0.5)
    learner = RobustMADDPG.from_env(
        env, robust_cfg(nature_mode="exact", learning_starts=50, buffer_size=300)
    )
    before = all_params(learner)
    train(learner, env, 200)
    after = all_params(learner)
    # No nature network learns; the term critic does.
    assert torch.equal(after["nature/agent_0"], before["nature/agent_0"])
    assert not torch.equal(after["term_critic/agent_0"], before["term_critic/agent_0"])
    batch = learner.sample_batch(64)
    for agent in learner.learning:
        t_now = learner.current_terms(batch, agent).numpy()
        ws = learner.weight_sets[agent]
        w = ws.vertices[np.argmin(t_now @ ws.vertices.T, axis=1)]  # a hull's worst vertex
        stored = batch.extras["terms"][agent].numpy()
        expected = np.sum(w * stored, axis=1).astype(np.float32)
        assert np.array_equal(learner.reward_for(batch, agent).numpy(), expected)
        # A term critic that expects a large loss in one term makes nature play the
        # vertex that weights only that term: the reward is that stored term.
        last = learner.term_critics[agent].head.net[-1]
        for k in (0, 1):
            with torch.no_grad():
                last.bias[k] -= 1e3
            got = learner.reward_for(batch, agent).numpy()
            assert np.array_equal(got, stored[:, k].astype(np.float32)), k
            with torch.no_grad():
                last.bias[k] += 1e3
    with pytest.raises(ValueError, match="'exact' nature has no network"):
        learner.nature_point("agent_0", [env.state()])
    with pytest.raises(ValueError, match="needs nature_target = 'current'"):
        robust_cfg(nature_mode="exact", nature_target="replay")
    with pytest.raises(ValueError, match="nature_mode must be one of"):
        robust_cfg(nature_mode="oracle")


def test_a_per_sample_nature_charges_each_sample_the_worst_case_of_its_own_terms() -> None:
    env = TwoWeightingGame(offset_range=0.5)
    learner = RobustMADDPG.from_env(
        env, robust_cfg(nature_mode="per_sample", learning_starts=50, buffer_size=300)
    )
    assert not learner.term_critics  # nothing to predict: nature reads the stored terms
    before = all_params(learner)
    train(learner, env, 200)
    assert torch.equal(all_params(learner)["nature/agent_0"], before["nature/agent_0"])
    batch = learner.sample_batch(64)
    for agent in learner.learning:
        ws = learner.weight_sets[agent]
        stored = batch.extras["terms"][agent].numpy()
        worst = np.min(stored @ ws.vertices.T, axis=1)  # a hull's worst vertex per sample
        got = learner.reward_for(batch, agent).numpy()
        assert np.allclose(got, worst.astype(np.float32), atol=1e-6)
    with pytest.raises(ValueError, match="'per_sample' nature has no network"):
        learner.nature_point("agent_0", [env.state()])


def test_a_checkpoint_from_before_a_config_field_loads_with_its_default(tmp_path: Path) -> None:
    env = TwoWeightingGame()
    learner = RobustMADDPG.from_env(env, robust_cfg(learning_starts=20))
    train(learner, env, 40)
    path = learner.save(tmp_path / "old.pt", include_buffer=False)
    # Rewrite it as a checkpoint written before nature_start and nature_mode existed.
    data = load_checkpoint(path)
    for key in ("nature_start", "nature_mode"):
        del data["config"][key]
    save_checkpoint(path, {k: v for k, v in data.items() if k not in ("format", "version")})
    old = RobustMADDPG.from_checkpoint(path, env)
    assert (old.config.nature_start, old.config.nature_mode) == ("centre", "network")
    assert torch.equal(all_params(old)["actor/agent_0"], all_params(learner)["actor/agent_0"])
    # Into a learner that asks for another value of a field it predates: refused.
    exact = RobustMADDPG.from_env(env, robust_cfg(learning_starts=20, nature_mode="exact"))
    with pytest.raises(ValueError, match="config mismatch at nature_mode"):
        exact.load(path)


def test_a_soft_min_nature_mixes_the_vertices_by_the_softmax_of_the_term_critic() -> None:
    env = TwoWeightingGame(offset_range=0.5)
    tau = 0.3
    learner = RobustMADDPG.from_env(
        env, robust_cfg(nature_mode="soft_min", nature_temperature=tau, learning_starts=50,
                        buffer_size=300),
    )  # fmt: skip
    before = all_params(learner)
    train(learner, env, 200)
    after = all_params(learner)
    assert torch.equal(after["nature/agent_0"], before["nature/agent_0"])  # no network learns
    assert not torch.equal(after["term_critic/agent_0"], before["term_critic/agent_0"])
    batch = learner.sample_batch(64)
    for agent in learner.learning:
        q = learner.current_terms(batch, agent).numpy() @ learner.weight_sets[agent].vertices.T
        # HULL's vertices are A = (1, 0) and B = (0, 1): p_A = sigmoid((Q_B - Q_A) / tau).
        p_a = 1 / (1 + np.exp(-(q[:, 1] - q[:, 0]) / tau))
        stored = batch.extras["terms"][agent].numpy()
        expected = p_a * stored[:, 0] + (1 - p_a) * stored[:, 1]
        got = learner.reward_for(batch, agent).numpy()
        assert np.allclose(got, expected.astype(np.float32), atol=1e-6)
        assert p_a.max() < 0.999 and np.ptp(p_a) > 0.1  # mixed, and by the sample's state
    # tau -> 0 is the exact nature, sample for sample.
    learner.config.nature_temperature = 1e-12
    exact = dataclasses.replace(learner.config, nature_mode="exact")
    twin = RobustMADDPG.from_env(env, exact)
    for agent in learner.learning:
        twin.term_critics[agent].load_state_dict(learner.term_critics[agent].state_dict())
        for a in learner.agents:
            twin.actors[a].load_state_dict(learner.actors[a].state_dict())
        assert np.array_equal(
            learner.reward_for(batch, agent).numpy(), twin.reward_for(batch, agent).numpy()
        )
    with pytest.raises(ValueError, match="'soft_min' nature has no network"):
        learner.nature_point("agent_0", [env.state()])
    with pytest.raises(ValueError, match="needs nature_target = 'current'"):
        robust_cfg(nature_mode="soft_min", nature_target="replay")
    with pytest.raises(ValueError, match="nature_temperature must be > 0"):
        robust_cfg(nature_mode="soft_min", nature_temperature=0.0)
    with pytest.raises(ValueError, match="not a hull"):
        robust_cfg(nature_mode="soft_min", uncertainty={"shape": "box", "radii": 0.1})


def test_an_annealed_nature_rate_moves_geometrically_and_holds() -> None:
    cfg = robust_cfg(nature_lr=1e-4, nature_lr_final=1e-2, nature_lr_updates=100)
    assert nature_lr_at(cfg, 0) == pytest.approx(1e-4)
    assert nature_lr_at(cfg, 50) == pytest.approx(1e-3)  # half way: the geometric mean
    assert nature_lr_at(cfg, 25) == pytest.approx(10**-3.5)
    assert nature_lr_at(cfg, 100) == nature_lr_at(cfg, 10_000) == pytest.approx(1e-2)
    assert nature_lr_at(robust_cfg(nature_lr=1e-4), 500) == 1e-4  # no annealing
    # The learner sets it before each nature step: with SGD (step = lr * gradient) a run
    # annealed from lr to lr is bit for bit the plain run, and a real schedule differs.
    kw: dict[str, Any] = dict(learning_starts=50, nature_optimizer="sgd", nature_lr=0.05)
    runs = {}
    for name, extra in (("plain", {}), ("flat", dict(nature_lr_final=0.05, nature_lr_updates=7)),
                        ("annealed", dict(nature_lr_final=0.5, nature_lr_updates=100))):  # fmt: skip
        learner = RobustMADDPG.from_env(env := TwoWeightingGame(offset_range=0.5),
                                        robust_cfg(**kw, **extra))  # fmt: skip
        train(learner, env, 150)
        runs[name] = all_params(learner)
        last = learner.updates - 1
        assert learner.nature_opts["agent_0"].param_groups[0]["lr"] == pytest.approx(
            nature_lr_at(learner.config, last)
        )
    assert all(torch.equal(v, runs["flat"][k]) for k, v in runs["plain"].items())
    assert not torch.equal(runs["annealed"]["nature/agent_0"], runs["plain"]["nature/agent_0"])
    for bad, msg in ((dict(nature_lr_final=-1.0), "nature_lr_final must be >= 0"),
                     (dict(nature_lr_final=1e-3), "needs nature_lr_updates >= 1"),
                     (dict(nature_lr_updates=-1), "nature_lr_updates must be >= 0"),
                     (dict(nature_lr_final=1e-3, nature_lr_updates=5, nature_mode="exact"),
                      "has no network")):  # fmt: skip
        with pytest.raises(ValueError, match=msg):
            robust_cfg(**bad)
