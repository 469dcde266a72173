"""Robust evaluation: exact scores for a known policy, a trained nature near the exact worst case."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pytest

from robust_marl.common.episodes import EpisodeRecord
from robust_marl.robust.robust_scores import mean_ci95, robust_evaluate, robust_scores
from robust_marl.robust.weight_sets import BoxWeightSet, HullWeightSet, make_weight_set

from .games import TERM_NAMES, TwoWeightingGame

NOMINAL = {"first": 0.9, "second": 0.1}
HULL = {"shape": "hull", "vertices": {"A": {"first": 1.0}, "B": {"second": 1.0}}}


class ConstantPolicy:
    """Plays fixed actions, whatever it observes."""

    def __init__(self, actions: dict[str, float]) -> None:
        self.actions = actions

    def act(self, obs: dict[str, Any], explore: bool = False) -> dict[str, np.ndarray]:
        return {a: np.array([self.actions[a]], np.float32) for a in obs}


def test_scores_are_exact_and_ordered() -> None:
    env = TwoWeightingGame(offset_range=0.5)
    policy = ConstantPolicy({"agent_0": 0.0, "agent_1": 0.1})
    ws = make_weight_set(HULL, TERM_NAMES, NOMINAL)
    out = robust_evaluate(
        policy, env, {"agent_0": ws, "agent_1": ws}, episodes=40, seed=100,
        nature_episodes=200, nature_steps=400, nature_hidden=(32,), info_keys=(),
    )  # fmt: skip
    json.dumps(out)  # plain JSON
    assert out["term_names"] == ["first", "second"]
    # Recompute every number from the game's own terms.
    ref = TwoWeightingGame(offset_range=0.5)
    terms = []
    for k in range(40):
        ref.reset(seed=100 + k)
        terms.append(ref.terms(np.array([0.0, 0.1])))
    t = np.stack(terms)  # (E, agents, 2)
    for i, agent in enumerate(env.possible_agents):
        row = out["agents"][agent]
        ti = t[:, i]
        assert row["nominal"]["mean"] == pytest.approx(np.mean(ti @ [0.9, 0.1]))
        assert row["env_return"]["mean"] == pytest.approx(row["nominal"]["mean"])
        assert row["points"]["A"]["mean"] == pytest.approx(ti[:, 0].mean())
        assert row["points"]["B"]["mean"] == pytest.approx(ti[:, 1].mean())
        assert row["worst_fixed"]["mean"] == pytest.approx(ti.mean(axis=0).min())
        exact = ti.min(axis=1).mean()
        assert row["stepwise_worst"]["mean"] == pytest.approx(exact)
        # The offset decides which term is worse, so the worst fixed reward is
        # strictly better than the state-dependent worst case: nature must read s.
        assert row["worst_fixed"]["mean"] > exact + 0.1
        nat = row["nature"]["mean"]
        assert exact - 1e-9 <= nat < exact + 0.05 * abs(exact), (nat, exact)
        assert row["length"]["mean"] == 1.0
        assert row["nominal"]["ci95"] > 0 and row["nominal"]["n"] == 40


def test_mean_ci95_matches_student_t() -> None:
    r = mean_ci95([1.0, 2.0, 3.0, 4.0])
    # t_{0.975, 3} = 3.182446; sd = 1.290994.
    assert r["mean"] == 2.5 and r["ci95"] == pytest.approx(3.182446 * 1.290994 / 2, rel=1e-5)
    assert r["std"] == pytest.approx(1.290994, rel=1e-6)
    assert mean_ci95([5.0]) == {"mean": 5.0, "std": None, "ci95": None, "n": 1}
    with pytest.raises(ValueError, match="at least one"):
        mean_ci95([])


def test_bad_calls_are_clear_errors() -> None:
    env = TwoWeightingGame()
    policy = ConstantPolicy({"agent_0": 0.0, "agent_1": 0.0})
    ws = make_weight_set(HULL, TERM_NAMES, NOMINAL)
    with pytest.raises(ValueError, match="at least one agent"):
        robust_evaluate(policy, env, {})
    with pytest.raises(ValueError, match="unknown agents"):
        robust_evaluate(policy, env, {"car_9": ws}, nature_episodes=0)
    other = HullWeightSet(("x", "y"), [[1.0, 0.0]])
    with pytest.raises(ValueError, match="same term_names"):
        robust_evaluate(policy, env, {"agent_0": ws, "agent_1": other})
    with pytest.raises(ValueError, match=r"\['lap'\] is missing"):
        robust_evaluate(policy, env, {"agent_0": ws}, nature_episodes=0, info_keys=("lap",))
    with pytest.raises(ValueError, match="lacks term"):
        robust_evaluate(policy, env, {"agent_0": HullWeightSet(("first", "third"), [[1, 0]])})


def test_a_box_over_many_terms_is_scored_without_its_corners() -> None:
    """2**12 corners are never listed: the worst cases of a box are closed-form per term."""
    names = tuple(f"t{k}" for k in range(12))
    ws = BoxWeightSet(names, np.ones(12), 0.5)
    assert ws.point_count() == 4096
    rng = np.random.default_rng(0)
    rec = EpisodeRecord(
        rewards={"a": np.zeros(5)},
        terms={"a": rng.normal(size=(5, 12))},
        term_sums={"a": {}},
        last_info={"a": {}},
        length=5,
        inputs=np.zeros((5, 1)),
    )
    row = robust_scores([rec], {"a": ws})["a"]
    assert row["points"] == {}
    t = rec.terms["a"]
    assert row["worst_fixed"]["mean"] == pytest.approx(
        t.sum(0) @ ws.nominal - 0.5 * np.abs(t.sum(0)).sum()
    )
    assert row["stepwise_worst"]["mean"] == pytest.approx(
        float((t @ ws.nominal - 0.5 * np.abs(t).sum(1)).sum())
    )
