"""A one-state, two-agent continuous game with two candidate reward weightings.

Agent ``i`` plays ``a_i`` in [-1, 1]; its two reward terms are

    t_ik(a) = -alpha_k * (a_i - c_ik - kappa * a_j)^2,   k = 1, 2,

and the env rewards it with the nominal weighting ``w . t_i`` (default
``w = (0.9, 0.1)``). One step per episode (terminated), so ``Q_i = E[r_i]``.
With ``offset_range > 0`` every episode draws an offset ``g`` that shifts all
centres; agents observe ``(g,)`` and ``state()`` is ``(g, -g)``, so policies and
natures see a varying input (used by the reduction-to-MADDPG test). The
analytic answers below are for ``offset_range = 0``.
Write ``b_i = a_i - kappa * a_j``; both answers are linear systems in ``a``:

* nominal Nash equilibrium: each agent maximises ``w . t_i``, a weighted
  least-squares point: ``b_i = (w_1 alpha_1 c_i1 + w_2 alpha_2 c_i2) / (w_1 alpha_1 + w_2 alpha_2)``;
* robust (max-min) equilibrium over the hull of the weightings (1, 0) and
  (0, 1): ``max min(t_i1, t_i2)`` sits where the two parabolas cross between
  their peaks, ``sqrt(alpha_1) |b_i - c_i1| = sqrt(alpha_2) |b_i - c_i2|``, so
  ``b_i = (sqrt(alpha_1) c_i1 + sqrt(alpha_2) c_i2) / (sqrt(alpha_1) + sqrt(alpha_2))``.
  Nature's saddle point ``(v, 1 - v)`` makes that point the maximiser of
  ``v t_i1 + (1 - v) t_i2``: ``v = sqrt(alpha_2) / (sqrt(alpha_1) + sqrt(alpha_2))``
  (2/3 for the default curvatures (1, 4)), not the hull's centre (1/2), so a
  nature that did not learn would give a different answer.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from robust_marl.common.toy_envs import SharedSpacesEnv

TERM_NAMES = ("first", "second")


def _rewards_and_infos(
    t: np.ndarray, agents: list[str], nominal: tuple[float, ...]
) -> tuple[dict[str, float], dict[str, dict[str, Any]]]:
    """Each agent's reward terms (its ``t`` row) as step info, and its reward: the env's
    own weighted sum of the terms, in term order."""
    infos: dict[str, dict[str, Any]] = {}
    rewards: dict[str, float] = {}
    for i, ag in enumerate(agents):
        table = {k: float(t[i, j]) for j, k in enumerate(TERM_NAMES)}
        infos[ag] = {"reward_terms": table}
        rewards[ag] = sum(w * table[k] for w, k in zip(nominal, TERM_NAMES, strict=True))
    return rewards, infos


class TwoAgentLineGame(SharedSpacesEnv):
    """What both games share: two agents, each playing and observing one number in
    [-1, 1]; ``state()`` is the observed number and its negation; a step's rewards are
    the nominal weighting of its term table."""

    def __init__(self, nominal: tuple[float, ...] = (1.0,)) -> None:
        self.nominal = tuple(float(w) for w in nominal)
        self.np_random = np.random.default_rng()
        self.possible_agents = ["agent_0", "agent_1"]
        self.agents: list[str] = []
        self._obs_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self._act_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.state_space = spaces.Box(-1.0, 1.0, (2,), np.float32)

    def observed(self) -> float:
        """The number every agent observes now."""
        raise NotImplementedError

    def state(self) -> np.ndarray:
        x = self.observed()
        return np.array([x, -x], np.float32)

    def _obs(self) -> dict[str, np.ndarray]:
        return {a: np.array([self.observed()], np.float32) for a in self.possible_agents}

    def _start(self, seed: int | None) -> None:
        if seed is not None:
            self.np_random = np.random.default_rng(seed)
        self.agents = list(self.possible_agents)

    def _joint_action(self, actions: dict[str, np.ndarray]) -> np.ndarray:
        a = np.array([float(np.asarray(actions[ag]).reshape(-1)[0]) for ag in self.possible_agents])
        return np.clip(a, -1.0, 1.0)

    def _step_result(
        self, t: np.ndarray, agents: list[str], terminated: bool, truncated: bool
    ) -> tuple[dict, dict, dict, dict, dict]:
        rewards, infos = _rewards_and_infos(t, agents, self.nominal)
        return self._finish_step(rewards, infos, agents, terminated, truncated)

    def _finish_step(
        self,
        rewards: dict[str, float],
        infos: dict[str, dict[str, Any]],
        agents: list[str],
        terminated: bool,
        truncated: bool,
    ) -> tuple[dict, dict, dict, dict, dict]:
        return (
            self._obs(),
            rewards,
            dict.fromkeys(agents, terminated),
            dict.fromkeys(agents, truncated),
            infos,
        )


class TwoWeightingGame(TwoAgentLineGame):
    """See the module docstring; infos carry ``reward_terms`` like the racing envs."""

    metadata: ClassVar[dict[str, Any]] = {"name": "two_weighting_game_v0", "render_modes": []}

    def __init__(
        self,
        centers: tuple[tuple[float, float], tuple[float, float]] = ((0.6, -0.4), (-0.5, 0.3)),
        kappa: float = 0.3,
        alphas: tuple[float, float] = (1.0, 4.0),
        nominal: tuple[float, float] = (0.9, 0.1),
        offset_range: float = 0.0,
    ) -> None:
        super().__init__(nominal)
        self.centers = np.asarray(centers, dtype=np.float64)
        self.kappa = float(kappa)
        self.alphas = np.asarray(alphas, dtype=np.float64)
        self.offset_range = float(offset_range)
        self._g = 0.0

    def observed(self) -> float:
        return self._g

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        self._start(seed)
        if self.offset_range > 0:
            self._g = float(self.np_random.uniform(-self.offset_range, self.offset_range))
        return self._obs(), {a: {} for a in self.agents}

    def terms(self, a: np.ndarray) -> np.ndarray:
        """Term vectors ``(2 agents, 2 terms)`` for the joint action ``a`` (shape (2,))."""
        own = a[:, None]
        other = a[::-1, None]
        return -self.alphas * (own - self.centers - self._g - self.kappa * other) ** 2

    def step(self, actions: dict[str, np.ndarray]) -> tuple[dict, dict, dict, dict, dict]:
        t = self.terms(self._joint_action(actions))
        agents = list(self.agents)
        self.agents = []
        return self._step_result(t, agents, terminated=True, truncated=False)


def nominal_equilibrium(game: TwoWeightingGame) -> np.ndarray:
    """Nash equilibrium of the nominal game."""
    wa = np.asarray(game.nominal) * game.alphas
    return _solve(game.centers @ wa / wa.sum(), game.kappa)


def robust_equilibrium(game: TwoWeightingGame) -> np.ndarray:
    """Max-min equilibrium over the hull of the two weightings."""
    r = np.sqrt(game.alphas)
    return _solve(game.centers @ r / r.sum(), game.kappa)


def robust_nature(game: TwoWeightingGame) -> float:
    """Nature's saddle-point weight on the first term."""
    r = np.sqrt(game.alphas)
    return float(r[1] / r.sum())


