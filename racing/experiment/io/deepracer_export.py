"""``race export RUN --deepracer DIR``: a run as a DeepRacer model folder.

What DeepRacer reads from a model folder is ``model_metadata.json`` (the action
space, ``action_space_type``, ``sensor``, ``neural_network``,
``training_algorithm``, ``version``) beside the network itself, which DeepRacer
stores as a TensorFlow graph (``model.pb`` on the car; checkpoint files for the
console). This module writes:

``model_metadata.json``
    in DeepRacer's fields and spelling, from the run's config: a discrete table
    becomes the list of ``{steering_angle, speed, index}``, a continuous space
    ``{steering_angle: {low, high}, speed: {low, high}}``; the camera (and lidar)
    become ``sensor``; the CNN becomes the ``neural_network`` it equals (or the
    nearest name, see the README); PPO and MAPPO are ``clipped_ppo``.
``hyperparameters.json``
    DeepRacer's names for the run's PPO settings, so ``race import-deepracer DIR``
    reads the folder back.
``model.onnx``
    the actor, as ``race export --onnx`` writes it (uint8 camera frames in; the
    action index and its (steering, speed), or the continuous command, out).
``reward_function.py``
    the run's reward file, when it trained on one.
``README.md``
    what is in the folder and what a physical car still needs.

No TensorFlow graph is written: TensorFlow is a large dependency (the project has
none), and DeepRacer's car software expects its own graph (its node names, its
input preprocessing), which no ONNX-to-TensorFlow conversion reproduces; a folder
claiming to be loadable by the car without it would be a lie. The README says so.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

from racing.errors import RacingError
from racing.sensing.lidar import lidar_options

#: ``model_metadata.json``'s ``version`` written: the simulation application's
#: metadata version with continuous action spaces (deepracer-for-cloud documents 5).
METADATA_VERSION = "5"
LIDAR_SENSORS = ("LIDAR", "SECTOR_LIDAR", "DISCRETIZED_SECTOR_LIDAR")


def deepracer_action_space(onnx_meta: dict[str, Any]) -> tuple[str, Any]:
    """(action_space_type, action_space) in DeepRacer's layout, from the env's own action
    map as the ONNX export recorded it (the table, or the command's bounds)."""
    table = onnx_meta["action_space"]
    if table == "continuous":
        low, high = onnx_meta["command_low"], onnx_meta["command_high"]
        return "continuous", {
            "steering_angle": {"low": float(low[0]), "high": float(high[0])},
            "speed": {"low": float(low[1]), "high": float(high[1])},
        }
    return "discrete", [
        {"steering_angle": float(s), "speed": float(v), "index": k}
        for k, (s, v) in enumerate(table)
    ]


def _sensors(config: dict[str, Any]) -> list[str]:
    env = config["env"]
    obs = str(env["observation"])
    if obs not in ("camera", "camera_lidar"):
        raise RacingError(
            f"export --deepracer: env.observation is {obs!r}; a DeepRacer car sees only its "
            "camera (and lidar): export a camera or camera_lidar policy"
        )
    camera = env.get("camera") or {}
    sensors = ["STEREO_CAMERAS" if camera.get("stereo") else "FRONT_FACING_CAMERA"]
    if obs == "camera_lidar":
        lidar = str(lidar_options(env.get("lidar") or {}).get("output", "LIDAR"))
        sensors.append(lidar if lidar in LIDAR_SENSORS else "LIDAR")
    return sensors


def _network(config: dict[str, Any]) -> tuple[str, bool]:
    """DeepRacer's name of the run's CNN, and whether it is exactly that network."""
    from racing.experiment.io.deepracer_model import NETWORKS

    cnn = config["learner"].get("cnn") or {}
    keys = ("channels", "kernels", "strides")
    for name, layers in NETWORKS.items():
        if all(list(cnn.get(k, [])) == layers[k] for k in keys):
            return name, True
    return "DEEP_CONVOLUTIONAL_NETWORK_SHALLOW", False


def _hyperparameters(config: dict[str, Any]) -> dict[str, Any]:
    learner = config["learner"]
    steps = int(learner.get("num_steps", 128)) * int(learner.get("num_envs", 1))
    return {
        "batch_size": max(1, steps // max(1, int(learner.get("num_minibatches", 4)))),
        "beta_entropy": float(learner.get("ent_coef", 0.01)),
        "discount_factor": float(learner.get("gamma", 0.99)),
        "loss_type": "mean squared error" if learner.get("value_loss") == "mse" else "huber",
        "lr": float(learner.get("lr", 3e-4)),
        "num_epochs": int(learner.get("update_epochs", 10)),
        "stack_size": int(config["env"].get("frame_stack", 1)),
        "exploration_type": "categorical",
    }


def export_deepracer(
    run: str | Path, out_dir: str | Path, *, best: bool = False, agent: str | None = None
) -> dict[str, Any]:
    """Write the DeepRacer model folder of a run; returns its ``model_metadata.json``."""
    from racing.experiment.config.presets import load_preset
    from racing.experiment.io.onnx_export import export_onnx
    from racing.experiment.runs.run_dir import find_run

    cfg_path, _ = find_run(run, best=best)
    config = load_preset(cfg_path)
    name = str(config["learner"]["name"])
    if name not in ("ppo", "mappo"):
        raise RacingError(
            f"export --deepracer: learner {name!r}; DeepRacer's training algorithms are "
            "clipped_ppo and sac: export a ppo or mappo run"
        )
    sensors = _sensors(config)
    network, exact = _network(config)
    folder = Path(out_dir)
    if folder.exists() and not folder.is_dir():
        raise RacingError(f"--deepracer {folder}: is a file, not a folder")
    folder.mkdir(parents=True, exist_ok=True)
    meta = export_onnx(run, folder / "model.onnx", best=best, agent=agent)
    action_type, space = deepracer_action_space(meta)
    metadata = {
        "action_space": space,
        "sensor": sensors,
        "neural_network": network,
        "training_algorithm": "clipped_ppo",
        "action_space_type": action_type,
        "version": METADATA_VERSION,
    }
    (folder / "model_metadata.json").write_text(json.dumps(metadata, indent=4) + "\n")
    hyper = _hyperparameters(config)
    (folder / "hyperparameters.json").write_text(json.dumps(hyper, indent=4) + "\n")
    reward = Path(str(config["env"].get("reward", "")))
    if reward.suffix == ".py" and reward.is_file():
        shutil.copyfile(reward, folder / "reward_function.py")
    (folder / "README.md").write_text(_readme(config, meta, metadata, exact))
    return metadata


def _readme(
    config: dict[str, Any], onnx_meta: dict[str, Any], metadata: dict[str, Any], exact: bool
) -> str:
    camera = onnx_meta["camera"]
    inputs = ", ".join(f"`{i['name']}` {i['dtype']} {i['shape']}" for i in onnx_meta["inputs"])
    network = (
        f"`{metadata['neural_network']}` is the run's CNN."
        if exact
        else f"The run's CNN ({config['learner'].get('cnn')}) is none of DeepRacer's; "
        f"`{metadata['neural_network']}` is written because the console requires a name, "
        "and `race import-deepracer` of this folder trains that network, not the run's."
    )
    return f"""# DeepRacer model folder of `{config["name"]}`

Written by `race export RUN --deepracer DIR` from the run's checkpoint
`{onnx_meta["checkpoint"]}` (learner {onnx_meta["learner"]}, step {onnx_meta["global_step"]:,}).

| file | what |
|---|---|
| `model_metadata.json` | DeepRacer's metadata: {metadata["action_space_type"]} action space, sensor {metadata["sensor"]}, `{metadata["neural_network"]}`, `clipped_ppo`, version {metadata["version"]} |
| `hyperparameters.json` | the run's PPO settings under DeepRacer's names |
| `model.onnx` | the policy: inputs {inputs}; outputs {[o["name"] for o in onnx_meta["outputs"]]} |
| `reward_function.py` | the reward the run trained on (only when it was a file) |

{network}

Camera: {camera["width"]}x{camera["height"]}, frame stack {onnx_meta["frame_stack"]}; DeepRacer's
car gives 160x120 frames, so a policy trained at another size needs its frames resized
to this size before the graph.

## What a physical car still needs

The car and the console load a TensorFlow graph (`model.pb`, or the console's checkpoint
files) with DeepRacer's own node names; this folder has none. To drive a car, convert
`model.onnx` to the car's format outside this project (for example ONNX to TensorFlow,
then DeepRacer's OpenVINO optimizer on the car) and check that its input is the frame
layout above. `race import-deepracer DIR` reads this folder back (metadata and
hyper-parameters; not the weights).
"""


__all__ = ["METADATA_VERSION", "deepracer_action_space", "export_deepracer"]
