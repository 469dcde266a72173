"""MPETerms: the nominal weighting of the terms is mpe2's reward, exactly; arenas reweight."""

from __future__ import annotations

import numpy as np
import pytest

from robust_marl.common.mpe_terms import MPE_NOMINAL, SCENARIOS, MPETerms, make_mpe


@pytest.mark.parametrize("scenario", sorted(SCENARIOS))
def test_nominal_terms_reproduce_mpe2_rewards(scenario: str) -> None:
    ours, theirs = MPETerms(scenario, N=2, max_cycles=15), make_mpe(scenario, N=2, max_cycles=15)
    ours.reset(seed=4)
    theirs.reset(seed=4)
    rng = np.random.default_rng(0)
    arena = MPETerms(scenario, weights={SCENARIOS[scenario][0]: 2.0}, N=2, max_cycles=15)
    arena.reset(seed=4)
    steps, collided = 0, False
    while ours.agents:
        act = {a: rng.uniform(0, 1, 5).astype(np.float32) for a in ours.agents}
        _, r, _, trunc, info = ours.step(act)
        _, r2, _, _, _ = theirs.step(act)
        _, r3, _, _, info3 = arena.step(act)
        steps += 1
        for a in r:
            assert r[a] == r2[a]  # bit for bit: the same formulas in the same order
            t = info[a]["reward_terms"]
            assert set(t) == set(SCENARIOS[scenario])
            assert t == info3[a]["reward_terms"]  # the weights never change the dynamics
            assert r3[a] == 2.0 * t[SCENARIOS[scenario][0]]
            collided |= t.get("collide", 0.0) < 0
    assert steps == 15 and all(trunc.values())
    w = MPE_NOMINAL[scenario]
    assert sum(w.values()) > 0


def test_bad_weights_are_named() -> None:
    with pytest.raises(ValueError, match="unknown term"):
        MPETerms("simple_spread", weights={"speed": 1.0})
    with pytest.raises(ValueError, match="unknown mpe scenario"):
        MPETerms("simple_tagg")
    with pytest.raises(ValueError, match="unknown agent"):
        MPETerms("simple_spread", agent_weights={"agent_9": {"cover": 1.0}})
