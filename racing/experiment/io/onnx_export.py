"""``race export RUN --onnx actor.onnx``: a trained actor as an ONNX graph, the path a model takes to a car.

The graph takes the observation exactly as the env gives it (one input per key
of a ``Dict`` observation, sorted; a leading batch axis of any size) and does
all the preprocessing itself: a camera frame goes in as ``uint8`` (N, H, W, C)
and is scaled to [0, 1] inside; the state vector and lidar go in as the
float32 the env returns. It gives two outputs: ``action``, the env action
(what ``env.step`` takes: the deterministic, mean action in [-1, 1]), and
``command``, the physical (steering degrees, + = left; speed m/s) the env
turns it into. For a discrete action space (a DeepRacer-style table of
(steering, speed) pairs) ``action`` is the index of the most likely entry (int64,
(N,)), ``command`` that entry's (steering, speed), and a third output,
``probabilities``, the policy's softmax over the entries (what DeepRacer's own
model outputs). The file's metadata (``metadata_props``) says all of this, plus
the observation (its name), each input's shape and meaning, the state feature names,
the camera and lidar settings, the track, the learner and its training step,
so that a reader on the car needs nothing but the file.
"""

from __future__ import annotations

import dataclasses
import json
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from torch import nn

from racing.errors import RacingError
from racing.sensing.features import CAR_FEATURE_NAMES


