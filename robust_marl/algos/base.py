"""The learner base class: one checkpoint layout, written once for every learner.

In the spirit of Stable-Baselines3's ``BaseAlgorithm``: a subclass's
``__init__`` stores its hyper-parameters and spaces, then calls
:meth:`Learner._build`, which seeds ``rng`` and ``torch_gen`` and calls
:meth:`Learner._setup_model`, which builds the networks, optimisers and
buffers (a subclass extends it after ``super()``).
What a subclass declares:

* :meth:`Learner.modules`: its networks by name (``"net"``, ``"actor/car_0"``,
  ``"critic"``, ...), the names a checkpoint's modules are stored under;
* :meth:`Learner.optimizers`: its optimisers by name;
* :meth:`Learner.signature`: the spaces it was built for;
* :meth:`Learner.policy`: the module that maps one agent's observation to its
  deterministic action (what export, distillation and evaluation run);
* :meth:`Learner.from_env`; and, with a replay buffer, :meth:`Learner._buffer_state`
  and :meth:`Learner._load_buffer_state`.

From those the base writes :meth:`state_dict`, :meth:`save`, :meth:`load`,
:meth:`from_checkpoint` and :meth:`load_modules` (warm starts). Every learner's
checkpoint ``state`` has the one layout of
:data:`robust_marl.common.checkpoint.STATE_KEYS`; files in the older layouts are
migrated on reading, in :func:`robust_marl.common.checkpoint.load_checkpoint`.

The config's ``device`` (:mod:`robust_marl.common.device`) says where the networks
run, not what they are: checkpoints hold CPU tensors, ``load`` ignores the device
a file was written on, and a learner rebuilt from a checkpoint runs on the device
it is given (the CPU unless told), so a run trained on a GPU loads on a machine
without one.
"""

from __future__ import annotations

import os
from abc import ABC, abstractmethod
from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar, TypeVar

import numpy as np
import torch
from gymnasium import spaces
from torch import nn

from robust_marl.common.checkpoint import (
    check_match,
    config_to_dict,
    load_checkpoint,
    load_module_state,
    rng_state,
    save_checkpoint,
    set_rng_state,
    with_field_defaults,
)
from robust_marl.common.device import resolve_device, to_cpu
from robust_marl.common.nets import ActionScaler
from robust_marl.errors import ConfigError

L = TypeVar("L", bound="Learner")


