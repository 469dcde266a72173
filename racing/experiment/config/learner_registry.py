"""The learners a preset can name, and how to build, restore and query each.

One :class:`LearnerEntry` per learner. The CLI never branches on a learner's
name: it asks the entry whether the learner wants a Gymnasium vector env
(``multi_agent=False``: one env per ``num_envs``) or a PettingZoo
``ParallelEnv`` (``multi_agent=True``), builds it with :meth:`LearnerEntry.build`,
and loads checkpoints with :meth:`LearnerEntry.restore`. A new learner (the
robust MADDPG is one) is one more entry in :data:`LEARNERS`; its
optional ``complete`` hook fills config fields that follow from the env (the
robust learner's reward terms and nominal weights come from the preset's reward).

The entries hold the config dataclasses (torch-free) and name each learner class
by module and class (:func:`learner_class`), imported on first build or restore:
checking a preset, or listing them, never loads torch.
"""

from __future__ import annotations

import dataclasses
import importlib
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from racing.errors import RacingError
from racing.rewards.terms import TERM_NAMES, make_reward_config
from robust_marl.algos.configs import M3DDPGConfig, MADDPGConfig, MAPPOConfig, PPOConfig
from robust_marl.common.config_dicts import config_to_dict
from robust_marl.errors import ConfigError
from robust_marl.robust.config import RobustMADDPGConfig

PathLike = str | os.PathLike[str]


@dataclass(frozen=True)
class LearnerEntry:
    """How the CLI drives one learner.

    ``build(env, config, num_envs)`` makes a fresh learner for the training env;
    ``restore(path, env_spaces)`` rebuilds one from a checkpoint (config from the
    file) for evaluation; ``warm_start(learner, path)`` copies matching network
    weights from another run's checkpoint (``--init-from``) and returns the names
    of the modules it loaded.
    """

    name: str
    config_cls: Any
    multi_agent: bool
    class_name: str
    build: Callable[[Any, Any, int], Any]
    restore: Callable[[PathLike, Any], Any]
    warm_start: Callable[[Any, PathLike], list[str]]
    description: str = ""
    complete: Callable[[dict[str, Any], Mapping[str, Any]], dict[str, Any]] | None = None

    def make_config(self, fields: Mapping[str, Any], seed: int) -> Any:
        """The learner's config dataclass from a preset's learner table (``name`` and
        ``num_envs`` removed); its own checks raise ``ValueError``."""
        return self.config_cls.from_dict({**fields, "seed": seed})

    def config_fields(self) -> dict[str, Any]:
        """Every hyper-parameter with its default (for the resolved config)."""
        # From the field defaults, not an instance: a config may refuse to exist
        # with its defaults alone (the robust one needs reward term names).
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self.config_cls):
            if f.name == "seed":
                continue
            if f.default is not dataclasses.MISSING:
                value = f.default
            elif f.default_factory is not dataclasses.MISSING:
                value = f.default_factory()
            else:
                continue
            out[f.name] = config_to_dict(value) if dataclasses.is_dataclass(value) else value
        return config_to_dict(out)


#: Where each learner class lives: (module, class name); its ``kind`` (the checkpoint's
#: tag) is the class name.
LEARNER_CLASSES: dict[str, tuple[str, str]] = {
    "ppo": ("robust_marl.algos.ppo", "PPO"),
    "maddpg": ("robust_marl.algos.maddpg", "MADDPG"),
    "m3ddpg": ("robust_marl.algos.m3ddpg", "M3DDPG"),
    "mappo": ("robust_marl.algos.mappo", "MAPPO"),
    "robust_maddpg": ("robust_marl.robust.learner", "RobustMADDPG"),
}


def learner_class(name: str) -> Any:
    """The learner class of a registry name, imported now (torch comes with it)."""
    module, cls = LEARNER_CLASSES[name]
    return getattr(importlib.import_module(module), cls)


def _build(name: str) -> Callable[[Any, Any, int], Any]:
    def build(env: Any, cfg: Any, _n: int) -> Any:
        return learner_class(name).from_env(env, cfg)

    return build


def _restore_ppo(path: PathLike, env: Any) -> Any:
    # Evaluation acts in one env: PPO rebuilds from the spaces with the checkpoint's own
    # env count (and, with a privileged critic, its training observation space).
    obs_space, act_space = env
    return learner_class("ppo").from_checkpoint_spaces(path, obs_space, act_space)