def _solve(offsets: np.ndarray, kappa: float) -> np.ndarray:
    # a_0 - kappa a_1 = o_0, a_1 - kappa a_0 = o_1.
    return np.linalg.solve(np.array([[1.0, -kappa], [-kappa, 1.0]]), offsets)


class AlternatingGame(TwoAgentLineGame):
    """A two-state game that bootstraps: the state alternates 0, 1, 0, ... whatever
    the agents do, and episodes are *truncated* (never terminated) after ``horizon``
    steps, so a critic must learn ``gamma Q'`` for a stationary answer.

    In state ``s`` agent ``i``'s terms are the stage game of :class:`TwoWeightingGame`
    with the state's own centres, curvatures ``alphas[s]`` and a constant ``bonus[s]``
    added to both terms, ``t_ik = bonus_s - alpha_sk (a_i - c_sik - kappa a_j)^2``.
    Agents observe ``(+1,)`` in state 0 and ``(-1,)`` in state 1; ``state()`` is
    ``(x, -x)``. Because transitions ignore the actions, the robust Markov game
    splits into its stage games: in state ``s`` the robust equilibrium and nature's
    saddle weight are the stage game's (closed forms of the module docstring), the
    stage value is ``v_s = bonus_s - alpha_s1 alpha_s2 d^2 / (sqrt(alpha_s1) +
    sqrt(alpha_s2))^2`` with ``d = c_si2 - c_si1``, and the robust values solve
    ``V(0) = v_0 + gamma V(1)``, ``V(1) = v_1 + gamma V(0)``. The curvatures are
    swapped between the states, so nature's saddle weights differ (2/3 and 1/3): a
    nature that read ``s'`` instead of ``s`` would pick the other state's weight.
    """

    metadata: ClassVar[dict[str, Any]] = {"name": "alternating_game_v0", "render_modes": []}

    def __init__(
        self,
        centers: tuple = (((0.6, -0.4), (-0.5, 0.3)), ((-0.4, 0.5), (0.4, -0.3))),
        alphas: tuple = ((1.0, 4.0), (4.0, 1.0)),
        bonus: tuple[float, float] = (0.5, -0.5),
        kappa: float = 0.3,
        nominal: tuple[float, float] = (0.9, 0.1),
        horizon: int = 6,
    ) -> None:
        super().__init__(nominal)
        self.centers = np.asarray(centers, dtype=np.float64)  # (state, agent, term)
        self.alphas = np.asarray(alphas, dtype=np.float64)  # (state, term)
        self.bonus = np.asarray(bonus, dtype=np.float64)
        self.kappa = float(kappa)
        self.horizon = int(horizon)
        self._s = 0
        self._t = 0

    def state_sign(self, s: int) -> float:
        return 1.0 if s == 0 else -1.0

    def observed(self) -> float:
        return self.state_sign(self._s)

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        self._start(seed)
        self._s = int(self.np_random.integers(2))
        self._t = 0
        return self._obs(), {a: {} for a in self.agents}

    def terms(self, a: np.ndarray, s: int) -> np.ndarray:
        """Term vectors ``(2 agents, 2 terms)`` in state ``s`` for the joint action ``a``."""
        own = a[:, None]
        other = a[::-1, None]
        gap = own - self.centers[s] - self.kappa * other
        return self.bonus[s] - self.alphas[s] * gap**2

    def step(self, actions: dict[str, np.ndarray]) -> tuple[dict, dict, dict, dict, dict]:
        t = self.terms(self._joint_action(actions), self._s)
        self._s = 1 - self._s
        self._t += 1
        agents = list(self.agents)
        done = self._t >= self.horizon
        if done:
            self.agents = []
        return self._step_result(t, agents, terminated=False, truncated=done)

    def robust_equilibrium(self, s: int) -> np.ndarray:
        """The stage game's max-min joint action in state ``s``."""
        r = np.sqrt(self.alphas[s])
        return _solve(self.centers[s] @ r / r.sum(), self.kappa)

    def robust_nature(self, s: int) -> float:
        """Nature's saddle-point weight on the first term in state ``s``."""
        r = np.sqrt(self.alphas[s])
        return float(r[1] / r.sum())

    def stage_values(self, s: int) -> np.ndarray:
        """Each agent's robust stage value in state ``s`` (closed form)."""
        a1, a2 = self.alphas[s]
        d = self.centers[s, :, 1] - self.centers[s, :, 0]
        return self.bonus[s] - a1 * a2 * d**2 / (np.sqrt(a1) + np.sqrt(a2)) ** 2

    def robust_values(self, gamma: float) -> np.ndarray:
        """``V[s, agent]``: the robust values of the infinite-horizon game."""
        v0, v1 = self.stage_values(0), self.stage_values(1)
        den = 1.0 - gamma**2
        return np.stack([(v0 + gamma * v1) / den, (v1 + gamma * v0) / den])


def settled_actions(learner: Any, env: ParallelEnv, steps: int) -> tuple[np.ndarray, list[float]]:
    """Train ``steps`` env steps in 10 chunks; the mean action of every agent (and, for a
    robust learner, its nature's weight) over the last 3 chunks, where a learner that
    settled no longer moves."""
    from robust_marl.common.training import train
    from robust_marl.robust.learner import RobustMADDPG

    acts, natures = [], []
    for chunk in range(10):
        train(learner, env, steps * (chunk + 1) // 10)
        if chunk >= 7:
            obs, _ = env.reset()
            a = learner.act(obs)
            acts.append([float(a[ag][0]) for ag in learner.agents])
            if isinstance(learner, RobustMADDPG):
                natures.append(
                    [learner.nature_point(ag, [env.state()])[0] for ag in learner.learning]
                )
    return np.mean(acts, axis=0), list(np.mean(natures, axis=0)) if natures else []