class Learner(ABC):
    """Base of PPO, MAPPO, MADDPG and their subclasses (module docstring)."""

    #: The learner's kind: the name a checkpoint records under ``"kind"`` (``load``
    #: refuses another learner's file). In this project ``kind`` means this alone.
    kind: ClassVar[str]
    #: The config dataclass; it must have ``from_dict``.
    config_cls: ClassVar[type]

    config: Any
    rng: np.random.Generator
    torch_gen: torch.Generator
    #: Where the networks and their optimiser state live (the config's ``device``).
    device: torch.device
    global_step: int
    updates: int
    _obs: Any

    # ------------------------------------------------------------ what subclasses declare
    @abstractmethod
    def _setup_model(self) -> None:
        """Build networks, optimisers and buffers from the stored settings."""

    @abstractmethod
    def modules(self) -> dict[str, nn.Module]:
        """Every network a checkpoint holds, by its checkpoint name."""

    @abstractmethod
    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        """Every optimiser a checkpoint holds, by name."""

    @abstractmethod
    def signature(self) -> dict[str, Any]:
        """Plain description of the spaces this learner was built for."""

    @abstractmethod
    def policy(self, agent: str | None = None) -> nn.Module:
        """The module mapping ``agent``'s observation batch to its deterministic action,
        in the policy's own units (clip to [-1, 1], then :meth:`action_scaler` maps to the
        env's). ``None``: the first agent."""

    @abstractmethod
    def policy_obs_space(self, agent: str | None = None) -> spaces.Space:
        """The observation space :meth:`policy` reads for ``agent``."""

    @abstractmethod
    def action_scaler(self, agent: str | None = None) -> ActionScaler:
        """Maps ``agent``'s policy output in [-1, 1] to its env action."""

    @classmethod
    @abstractmethod
    def from_env(cls: type[L], env: Any, config: Any = None) -> L:
        """Build for an env (the subclass says which env it takes)."""

    def _buffer_state(self, include_buffer: bool) -> dict[str, Any] | None:
        """The replay buffer's state (None: no buffer, or not asked for)."""
        return None

    def _load_buffer_state(self, state: Mapping[str, Any]) -> None:
        raise ConfigError(f"{self.kind} keeps no replay buffer, but the checkpoint holds one")

    # ------------------------------------------------------------ written once
    def _build(self) -> None:
        """Seed ``rng`` and ``torch_gen`` from the config's ``seed``, build the model
        (:meth:`_setup_model`, on the CPU, from that generator) and move it to the
        config's device; the step counters start at 0. Every learner's ``__init__``
        calls it once its settings are stored, so all of them draw their initial
        weights in the same way."""
        seed = self.config.seed
        self.rng = np.random.default_rng(seed)
        self.torch_gen = torch.Generator().manual_seed(seed)
        self._resolve_device()
        self._setup_model()
        self._place_on_device()
        self.global_step = 0
        self.updates = 0

    def _resolve_device(self) -> None:
        """``self.device`` from the config (before anything is built: a "cuda" that is
        not there is refused at once)."""
        self.device = resolve_device(self.config.device)

    def _place_on_device(self) -> None:
        """Move every network to ``self.device`` (after :meth:`_setup_model`), and point
        the optimisers (built on the CPU, their state still empty) at the moved parameters.

        The networks are built and initialised on the CPU from the learner's CPU
        generator, so their initial weights do not depend on the device. ``Module.to``
        may replace a parameter object rather than move it in place (it does for some
        devices), so each optimiser parameter is found again by its module and name.
        """
        if self.device == torch.device("cpu"):
            return  # built there: nothing moves, the CPU path stays exactly as it was
        mods = self.modules()
        where = {id(p): (k, n) for k, m in mods.items() for n, p in m.named_parameters()}
        opts = self.optimizers()
        names = {}
        for name, opt in opts.items():
            if opt.state:
                raise ConfigError(f"{self.kind}: optimiser {name!r} has stepped before the move")
            names[name] = [[where[id(p)] for p in g["params"]] for g in opt.param_groups]
        for m in mods.values():
            m.to(self.device)
        moved = {(k, n): p for k, m in mods.items() for n, p in m.named_parameters()}
        for name, opt in opts.items():
            for group, keys in zip(opt.param_groups, names[name], strict=True):
                group["params"] = [moved[key] for key in keys]

    def agent_name(self, agent: str | None) -> str:
        """``agent`` checked against a multi-agent learner's ``agents`` (None: the first)."""
        agents: list[str] = list(getattr(self, "agents", []))
        if agent is None and agents:
            return agents[0]
        if agent not in agents:
            raise ConfigError(f"unknown agent {agent!r}; agents are {agents}")
        return agent

    def _modules(self) -> dict[str, nn.Module]:
        """Alias of :meth:`modules` for callers not yet switched to the public name."""
        return self.modules()

    def state_dict(self, include_buffer: bool = True) -> dict[str, Any]:
        """Everything needed to resume: networks, optimisers, RNGs, counters, replay."""
        return {
            "modules": {k: to_cpu(m.state_dict()) for k, m in self.modules().items()},
            "optimizers": {k: to_cpu(o.state_dict()) for k, o in self.optimizers().items()},
            "rng": rng_state(self.rng),
            "torch_rng": self.torch_gen.get_state(),
            "global_step": self.global_step,
            "updates": self.updates,
            "buffer": self._buffer_state(include_buffer),
        }

    def save(self, path: str | os.PathLike[str], include_buffer: bool = True) -> Path:
        """Atomic checkpoint. A resumed run starts a new episode; it continues the run
        exactly when taken at an episode boundary with the replay buffer (if any)."""
        return save_checkpoint(
            path,
            {
                "kind": self.kind,
                "config": config_to_dict(self.config),
                "signature": self.signature(),
                "state": self.state_dict(include_buffer),
            },
        )

    def load(self, path: str | os.PathLike[str]) -> None:
        """Restore a checkpoint written by :meth:`save` for the same config and spaces."""
        data = load_checkpoint(path, self.kind)
        # A checkpoint from before a field existed has that field's default; one written
        # before a key's rename (an uncertainty spec's ``kind``, now ``shape``) is
        # compared under the current names.
        saved = type(self.config).current_fields(data["config"])
        saved = with_field_defaults(type(self.config), saved)
        current = config_to_dict(self.config)
        # Where a file was trained is not part of the model: it loads on any device.
        saved.pop("device", None)
        current.pop("device", None)
        check_match(path, "config", saved, current)
        check_match(path, "spaces", data["signature"], self.signature())
        self.load_state_dict(data["state"], path)

    def load_state_dict(self, state: Mapping[str, Any], path: str | os.PathLike[str] = "") -> None:
        """Restore a :meth:`state_dict` (``path`` only names the source in errors)."""
        where = path or "state"
        self._load_named_modules(where, state["modules"], strict=True)
        opts = self.optimizers()
        missing = sorted(set(opts) - set(state["optimizers"]))
        if missing:
            raise ConfigError(f"{where}: optimiser state(s) {missing} missing")
        for k, o in opts.items():
            o.load_state_dict(state["optimizers"][k])
        set_rng_state(self.rng, state["rng"])
        self.torch_gen.set_state(state["torch_rng"])
        self.global_step = int(state["global_step"])
        self.updates = int(state["updates"])
        if state.get("buffer") is not None:
            self._load_buffer_state(state["buffer"])
        self._obs = None  # the next step starts a new episode

    def _load_named_modules(
        self, where: str | os.PathLike[str], saved: Mapping[str, Any], strict: bool
    ) -> list[str]:
        mods = self.modules()
        if strict:
            missing = sorted(set(mods) - set(saved))
            if missing:
                raise ConfigError(f"{where}: module(s) {missing} missing from the checkpoint")
        loaded = []
        for k, m in mods.items():
            if k in saved:
                load_module_state(where, k, m, saved[k])
                loaded.append(k)
        return loaded

    def load_modules(self, path: str | os.PathLike[str], kinds: tuple[str, ...] = ()) -> list[str]:
        """Warm start: load every network of the checkpoint that this learner has too
        (same name, same shapes), nothing else; returns their names. ``kinds`` are the
        learner kinds whose files are accepted (default: this learner's own)."""
        data = load_checkpoint(path)
        accepted = kinds or (self.kind,)
        if data.get("kind") not in accepted:
            raise ConfigError(
                f"{path}: a {data.get('kind')} checkpoint cannot warm-start {self.kind}"
            )
        loaded = self._load_named_modules(path, data["state"]["modules"], strict=False)
        if not loaded:
            raise ConfigError(
                f"{path}: no module in common with this learner ({sorted(self.modules())})"
            )
        return loaded

    @classmethod
    def config_from_checkpoint(cls, data: Mapping[str, Any], device: str = "cpu") -> Any:
        """The config a loaded checkpoint was written with, set to run on ``device``
        (not the device it was written on: see the module docstring)."""
        saved = {**data["config"], "device": device}
        return cls.config_cls.from_dict(saved)  # type: ignore[attr-defined]

    @classmethod
    def from_checkpoint(
        cls: type[L], path: str | os.PathLike[str], env: Any, device: str = "cpu"
    ) -> L:
        """Rebuild for ``env`` from a checkpoint's own config on ``device``, then load it."""
        data = load_checkpoint(path, cls.kind)
        learner = cls.from_env(env, cls.config_from_checkpoint(data, device))
        learner.load(path)
        return learner