def _warm_start_ppo(learner: Any, path: PathLike) -> list[str]:
    return _warm_start(learner, path, ())


def _restore_parallel(name: str, config_cls: Any) -> Callable[[PathLike, Any], Any]:
    """Restore for MADDPG-like learners: ``cls.from_env(env, config)`` then ``load``."""

    def restore(path: PathLike, env: Any) -> Any:
        from robust_marl.common.checkpoint import load_checkpoint

        cls = learner_class(name)
        data = load_checkpoint(path, cls.kind)
        # Restored for acting on the CPU, whatever device the run trained on.
        learner = cls.from_env(env, config_cls.from_dict({**data["config"], "device": "cpu"}))
        learner.load(path)
        return learner

    return restore


MADDPG_FAMILY = ("MADDPG", "RobustMADDPG", "M3DDPG")


def _warm_start(learner: Any, path: PathLike, kinds: tuple[str, ...]) -> list[str]:
    """The networks of the checkpoint that the learner has too (one line when none)."""
    try:
        return list(learner.load_modules(path, kinds))
    except ConfigError as exc:
        raise RacingError(str(exc)) from exc


def _warm_start_modules(learner: Any, path: PathLike) -> list[str]:
    """Load every actor / critic (and target, nature) of the checkpoint that the learner
    has too; MADDPG-family checkpoints warm-start each other, MAPPO only MAPPO."""
    return _warm_start(learner, path, MADDPG_FAMILY if learner.kind in MADDPG_FAMILY else ())


def _complete_robust(fields: dict[str, Any], env: Mapping[str, Any]) -> dict[str, Any]:
    """The robust learner's reward model defaults to the env's: every term, and the
    preset's own reward as the nominal weighting."""
    out = dict(fields)
    if not out.get("term_names"):
        out["term_names"] = list(TERM_NAMES)
    if not out.get("nominal_weights"):
        reward = make_reward_config(env.get("reward"))
        out["nominal_weights"] = {k: float(v) for k, v in reward.weights.items()}
    return out


def _parallel_entry(name: str, config_cls: Any, description: str, **extra: Any) -> LearnerEntry:
    """The entry of a learner on the PettingZoo env: built from the env, restored from
    its checkpoint's config, warm-started module by module."""
    return LearnerEntry(
        name,
        config_cls,
        multi_agent=True,
        class_name=LEARNER_CLASSES[name][1],
        build=_build(name),
        restore=_restore_parallel(name, config_cls),
        warm_start=_warm_start_modules,
        description=description,
        **extra,
    )


LEARNERS: dict[str, LearnerEntry] = {
    "ppo": LearnerEntry(
        "ppo",
        PPOConfig,
        multi_agent=False,
        class_name=LEARNER_CLASSES["ppo"][1],
        build=_build("ppo"),
        restore=_restore_ppo,
        warm_start=_warm_start_ppo,
        description="PPO (clipped, GAE) on a Gymnasium vector env: stages 0 and 1 (and 2)",
    ),
    "maddpg": _parallel_entry(
        "maddpg",
        MADDPGConfig,
        "MADDPG (centralised critics) on the PettingZoo env: stages 2 and 3",
    ),
    "m3ddpg": _parallel_entry(
        "m3ddpg",
        M3DDPGConfig,
        "M3DDPG: MADDPG against a one-step adversarial move of the others' actions",
    ),
    "mappo": _parallel_entry(
        "mappo",
        MAPPOConfig,
        "MAPPO: PPO with decentralised actors and a value net on env.state()",
    ),
    "robust_maddpg": _parallel_entry(
        "robust_maddpg",
        RobustMADDPGConfig,
        "robust MADDPG: nature agents pick the worst reward weighting in a set",
        complete=_complete_robust,
    ),
}


def learner_entry(name: str) -> LearnerEntry:
    """The registry entry of a learner name; an unknown name lists the known ones."""
    if name not in LEARNERS:
        raise RacingError(f"unknown learner {name!r}; learners: {sorted(LEARNERS)}")
    return LEARNERS[name]


def config_field_names(entry: LearnerEntry) -> list[str]:
    """The learner's config fields a preset may set (all but ``seed``, which is top-level)."""
    return [f.name for f in dataclasses.fields(entry.config_cls) if f.name != "seed"]
