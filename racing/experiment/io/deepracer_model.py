"""A DeepRacer model folder (``model_metadata.json`` + ``hyperparameters.json``) as a preset.

``race import-deepracer DIR > my.toml`` prints the preset; ``race train
--deepracer-model DIR`` trains it directly (``--set`` still overrides any key).
What carries over, field by field:

``model_metadata.json``
    ``action_space_type`` "discrete": ``action_space`` is the list of
    ``{steering_angle, speed}`` entries, in index order, and becomes
    ``env.action_space`` (a list of (steering, speed) pairs; PPO then learns a
    categorical policy over them, as DeepRacer's clipped PPO does).
    "continuous": ``{steering_angle: {low, high}, speed: {low, high}}`` become
    ``env.steering_range`` and ``env.speed_range``.
    ``sensor``: FRONT_FACING_CAMERA gives the camera observation, STEREO_CAMERAS
    the stereo camera; LIDAR, SECTOR_LIDAR or DISCRETIZED_SECTOR_LIDAR beside a
    camera give ``observation = "camera_lidar"`` with that ``env.lidar.output``.
    ``neural_network``: DEEP_CONVOLUTIONAL_NETWORK_SHALLOW is the 3-layer CNN
    (32 8x8/4, 64 4x4/2, 64 3x3/1, then 512 features); DEEP_CONVOLUTIONAL_NETWORK
    and _DEEP are DeepRacer's 4-layer stacks (see :data:`NETWORKS`).
    ``training_algorithm``: clipped_ppo becomes PPO; SAC is refused (not here).

``hyperparameters.json``
    ``lr``, ``discount_factor`` (gamma), ``beta_entropy`` (entropy coefficient),
    ``num_epochs`` (update epochs), ``loss_type`` ("huber" or "mean squared
    error": the value loss), ``stack_size`` (frame stack). DeepRacer trains
    after every ``num_episodes_between_training`` episodes, on minibatches of
    ``batch_size``; PPO here collects a fixed number of steps, so the rollout is
    that many episodes of an expected length (one lap of the track at the
    action space's mean speed, at 15 Hz, within ``env.max_steps``), and the
    minibatch count is the rollout over ``batch_size``. ``term_cond_max_episodes``
    sets ``train.total_steps`` the same way. Exploration settings
    (``e_greedy_value``, ``epsilon_steps``, ``exploration_type``) and SAC's
    ``sac_alpha`` have no counterpart: PPO explores by sampling its policy.

What does not carry over is said, one warning per field (:func:`import_warnings`):
speeds above the car's 4 m/s (2019 folders have 5-8 m/s) are clipped to 4;
``preprocess_type``, ``regional_parameters``, the exploration keys and any other
key this project has no counterpart for are dropped. A missing
``hyperparameters.json`` gives DeepRacer's console defaults (:data:`DEFAULT_HYPERPARAMETERS`).
The track is, in order: ``--track``, the folder's own ``training_params.yaml``
(``WORLD_NAME``) or ``run.env`` (``DR_WORLD_NAME``), reInvent2019_track.

A missing file or key, a value of the wrong type or out of DeepRacer's range
(an action index that is not a whole number, steering beyond +-30 degrees, a
speed <= 0 or above 10 m/s, an empty sensor list, a stack size above 32,
``num_episodes_between_training`` outside 1-100) and a reward file that does not
compile are each one line naming the file and the key. So is a value the preset's
own checks refuse (a learning rate of 5, a range whose low is above its high): the
line names the folder's file and field (``hyperparameters.json: lr = 5.0``), not
the preset text the checks read.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from robust_marl.errors import ConfigError

SENSORS_CAMERA = {"FRONT_FACING_CAMERA", "STEREO_CAMERAS", "LEFT_CAMERA"}
SENSORS_LIDAR = {"LIDAR", "SECTOR_LIDAR", "DISCRETIZED_SECTOR_LIDAR"}
#: DeepRacer's front-camera input embedders (its simulation application's
#: ``get_front_camera_embedders``): convolutions as (channels, kernel, stride), then its
#: dense layers. ``out_dim`` is this project's one dense layer after the convolutions:
#: SHALLOW has none in DeepRacer (its middleware follows directly), so it gets 512, the
#: width of DeepRacer's default middleware; DEEP's dense layer is 64 wide (tanh in
#: DeepRacer, ReLU here); DEEP_DEEP's two 512-wide layers and its batch norm become one
#: 512-wide layer without batch norm.
NETWORKS = {
    "DEEP_CONVOLUTIONAL_NETWORK_SHALLOW": {
        "channels": [32, 64, 64],
        "kernels": [8, 4, 3],
        "strides": [4, 2, 1],
        "out_dim": 512,
    },
    "DEEP_CONVOLUTIONAL_NETWORK": {
        "channels": [32, 32, 64, 64],
        "kernels": [5, 3, 3, 3],
        "strides": [2, 1, 2, 1],
        "out_dim": 64,
    },
    "DEEP_CONVOLUTIONAL_NETWORK_DEEP": {
        "channels": [32, 32, 64, 64],
        "kernels": [8, 4, 4, 3],
        "strides": [4, 2, 2, 1],
        "out_dim": 512,
    },
}
CONTROL_HZ = 15.0
NUM_ENVS = 4
#: The car's top speed here (m/s): faster entries are clipped to it, with a warning.
MAX_SPEED = 4.0
#: Speeds above this are no DeepRacer model's (its 2019 console allowed up to 8 m/s).
MAX_IMPORT_SPEED = 10.0
MAX_STEERING_DEG = 30.0
MAX_STACK_SIZE = 32
#: DeepRacer's console defaults for a model folder without hyperparameters.json (its
#: developer guide's "systematically tune hyperparameters" table).
DEFAULT_HYPERPARAMETERS: dict[str, Any] = {
    "batch_size": 64,
    "beta_entropy": 0.01,
    "discount_factor": 0.999,
    "loss_type": "huber",
    "lr": 0.0003,
    "num_episodes_between_training": 20,
    "num_epochs": 10,
    "stack_size": 1,
}
#: Keys read from each file; everything else is dropped with a warning.
USED_METADATA_KEYS = {"action_space", "action_space_type", "sensor", "neural_network",
                      "training_algorithm", "version"}  # fmt: skip
USED_HYPER_KEYS = {"batch_size", "beta_entropy", "discount_factor", "loss_type", "lr",
                   "num_episodes_between_training", "num_epochs", "stack_size",
                   "term_cond_max_episodes"}  # fmt: skip
WHY_DROPPED = {
    "preprocess_type": "frames are used as the env renders them (grayscale by the camera config)",
    "regional_parameters": "no counterpart here",
    "e_greedy_value": "PPO explores by sampling its policy",
    "epsilon_steps": "PPO explores by sampling its policy",
    "exploration_type": "PPO explores by sampling its policy",
    "sac_alpha": "SAC is not implemented",
    "term_cond_avg_score": "training stops at train.total_steps",
}


class DeepRacerModelError(ConfigError):
    """A model folder that cannot become a preset; the message names the file and key."""


def _read(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise DeepRacerModelError(f"{path}: file not found")
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DeepRacerModelError(f"{path}: not valid JSON ({str(exc).splitlines()[0]})") from None
    if not isinstance(data, dict):
        raise DeepRacerModelError(f"{path}: expected a JSON object, got {type(data).__name__}")
    return data


def _number(src: Path, data: dict[str, Any], key: str, default: float | None = None) -> float:
    value = data.get(key, default)
    if value is None:
        raise DeepRacerModelError(f"{src}: missing key {key!r}")
    try:
        number = float(value)  # DeepRacer writes some numbers as strings
    except (TypeError, ValueError):
        raise DeepRacerModelError(f"{src}: {key} = {value!r} is not a number") from None
    if not math.isfinite(number):
        raise DeepRacerModelError(f"{src}: {key} = {value!r} is not finite")
    return number


def _index(src: Path, k: int, entry: Any) -> int:
    if not isinstance(entry, dict):
        raise DeepRacerModelError(f"{src}: action_space[{k}] is not an object")
    value = entry.get("index", k)
    if isinstance(value, bool) or not isinstance(value, int | float) or value != int(value):
        raise DeepRacerModelError(
            f"{src}: action_space[{k}].index = {value!r}; expected a whole number"
        )
    return int(value)


def _steer_speed(src: Path, where: str, steer: float, speed: float, notes: list[str]) -> float:
    """``speed`` after the range checks (clipped to the car's top speed, with a note)."""
    if abs(steer) > MAX_STEERING_DEG:
        raise DeepRacerModelError(
            f"{src}: {where}.steering_angle = {steer:g}; expected -30..30 degrees"
        )
    if not 0.0 < speed <= MAX_IMPORT_SPEED:
        raise DeepRacerModelError(
            f"{src}: {where}.speed = {speed:g}; expected a speed above 0 and at most "
            f"{MAX_IMPORT_SPEED:g} m/s"
        )
    if speed > MAX_SPEED:
        notes.append(f"{src}: {where}.speed {speed:g} m/s clipped to the car's {MAX_SPEED:g} m/s")
        return MAX_SPEED
    return speed


def _action_space(src: Path, meta: dict[str, Any], notes: list[str]) -> dict[str, Any]:
    """The env's action options from the metadata's action space."""
    space = meta.get("action_space")
    action_type = str(
        meta.get("action_space_type", "discrete" if isinstance(space, list) else "continuous")
    )
    if action_type == "discrete":
        if not isinstance(space, list) or not space:
            raise DeepRacerModelError(
                f"{src}: action_space must be a non-empty list for 'discrete'"
            )
        indices = [_index(src, k, e) for k, e in enumerate(space)]
        order = sorted(range(len(space)), key=lambda k: indices[k])
        pairs = []
        for k in order:
            entry = space[k]
            where = f"action_space[{k}]"
            steer = _number(src, entry, "steering_angle") if "steering_angle" in entry else None
            speed = _number(src, entry, "speed") if "speed" in entry else None
            if steer is None or speed is None:
                raise DeepRacerModelError(f"{src}: {where} needs 'steering_angle' and 'speed'")
            pairs.append([steer, _steer_speed(src, where, steer, speed, notes)])
        return {"action_space": pairs}
    if action_type == "continuous":
        if not isinstance(space, dict):
            raise DeepRacerModelError(f"{src}: action_space must be an object for 'continuous'")
        out: dict[str, Any] = {"action_space": "continuous"}
        for key, option in (("steering_angle", "steering_range"), ("speed", "speed_range")):
            rng = space.get(key)
            if not isinstance(rng, dict):
                raise DeepRacerModelError(f"{src}: action_space.{key} must be {{low, high}}")
            out[option] = [_number(src, rng, "low"), _number(src, rng, "high")]
        lo, hi = out["speed_range"]
        for bound, value in (("low", lo), ("high", hi)):
            out["speed_range"][bound == "high"] = _steer_speed(
                src, f"action_space.speed.{bound}", 0.0, value, notes
            )
        for bound, value in zip(("low", "high"), out["steering_range"], strict=True):
            _steer_speed(src, f"action_space.steering_angle.{bound}", value, 1.0, notes)
        return out
    raise DeepRacerModelError(
        f"{src}: action_space_type = {action_type!r}; expected 'discrete' or 'continuous'"
    )


def _observation(src: Path, meta: dict[str, Any]) -> dict[str, Any]:
    sensors = meta.get("sensor", ["FRONT_FACING_CAMERA"])
    if isinstance(sensors, str):
        sensors = [sensors]
    if not isinstance(sensors, list) or not all(isinstance(s, str) for s in sensors):
        raise DeepRacerModelError(f"{src}: sensor must be a list of sensor names")
    unknown = sorted(set(sensors) - SENSORS_CAMERA - SENSORS_LIDAR)
    if unknown:
        raise DeepRacerModelError(
            f"{src}: sensor {unknown[0]!r} is not one of {sorted(SENSORS_CAMERA | SENSORS_LIDAR)}"
        )
    if not any(s in SENSORS_CAMERA for s in sensors):
        raise DeepRacerModelError(
            f"{src}: sensor = {sensors!r} has no camera; expected FRONT_FACING_CAMERA or "
            "STEREO_CAMERAS (and optionally a lidar)"
        )
    lidars = [s for s in sensors if s in SENSORS_LIDAR]
    if len(lidars) > 1:
        raise DeepRacerModelError(f"{src}: sensor lists more than one lidar: {lidars}")
    env: dict[str, Any] = {"observation": "camera_lidar" if lidars else "camera"}
    if "STEREO_CAMERAS" in sensors:
        env["camera"] = {"stereo": True}
    if lidars:
        env["lidar"] = {"output": lidars[0]}
    return env


def folder_track(root: Path) -> str | None:
    """The track a model folder names itself: ``WORLD_NAME`` of its training_params.yaml
    (DeepRacer's simulation parameters) or ``DR_WORLD_NAME`` of its run.env
    (deepracer-for-cloud), if either is there."""
    import re

    for name, key in (("training_params.yaml", "WORLD_NAME"), ("run.env", "DR_WORLD_NAME")):
        path = root / name
        if not path.is_file():
            continue
        pattern = re.compile(rf"^\s*{key}\s*[:=]\s*['\"]?([^'\"#\s]+)", re.MULTILINE)
        found = pattern.search(path.read_text(errors="replace"))
        if found:
            return found.group(1)
    return None


def import_warnings(model_dir: str | Path, track: str | None = None) -> list[str]:
    """What importing the folder drops, clips or assumes, one line each."""
    notes: list[str] = []
    preset_from_model(model_dir, track, notes)
    return notes


def _check_reward(path: Path) -> None:
    try:
        compile(path.read_text(), str(path), "exec")
    except SyntaxError as exc:
        raise DeepRacerModelError(
            f"{path}:{exc.lineno}: the reward function does not compile ({exc.msg})"
        ) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DeepRacerModelError(f"{path}: cannot read it ({exc})") from None


def _field(src: Path, data: dict[str, Any], key: str, within: str = "") -> str:
    """Where a preset value came from, as a message names it: file, field, value
    (``within``: the field's parent, ``action_space.``)."""
    if key not in data:
        return f"{src}: {within}{key} (not given: DeepRacer's default)"
    return f"{src}: {within}{key} = {json.dumps(data[key])}"


def preset_from_model(
    model_dir: str | Path,
    track: str | None = None,
    notes: list[str] | None = None,
    origins: dict[str, str] | None = None,
) -> dict[str, Any]:
    """The preset (a dict in the preset's TOML layout) of a DeepRacer model folder;
    ``notes`` collects a line for every field dropped, clipped or defaulted, and
    ``origins`` the folder's file and field behind each preset key (dotted), for
    the messages of the checks the preset then goes through."""
    root = Path(model_dir)
    notes = [] if notes is None else notes
    origins = {} if origins is None else origins
    if not root.is_dir():
        raise DeepRacerModelError(f"{root}: not a directory (expected a DeepRacer model folder)")
    meta_path, hyper_path = root / "model_metadata.json", root / "hyperparameters.json"
    meta = _read(meta_path)
    if hyper_path.exists():
        hyper = _read(hyper_path)
    else:
        hyper = dict(DEFAULT_HYPERPARAMETERS)
        notes.append(f"{hyper_path}: missing; DeepRacer's default hyper-parameters used")
    for src, data, used in (
        (meta_path, meta, USED_METADATA_KEYS),
        (hyper_path, hyper, USED_HYPER_KEYS),
    ):
        for key in sorted(set(data) - used):
            why = WHY_DROPPED.get(key, "no counterpart here")
            notes.append(f"{src}: {key} dropped ({why})")
    if track is not None:
        origins["env.track"] = f"--track {track}"
    else:
        track = folder_track(root) or "reInvent2019_track"
    algorithm = str(meta.get("training_algorithm", "clipped_ppo"))
    if algorithm != "clipped_ppo":
        raise DeepRacerModelError(
            f"{meta_path}: training_algorithm = {algorithm!r}: only 'clipped_ppo' is "
            "available here (PPO); SAC is not implemented"
        )
    network = str(meta.get("neural_network", "DEEP_CONVOLUTIONAL_NETWORK_SHALLOW"))
    if network not in NETWORKS:
        raise DeepRacerModelError(
            f"{meta_path}: neural_network = {network!r} is not one of {sorted(NETWORKS)}"
        )
    # The folder's own reward_function.py when it has one (DeepRacer's sample otherwise).
    reward_file = root / "reward_function.py"
    if reward_file.is_file():
        _check_reward(reward_file)
    reward = str(reward_file.resolve()) if reward_file.is_file() else "center_line"
    env: dict[str, Any] = {"track": track, "reward": reward}
    if reward_file.is_file():
        origins["env.reward"] = str(reward_file)
    env.update(_observation(meta_path, meta))
    for key in ("observation", "lidar", "camera"):
        origins[f"env.{key}"] = _field(meta_path, meta, "sensor")
    env.update(_action_space(meta_path, meta, notes))
    space = meta.get("action_space")
    if env["action_space"] == "continuous" and isinstance(space, dict):
        within = "action_space."
        origins["env.steering_range"] = _field(meta_path, space, "steering_angle", within)
        origins["env.speed_range"] = _field(meta_path, space, "speed", within)
    else:
        origins["env.action_space"] = _field(meta_path, meta, "action_space")
    stack = int(_number(hyper_path, hyper, "stack_size", 1))
    if not 1 <= stack <= MAX_STACK_SIZE:
        raise DeepRacerModelError(
            f"{hyper_path}: stack_size = {stack}; expected 1..{MAX_STACK_SIZE} frames"
        )
    env["frame_stack"] = stack
    origins["env.frame_stack"] = _field(hyper_path, hyper, "stack_size")
    max_steps = 1000
    env["max_steps"] = max_steps

    loss = str(hyper.get("loss_type", "huber")).lower()
    losses = {"huber": "huber", "mean squared error": "mse", "mse": "mse"}
    if loss not in losses:
        raise DeepRacerModelError(
            f"{hyper_path}: loss_type = {loss!r}; expected 'huber' or 'mean squared error'"
        )
    episode = _expected_episode_steps(track, env, max_steps)
    episodes = int(_number(hyper_path, hyper, "num_episodes_between_training", 20))
    batch = int(_number(hyper_path, hyper, "batch_size", 64))
    epochs = int(_number(hyper_path, hyper, "num_epochs", 10))
    for key, value in (
        ("num_episodes_between_training", episodes),
        ("batch_size", batch),
        ("num_epochs", epochs),
    ):
        if value < 1:
            raise DeepRacerModelError(f"{hyper_path}: {key} must be >= 1, got {value}")
    if episodes > 100:
        raise DeepRacerModelError(
            f"{hyper_path}: num_episodes_between_training = {episodes}; DeepRacer allows 1..100"
        )
    rollout = episodes * episode
    num_steps = max(1, math.ceil(rollout / NUM_ENVS))
    learner = {
        "name": "ppo",
        "num_envs": NUM_ENVS,
        "num_steps": num_steps,
        "num_minibatches": max(1, round(num_steps * NUM_ENVS / batch)),
        "update_epochs": epochs,
        "lr": _number(hyper_path, hyper, "lr", 3e-4),
        "gamma": _number(hyper_path, hyper, "discount_factor", 0.999),
        "ent_coef": _number(hyper_path, hyper, "beta_entropy", 0.01),
        "value_loss": losses[loss],
        "cnn": NETWORKS[network],
    }
    max_episodes = int(_number(hyper_path, hyper, "term_cond_max_episodes", 1000))
    total = max(num_steps * NUM_ENVS, max_episodes * episode)
    for key, field in (
        ("learner.num_steps", "num_episodes_between_training"),
        ("learner.num_minibatches", "batch_size"),
        ("learner.update_epochs", "num_epochs"),
        ("learner.lr", "lr"),
        ("learner.gamma", "discount_factor"),
        ("learner.ent_coef", "beta_entropy"),
        ("learner.value_loss", "loss_type"),
        ("train.total_steps", "term_cond_max_episodes"),
    ):
        origins[key] = _field(hyper_path, hyper, field)
    origins["learner.cnn"] = _field(meta_path, meta, "neural_network")
    return {
        "name": root.name,
        "description": f"DeepRacer model {root.name} ({network}, {', '.join(_sensors(meta))})",
        "stage": "time_trial",
        "env": env,
        "learner": learner,
        "train": {"total_steps": total},
    }


def _sensors(meta: dict[str, Any]) -> list[str]:
    sensors = meta.get("sensor", ["FRONT_FACING_CAMERA"])
    return [sensors] if isinstance(sensors, str) else [str(s) for s in sensors]


def _expected_episode_steps(track: str, env: dict[str, Any], max_steps: int) -> int:
    """Steps of one lap at the action space's mean speed (at most ``max_steps``)."""
    from racing.sim.track import get_track

    space = env["action_space"]
    if isinstance(space, list):
        speed = sum(p[1] for p in space) / len(space)
    else:
        speed = 0.5 * sum(env["speed_range"])
    steps = get_track(track).length / max(speed, 0.1) * CONTROL_HZ
    return int(min(max_steps, math.ceil(steps)))


def preset_toml(
    model_dir: str | Path,
    track: str | None = None,
    notes: list[str] | None = None,
    origins: dict[str, str] | None = None,
) -> str:
    """The preset as TOML text, with a header saying where it came from (and, as
    comments, what was dropped or clipped); ``origins`` as :func:`preset_from_model`."""
    from racing.experiment.config.presets import dump_toml

    notes = [] if notes is None else notes
    preset = preset_from_model(model_dir, track, notes, origins)
    head = (
        f"# Imported from the DeepRacer model folder {Path(model_dir)} by race import-deepracer\n"
        "# (model_metadata.json + hyperparameters.json; see\n"
        "# racing/experiment/io/deepracer_model.py for what maps to what).\n"
        "# Train it: race train --preset THIS.toml\n"
    ) + "".join(f"# warning: {n}\n" for n in notes)
    return head + dump_toml(preset)


def imported_config(
    model_dir: Path,
    track: str | None,
    overrides: Sequence[str],
    seed: int | None,
    notes: list[str] | None = None,
) -> tuple[str, dict[str, Any]]:
    """The preset text of a DeepRacer model folder and its resolved config, checked
    as any preset file is (``race import-deepracer`` and ``race train --deepracer-model``).

    The checks read the text from a temporary file that is gone when a refusal is
    shown, so their messages name the folder's file and field that gave the value
    (or the folder), never that file."""
    import tempfile

    from racing.experiment.config.presets import load_preset

    origins: dict[str, str] = {}
    text = preset_toml(model_dir, track, notes, origins)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"{model_dir.resolve().name}.toml"
        path.write_text(text)
        config = load_preset(
            path, overrides, seed, source=f"{model_dir}: its imported preset", origins=origins
        )
        return text, config


__all__ = [
    "DEFAULT_HYPERPARAMETERS",
    "DeepRacerModelError",
    "folder_track",
    "import_warnings",
    "imported_config",
    "preset_from_model",
    "preset_toml",
]
