"""M3DDPG (Li et al., AAAI 2019): minimax multi-agent DDPG.

MADDPG in which every agent ``i`` plans against the worst the *other* agents
could do near their actions: its critic target and its actor update evaluate
``Q_i`` at the others' actions moved adversarially,

    Q_i(x, a_i, a_{-i} + delta_{-i}),   delta_{-i} ~ argmin_{|delta_j| <= epsilon} Q_i,

and the inner minimisation is linearised, one gradient step of size
``epsilon`` (the paper's multi-agent adversarial learning):

    delta_j = -epsilon * g_j / ||g_j||,   g_j = dQ_i / da_j   for every j != i,

normalised per agent and per sample over that agent's action dimensions, as
the authors' implementation does (so with one-dimensional actions the step is
``-epsilon * sign(g_j)``, the exact minimiser over the interval when ``Q_i``
is monotone there). In the target the gradient is the target critic's at
``(x', mu'(o'))``; in the actor update the critic's at
``(x, mu_i(o_i), a_{-i})``, the others' actions from the replay batch as in
MADDPG. The moved actions are clipped to the actors' box [-1, 1]: the critic
has never seen an action outside it. The agent's own action is never moved.

With ``epsilon = 0`` every step above still runs and moves nothing, so the
learner is MADDPG bit for bit (same seed, same parameters after any number of
updates): the tests hold it to that.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import torch

from robust_marl.algos.configs import M3DDPGConfig, MADDPGConfig
from robust_marl.algos.maddpg import MADDPG
from robust_marl.common.buffers import MultiAgentBatch
from robust_marl.common.nets import CentralCritic, ObsTensor
from robust_marl.errors import ConfigError

__all__ = ["M3DDPG", "M3DDPGConfig"]

#: Guards the normalisation of a zero gradient (the step is then zero, not NaN).
GRAD_NORM_FLOOR = 1e-12


class M3DDPG(MADDPG):
    """MADDPG whose critic targets and actor updates face the others' worst nearby
    actions (module docstring). Build it like MADDPG, with an :class:`M3DDPGConfig`."""

    kind = "M3DDPG"
    config_cls = M3DDPGConfig
    config: M3DDPGConfig

    def _checked_config(self, config: MADDPGConfig | None, agents: Sequence[str]) -> M3DDPGConfig:
        config = M3DDPGConfig() if config is None else config
        if not isinstance(config, M3DDPGConfig):
            raise ConfigError("M3DDPG needs an M3DDPGConfig (MADDPG's fields and epsilon)")
        return config

    def worst_others(
        self,
        critic: CentralCritic,
        x: list[ObsTensor],
        actions: Mapping[str, torch.Tensor],
        agent: str,
    ) -> dict[str, torch.Tensor]:
        """``actions`` with every agent but ``agent`` moved one normalised gradient step
        of size ``epsilon`` down ``critic``; no gradient flows through the moves."""
        eps = self.config.epsilon
        others = [a for a in self.agents if a != agent]
        leaves = {a: actions[a].detach().requires_grad_(a in others) for a in self.agents}
        with torch.enable_grad():
            q = critic(x, self.joint_action(leaves))
            grads = torch.autograd.grad(q.sum(), [leaves[a] for a in others])
        out = dict(actions)
        for a, g in zip(others, grads, strict=True):
            unit = g / g.norm(dim=-1, keepdim=True).clamp_min(GRAD_NORM_FLOOR)
            out[a] = (actions[a].detach() - eps * unit).clamp(-1.0, 1.0)
        return out

    def target_next_actions(
        self, batch: MultiAgentBatch, agent: str, next_actions: Mapping[str, torch.Tensor]
    ) -> dict[str, torch.Tensor]:
        """MADDPG's target at the others' worst next actions under ``Q'_i``."""
        x_next = self.critic_inputs(batch, nxt=True)
        return self.worst_others(self.target_critics[agent], x_next, next_actions, agent)

    def actor_loss(self, batch: MultiAgentBatch, agent: str) -> torch.Tensor:
        """``-Q_i(x, mu_i(o_i), a_{-i} + delta_{-i})``, the moves taken at ``mu_i(o_i)``."""
        x = self.critic_inputs(batch, nxt=False)
        own = self.actors[agent](batch.obs[agent])
        actions = dict(batch.actions)
        actions[agent] = own.detach()
        moved = self.worst_others(self.critics[agent], x, actions, agent)
        moved[agent] = own
        return -self.critics[agent](x, self.joint_action(moved)).mean()
