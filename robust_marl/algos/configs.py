"""The learners' hyper-parameters: plain dataclasses, importable without torch.

Each learner module re-exports its own (``from robust_marl.algos.ppo import
PPOConfig`` keeps working); they live here so that reading and checking a
preset, or listing them (``race presets``), never loads torch.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Self

from robust_marl.common.cnn_spec import CNNSpec
from robust_marl.common.config_dicts import check_device_name, config_from_dict
from robust_marl.errors import ConfigError

#: The action losses a DAgger student is fitted with (``DAggerConfig.loss``): squared
#: error (the teacher's conditional mean) or absolute error (its conditional median).
DISTILL_LOSSES = ("mse", "l1")


@dataclass
class LearnerConfig:
    """What every learner's config does alike: it is read back from its dict form and
    checks its counts the same way."""

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Self:
        """Inverse of :func:`robust_marl.common.checkpoint.config_to_dict`."""
        return config_from_dict(cls, d)

    @classmethod
    def current_fields(cls, d: Mapping[str, Any]) -> dict[str, Any]:
        """A config's dict form (a checkpoint's, a preset's learner table) with the older
        names it may hold replaced by the current ones; here there are none."""
        return dict(d)

    def check_at_least_one(self, *names: str) -> None:
        """Each of ``names`` is a count that must be >= 1."""
        for name in names:
            if getattr(self, name) < 1:
                raise ConfigError(
                    f"{type(self).__name__}.{name} must be >= 1, got {getattr(self, name)}"
                )


@dataclass
class PolicyGradientConfig(LearnerConfig):
    """The fields PPO and MAPPO share, in the order both list them: rollouts of
    ``num_steps``, GAE, the clipped surrogate and its epochs."""

    num_steps: int = 128
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_coef: float = 0.2
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    update_epochs: int = 10
    num_minibatches: int = 4

    def __post_init__(self) -> None:
        self.check_at_least_one("num_steps", "update_epochs", "num_minibatches")


@dataclass
class PPOConfig(PolicyGradientConfig):
    """Hyper-parameters; a rollout is ``num_steps`` steps of every sub-env."""

    lr: float = 3e-4
    anneal_lr_steps: int = 0  # > 0: lr falls linearly to 0 over this many env steps
    norm_adv: bool = True
    clip_vloss: bool = True
    value_loss: str = "mse"  # "mse" or "huber" (DeepRacer's loss_type)
    hidden: tuple[int, ...] = (64, 64)
    cnn: CNNSpec = field(default_factory=CNNSpec)
    shared_encoder: bool = False
    init_log_std: float = 0.0
    critic_obs: str = ""  # a Dict key only the value function reads ("" = off)
    seed: int = 0
    #: Where the networks run: "cpu", "cuda" ("cuda:N") or "auto" (robust_marl.common.device).
    device: str = "cpu"

    def __post_init__(self) -> None:
        if self.value_loss not in ("mse", "huber"):
            raise ConfigError(
                f"PPOConfig.value_loss must be 'mse' or 'huber', got {self.value_loss!r}"
            )
        super().__post_init__()
        self.hidden = tuple(self.hidden)
        self.cnn = CNNSpec.coerce(self.cnn)
        self.device = check_device_name("PPOConfig", self.device)


@dataclass
class MADDPGConfig(LearnerConfig):
    """Hyper-parameters; the update-to-data ratio is ``updates_per_round / train_every``."""

    gamma: float = 0.95
    tau: float = 0.01
    actor_lr: float = 1e-3
    critic_lr: float = 1e-3
    batch_size: int = 256
    buffer_size: int = 100_000
    learning_starts: int = 1_000  # env steps with uniform random actions, no updates
    train_every: int = 1  # env steps between update rounds
    updates_per_round: int = 1
    noise_std: float = 0.1  # Gaussian exploration noise, in [-1, 1] action units
    grad_clip: float = 0.5  # max gradient norm per network; 0 disables
    # TD3's three fixes (Fujimoto et al. 2018; MATD3, Ackermann et al. 2019), off by default:
    twin_critics: bool = False  # two critics per agent; targets take the smaller
    target_noise: float = 0.0  # clipped Gaussian noise on the target actions (smoothing)
    target_noise_clip: float = 0.5
    policy_delay: int = 1  # critic updates per actor and target update
    critic_input: str = "obs"  # "obs": all observations; "state": env.state()
    actor_hidden: tuple[int, ...] = (64, 64)
    critic_hidden: tuple[int, ...] = (64, 64)
    cnn: CNNSpec = field(default_factory=CNNSpec)
    frozen: tuple[str, ...] = ()  # agents that act but never update
    seed: int = 0
    #: Where the networks run: "cpu", "cuda" ("cuda:N") or "auto" (robust_marl.common.device).
    device: str = "cpu"

    def __post_init__(self) -> None:
        if self.critic_input not in ("obs", "state"):
            raise ConfigError(f"critic_input must be 'obs' or 'state', got {self.critic_input!r}")
        self.check_at_least_one(
            "batch_size", "buffer_size", "train_every", "updates_per_round", "policy_delay"
        )
        if not 0.0 < self.tau <= 1.0:
            raise ConfigError(f"MADDPGConfig.tau must be in (0, 1], got {self.tau}")
        if self.target_noise < 0 or self.target_noise_clip < 0:
            raise ConfigError("MADDPGConfig.target_noise and target_noise_clip must be >= 0")
        self.actor_hidden = tuple(self.actor_hidden)
        self.critic_hidden = tuple(self.critic_hidden)
        self.frozen = tuple(self.frozen)
        self.cnn = CNNSpec.coerce(self.cnn)
        self.device = check_device_name(type(self).__name__, self.device)


@dataclass
class MAPPOConfig(PolicyGradientConfig):
    """Hyper-parameters; a rollout is ``num_steps`` joint env steps."""

    num_steps: int = 512
    actor_lr: float = 3e-4
    critic_lr: float = 1e-3
    norm_adv: bool = True
    clip_vloss: bool = True
    actor_hidden: tuple[int, ...] = (64, 64)
    critic_hidden: tuple[int, ...] = (256, 256)
    cnn: CNNSpec = field(default_factory=CNNSpec)
    share_actor: bool = True
    init_log_std: float = -0.5
    seed: int = 0
    #: Where the networks run: "cpu", "cuda" ("cuda:N") or "auto" (robust_marl.common.device).
    device: str = "cpu"

    def __post_init__(self) -> None:
        super().__post_init__()
        if not 0.0 <= self.gae_lambda <= 1.0 or not 0.0 <= self.gamma <= 1.0:
            raise ConfigError("MAPPOConfig.gamma and gae_lambda must be in [0, 1]")
        self.actor_hidden = tuple(self.actor_hidden)
        self.critic_hidden = tuple(self.critic_hidden)
        self.cnn = CNNSpec.coerce(self.cnn)
        self.device = check_device_name("MAPPOConfig", self.device)


@dataclass
class M3DDPGConfig(MADDPGConfig):
    """MADDPG's config plus ``epsilon``: the size of the adversarial step on every
    other agent's action, in the actors' [-1, 1] units (0: plain MADDPG)."""

    epsilon: float = 0.01

    def __post_init__(self) -> None:
        super().__post_init__()
        if not 0.0 <= self.epsilon <= 2.0:
            raise ConfigError(
                f"M3DDPGConfig.epsilon must be in [0, 2] (actions live in [-1, 1]), "
                f"got {self.epsilon}"
            )