class _ExportedActor(nn.Module):
    """The actor with its action scaling: inputs -> (env action, physical command)."""

    a_low: torch.Tensor
    a_high: torch.Tensor
    c_low: torch.Tensor
    c_high: torch.Tensor

    def __init__(
        self,
        actor: nn.Module,
        keys: list[str] | None,
        action_low: np.ndarray,
        action_high: np.ndarray,
        command_low: np.ndarray,
        command_high: np.ndarray,
    ) -> None:
        super().__init__()
        self.actor = actor
        self.keys = keys
        for name, value in (
            ("a_low", action_low),
            ("a_high", action_high),
            ("c_low", command_low),
            ("c_high", command_high),
        ):
            self.register_buffer(name, torch.as_tensor(np.asarray(value, dtype=np.float32)))

    def forward(self, *inputs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Env action and physical command for a batch of observations."""
        obs: Any = dict(zip(self.keys, inputs, strict=True)) if self.keys else inputs[0]
        unit = torch.clamp(self.actor(obs), -1.0, 1.0)
        action = self.a_low + (unit + 1.0) * 0.5 * (self.a_high - self.a_low)
        a = torch.clamp(action, -1.0, 1.0)
        command = self.c_low + (a + 1.0) * 0.5 * (self.c_high - self.c_low)
        return action, command


class _ExportedDiscreteActor(nn.Module):
    """A categorical actor: inputs -> (argmax index, its (steering, speed), probabilities)."""

    table: torch.Tensor

    def __init__(self, logits: nn.Module, keys: list[str] | None, table: np.ndarray) -> None:
        super().__init__()
        self.logits = logits
        self.keys = keys
        self.register_buffer("table", torch.as_tensor(np.asarray(table, dtype=np.float32)))

    def forward(self, *inputs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        obs: Any = dict(zip(self.keys, inputs, strict=True)) if self.keys else inputs[0]
        logits = self.logits(obs)
        index = logits.argmax(-1)
        return index, self.table[index], torch.softmax(logits, -1)


class _Logits(nn.Module):
    """The action logits of a categorical actor-critic (its policy head on its encoder)."""

    def __init__(self, net: nn.Module) -> None:
        super().__init__()
        self.net = net

    def forward(self, obs: Any) -> torch.Tensor:
        net: Any = self.net
        return net.pi_head(net.pi_encoder(net.actor_obs(obs)))


def _logits_of(actor: nn.Module) -> nn.Module:
    """The logits module behind a deterministic discrete policy (argmax of its logits)."""
    net = getattr(actor, "net", None)
    if net is None or not getattr(net, "discrete", False) or not hasattr(net, "pi_head"):
        raise RacingError(
            "export: this learner's discrete policy has no categorical head to export"
        )
    return _Logits(net)


def _actor_of(learner: Any, agent: str | None) -> tuple[nn.Module, Any, Any, str]:
    """(actor module, its observation space, its action scaler, the agent name) of a
    learner, through the learner's public policy accessors (every learner has them)."""
    agents = list(getattr(learner, "agents", []))
    if agent is not None and agents and agent not in agents:
        raise RacingError(f"--agent {agent!r}: the run's agents are {agents}")
    name = agent or (agents[0] if agents else "car_0")
    key = name if agents else None
    return learner.policy(key), learner.policy_obs_space(key), learner.action_scaler(key), name


def _input_specs(space: spaces.Space[Any], config: dict[str, Any]) -> list[dict[str, Any]]:
    """Name, dtype, shape and meaning of each graph input, in input order."""
    parts = (
        sorted(space.spaces.items())
        if isinstance(space, spaces.Dict)
        else [(str(config["env"]["observation"]), space)]
    )
    meaning = {
        "camera": "on-car camera frames as the env gives them: uint8 (N, H, W, C), C = "
        "channels x frame_stack; scaled to [0, 1] inside the graph",
        "state": "float32 state vector, features in the order of 'state_features' "
        "(then the opponent features, if any)",
        "lidar": "float32 lidar output as the env gives it (see 'lidar')",
    }
    out = []
    for key, sub in parts:
        assert isinstance(sub, spaces.Box)
        out.append(
            {
                "name": key,
                "dtype": str(sub.dtype),
                "shape": ["N", *(int(d) for d in sub.shape)],
                "meaning": meaning.get(key, "the observation as the env gives it"),
            }
        )
    return out


def export_onnx(
    run: str | Path, out: str | Path, *, best: bool = False, agent: str | None = None
) -> dict[str, Any]:
    """Write a run's actor to ``out`` (ONNX) and return the metadata written into it."""
    import onnx

    from racing.experiment.config.presets import load_preset
    from racing.experiment.runs.env_factory import make_eval_env
    from racing.experiment.runs.learner_factory import restore_learner
    from racing.experiment.runs.run_dir import find_run

    cfg_path, ckpt = find_run(run, best=best)
    config = load_preset(cfg_path)
    env = make_eval_env(config)
    try:
        learner = restore_learner(config, ckpt, env)
        base = getattr(env, "unwrapped", env)
        amap = base.action_map
        lidar = base.spec_options.lidar_config()
        camera = base.spec_options.camera_config()
    finally:
        env.close()
    table = getattr(amap, "table", None)
    actor, obs_space, scaler, name = _actor_of(learner, agent)
    inputs = _input_specs(obs_space, config)
    keys = [i["name"] for i in inputs] if isinstance(obs_space, spaces.Dict) else None
    module: nn.Module
    if table is not None:
        module = _ExportedDiscreteActor(_logits_of(actor), keys, table).eval()
        outputs = ["action", "command", "probabilities"]
    else:
        module = _ExportedActor(actor, keys, scaler.low, scaler.high, amap.low, amap.high)
        module.eval()
        outputs = ["action", "command"]
    dummy = []
    for inp in inputs:
        shape = [1, *inp["shape"][1:]]
        dummy.append(
            torch.zeros(shape, dtype=torch.uint8 if inp["dtype"] == "uint8" else torch.float32)
        )
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    names = [i["name"] for i in inputs]
    with torch.no_grad(), warnings.catch_warnings():
        # The TorchScript exporter is deprecated in favour of torch.export's, which needs
        # onnxscript; for these small feed-forward actors both give the same graph.
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.onnx.export(
            module,
            tuple(dummy),
            str(out),
            input_names=names,
            output_names=outputs,
            dynamic_axes={n: {0: "N"} for n in [*names, *outputs]},
            opset_version=17,
            dynamo=False,  # the TorchScript exporter: no onnxscript needed
        )
    meta = {
        "format": "racing-robust-marl actor v1",
        "observation": str(config["env"]["observation"]),
        "inputs": inputs,
        "outputs": _output_specs(table is not None),
        "action_space": "continuous" if table is None else [[float(v) for v in r] for r in table],
        "command_low": [float(v) for v in (amap.low if table is None else table.min(0))],
        "command_high": [float(v) for v in (amap.high if table is None else table.max(0))],
        "state_features": list(CAR_FEATURE_NAMES),
        "camera": dataclasses.asdict(camera),
        "lidar": dataclasses.asdict(lidar),
        "frame_stack": int(config["env"].get("frame_stack", 1)),
        "track": str(config["env"]["track"]),
        "learner": str(config["learner"]["name"]),
        "agent": name,
        "global_step": int(getattr(learner, "global_step", 0)),
        "checkpoint": str(ckpt),
    }
    model = onnx.load(str(out))
    model.doc_string = __doc__ or ""
    for key, value in meta.items():
        entry = model.metadata_props.add()
        entry.key = key
        entry.value = value if isinstance(value, str) else json.dumps(value)
    onnx.save(model, str(out))
    return meta


def _output_specs(discrete: bool) -> list[dict[str, str]]:
    command = {
        "name": "command",
        "meaning": "physical command (N, 2): steering degrees (+ = left), speed m/s",
    }
    if not discrete:
        return [
            {"name": "action", "meaning": "env action (N, 2) in [-1, 1]: what env.step takes"},
            command,
        ]
    return [
        {
            "name": "action",
            "meaning": "int64 (N,): index of the most likely entry of 'action_space' "
            "(what env.step takes)",
        },
        command,
        {"name": "probabilities", "meaning": "float32 (N, K): the policy's softmax over entries"},
    ]


__all__ = ["export_onnx"]
