"""The particle environments (``mpe2``) with their rewards split into named terms.

The robust MARL paper (Zhang et al., NeurIPS 2020) compared the robust
actor-critic with MADDPG on the multi-agent particle environments under reward
uncertainty. Its uncertainty is over the reward; here, as in the racing envs,
the reward of an agent is a weighting of named *terms* that the scenario
computes anyway, and an uncertainty set is a set of weightings
(:mod:`robust_marl.robust.weight_sets`).

:class:`MPETerms` wraps an ``mpe2`` parallel env (continuous actions) and, after
every step, reads the world to fill ``info[agent]["reward_terms"]``; the reward
it returns is ``sum_k w_k t_k`` with the given nominal weights, summed in term
order (so a singleton robust learner sees the same scalars). The scenarios:

* ``simple_spread`` (cooperative navigation): ``cover`` = minus the sum over
  landmarks of the nearest agent's distance (shared), ``collide`` = minus the
  number of other agents touching this one. mpe2's own reward with its
  default ``local_ratio = 0.5`` is ``0.5 cover + 0.5 collide``, the nominal.
* ``simple_adversary`` (physical deception): for the good agents ``goal`` =
  minus the nearest good agent's distance to the goal landmark and
  ``deceive`` = the adversaries' summed distance to it (mpe2's reward is
  ``goal + deceive``); for the adversary ``goal`` = minus its own distance to
  the goal and ``deceive`` = 0 (mpe2's reward is ``goal``).

Each term is recomputed from positions with the scenario's own formulas; a test
checks the nominal weighting reproduces mpe2's reward.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces

from robust_marl.common.wrappers import ParallelEnvWrapper
from robust_marl.errors import ConfigError

SCENARIOS: dict[str, tuple[str, ...]] = {
    "simple_spread": ("cover", "collide"),
    "simple_adversary": ("goal", "deceive"),
}
#: mpe2's own rewards as weightings of the terms.
MPE_NOMINAL: dict[str, dict[str, float]] = {
    "simple_spread": {"cover": 0.5, "collide": 0.5},
    "simple_adversary": {"goal": 1.0, "deceive": 1.0},
}


def _dist(a: Any, b: Any) -> float:
    return float(np.sqrt(np.sum(np.square(a.state.p_pos - b.state.p_pos))))


def _spread_terms(world: Any) -> dict[str, dict[str, float]]:
    cover = -sum(min(_dist(a, lm) for a in world.agents) for lm in world.landmarks)
    out = {}
    for ag in world.agents:
        hits = sum(1 for o in world.agents if o is not ag and _dist(o, ag) < o.size + ag.size)
        out[ag.name] = {"cover": float(cover), "collide": -float(hits)}
    return out


def _adversary_terms(world: Any) -> dict[str, dict[str, float]]:
    good = [a for a in world.agents if not a.adversary]
    bad = [a for a in world.agents if a.adversary]
    goal = -min(_dist(a, a.goal_a) for a in good)
    deceive = sum(_dist(a, a.goal_a) for a in bad)
    out = {}
    for ag in world.agents:
        if ag.adversary:
            out[ag.name] = {"goal": -_dist(ag, ag.goal_a), "deceive": 0.0}
        else:
            out[ag.name] = {"goal": float(goal), "deceive": float(deceive)}
    return out


TERM_FNS = {"simple_spread": _spread_terms, "simple_adversary": _adversary_terms}


def make_mpe(scenario: str, **kwargs: Any) -> Any:
    """The ``mpe2`` parallel env of ``scenario`` with continuous actions."""
    if scenario == "simple_spread":
        from mpe2 import simple_spread_v3 as mod
    elif scenario == "simple_adversary":
        from mpe2 import simple_adversary_v3 as mod
    else:
        raise ConfigError(f"unknown mpe scenario {scenario!r}; use one of {sorted(SCENARIOS)}")
    return mod.parallel_env(continuous_actions=True, **kwargs)


class MPETerms(ParallelEnvWrapper):
    """An ``mpe2`` scenario whose infos carry named reward terms (module docstring).

    ``weights`` is the env's reward as a term weighting (default: mpe2's own,
    :data:`MPE_NOMINAL`); ``agent_weights`` overrides it per agent (an arena
    that pays some agents differently). Everything else is forwarded.
    """

    metadata: ClassVar[dict[str, Any]] = {"name": "mpe_terms_v0", "render_modes": []}

    def __init__(
        self,
        scenario: str,
        weights: Mapping[str, float] | None = None,
        agent_weights: Mapping[str, Mapping[str, float]] | None = None,
        **kwargs: Any,
    ) -> None:
        if scenario not in SCENARIOS:
            raise ConfigError(f"unknown mpe scenario {scenario!r}; use one of {sorted(SCENARIOS)}")
        self.scenario = scenario
        self.term_names = SCENARIOS[scenario]
        super().__init__(make_mpe(scenario, **kwargs))
        base = dict(MPE_NOMINAL[scenario] if weights is None else weights)
        self.weights = {a: self._check(base, "weights") for a in self.possible_agents}
        for a, w in (agent_weights or {}).items():
            if a not in self.weights:
                raise ConfigError(f"agent_weights: unknown agent {a!r}; {self.possible_agents}")
            self.weights[a] = self._check(w, f"agent_weights[{a!r}]")
        space = self.env.state_space
        self.state_space = spaces.Box(-np.inf, np.inf, space.shape, np.float32)

    def _check(self, w: Mapping[str, float], what: str) -> dict[str, float]:
        unknown = sorted(set(w) - set(self.term_names))
        if unknown:
            raise ConfigError(f"{what}: unknown term(s) {unknown}; terms are {self.term_names}")
        return {k: float(w.get(k, 0.0)) for k in self.term_names}

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
        """Reset the mpe2 env; observations and infos pass through unchanged."""
        obs, infos = self.env.reset(seed=seed, options=options)
        self.agents = list(self.env.agents)
        return obs, infos

    def step(self, actions: Mapping[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """Step mpe2; each agent's reward is its weighting of the terms in ``info["reward_terms"]``.

        mpe2's own reward is dropped: with the nominal weights the sum equals it.
        """
        obs, _, terms, truncs, infos = self.env.step(dict(actions))
        tables = TERM_FNS[self.scenario](self.env.unwrapped.world)
        rewards: dict[str, float] = {}
        out_infos: dict[str, dict[str, Any]] = {}
        for a in terms:
            table = tables[a]
            w = self.weights[a]
            rewards[a] = sum(w[k] * table[k] for k in self.term_names)
            out_infos[a] = {**infos.get(a, {}), "reward_terms": table}
        self.agents = list(self.env.agents)
        return obs, rewards, terms, truncs, out_infos
