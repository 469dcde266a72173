"""The reward-noise experiment's parts: the noise's support as a box set, jobs, summaries."""

import numpy as np
import pytest
import torch

from robust_marl.common.training import train
from robust_marl.errors import ConfigError
from robust_marl.robust.reward_noise import (
    NOISE_NOMINAL,
    NOISE_TERMS,
    NoiseSettings,
    build_learner,
    evaluate_noisy,
    job_name,
    make_noisy_env,
    noise_uncertainty,
    parse_job,
    summarise_grid,
)
from robust_marl.robust.weight_sets import make_weight_set


def test_the_noise_support_is_a_box_around_the_noisy_reward() -> None:
    ws = make_weight_set(noise_uncertainty(0.6), NOISE_TERMS, NOISE_NOMINAL)
    r = np.array([-3.0, 0.0, 2.5])
    terms = np.stack([r, np.ones(3)], axis=1)
    w, worst = ws.worst_case(terms)
    assert np.allclose(worst, r - 0.6) and np.allclose(w, [[1.0, -0.6]] * 3)
    assert ws.contains(np.array([1.0, 0.6])) and not ws.contains(np.array([1.0, 0.61]))
    assert make_weight_set(noise_uncertainty(0.0), NOISE_TERMS, NOISE_NOMINAL).is_singleton
    with pytest.raises(ConfigError, match="noise radius"):
        noise_uncertainty(-1.0)


def test_a_constant_radius_box_shifts_values_by_radius_over_one_minus_gamma() -> None:
    """Robust policy evaluation on a random MDP, nature at the set's exact worst case
    each step: V_robust = V_nominal - radius / (1 - gamma), closed form."""
    rng = np.random.default_rng(0)
    n, gamma, radius = 6, 0.95, 0.4
    p = rng.dirichlet(np.ones(n), size=n)
    reward = rng.normal(size=n)
    ws = make_weight_set(noise_uncertainty(radius), NOISE_TERMS, NOISE_NOMINAL)
    terms = np.stack([reward, np.ones(n)], axis=1)
    v_nom = np.linalg.solve(np.eye(n) - gamma * p, reward)
    v = np.zeros(n)
    for _ in range(2000):
        v = ws.worst_case(terms)[1] + gamma * p @ v
    assert np.allclose(v, v_nom - radius / (1 - gamma), atol=1e-9)


def test_job_names_round_trip() -> None:
    assert parse_job(job_name("simple_tag", 0.5, "robust")) == ("simple_tag", 0.5, "robust")
    with pytest.raises(ConfigError, match="unknown method"):
        job_name("simple_tag", 0.5, "ppo")
    with pytest.raises(ConfigError, match="bad job name"):
        parse_job("simple_tag/robust")
    with pytest.raises(ConfigError, match="unknown scenario"):
        make_noisy_env("simple_crypto", 0.5, 2.0)


def _settings(steps: int) -> NoiseSettings:
    learner = dict(batch_size=32, learning_starts=50, train_every=5, critic_input="state",
                   actor_hidden=(16,), critic_hidden=(16,))  # fmt: skip
    return NoiseSettings(steps, 2.0, learner, 0.01, 2, 10**9, steps, 1)


def test_the_robust_learner_at_lambda_zero_is_maddpg_bit_for_bit() -> None:
    s = _settings(150)
    nets = {}
    for method in ("maddpg", "robust"):
        env = make_noisy_env("simple_push", 0.0, 2.0)
        lrn = build_learner(method, env, 3, s)
        train(lrn, env, s.steps)
        nets[method] = lrn
    assert nets["maddpg"].updates == nets["robust"].updates > 0
    for a in nets["maddpg"].agents:
        for p, q in zip(nets["maddpg"].actors[a].parameters(),
                        nets["robust"].actors[a].parameters(), strict=True):  # fmt: skip
            assert torch.equal(p, q)


def test_the_robust_learner_takes_the_noise_box_and_evaluation_sees_both_rewards() -> None:
    s = _settings(120)
    env = make_noisy_env("simple_push", 1.0, 2.0)
    lrn = build_learner("robust", env, 0, s)
    ws = lrn.weight_sets["agent_0"]
    assert np.allclose(ws.radii, [0.0, 2.0]) and not ws.is_singleton
    train(lrn, env, s.steps)
    ev = evaluate_noisy(lrn, make_noisy_env("simple_push", 1.0, 2.0), 3, 10**9)
    again = evaluate_noisy(lrn, make_noisy_env("simple_push", 1.0, 2.0), 3, 10**9)
    assert ev == again
    for a in env.possible_agents:
        diff = np.array(ev["noisy"][a]) - np.array(ev["clean"][a])
        assert np.all(np.abs(diff) <= 25 * 2.0) and np.any(diff != 0)


def test_summarise_grid_pairs_seeds_against_maddpg() -> None:
    runs = []
    for seed, (m_score, r_score) in enumerate([(1.0, 2.0), (2.0, 2.5), (0.0, 1.5)]):
        for algo, score in (("maddpg", m_score), ("robust", r_score)):
            runs.append({"scenario": "s", "lam": 1.0, "algo": algo, "seed": seed,
                         "clean": {"good": score}, "noisy": {"good": score - 0.1},
                         "train_seconds": 60.0, "train_cpu_seconds": 30.0})  # fmt: skip
    cell = summarise_grid(runs)["s"]["1"]
    assert cell["methods"]["maddpg"]["clean/good"]["mean"] == pytest.approx(1.0)
    diff = cell["paired"]["robust"]["clean/good"]["diff"]
    assert diff["mean"] == pytest.approx(1.0) and diff["n"] == 3
    assert "maddpg" not in cell["paired"]
    assert cell["methods"]["robust"]["train_minutes"]["mean"] == pytest.approx(1.0)
    assert cell["methods"]["robust"]["train_cpu_minutes"]["mean"] == pytest.approx(0.5)
    # Runs from before CPU time was recorded: no CPU figure rather than a partial one.
    del runs[0]["train_cpu_seconds"]
    assert summarise_grid(runs)["s"]["1"]["methods"]["maddpg"]["train_cpu_minutes"] is None
