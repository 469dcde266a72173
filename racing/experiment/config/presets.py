"""Training presets: TOML files that say everything a run needs.

A preset has five parts (all optional except what differs from the defaults
below)::

    name = "stage1_object_avoidance"
    description = "..."
    stage = "object_avoidance"        # time_trial | object_avoidance | fixed_opponent | multicar
    seed = 0

    [env]                             # keyword arguments of racing.make_env
    track = "reinvent2018"
    observation = "state"             # camera | state | camera_state | lidar | camera_lidar
    reward = "terms"                  # a built-in name, a reward .py file, or [env.reward] weights
    obstacles = { placement = "explicit", positions = [[25.0, "inner"], [60.0, "outer"]] }

    [learner]                         # name, num_envs, then the learner's hyper-parameters
    name = "ppo"
    num_envs = 4
    num_steps = 256

    [train]                           # budget and how often to log / evaluate / checkpoint
    total_steps = 60_000

    [eval]                            # evaluation episodes
    episodes = 3

:func:`load_preset` reads a preset by name (``presets/NAME.toml``) or path,
applies ``--set key=value`` overrides, checks every key and type against the
schema, runs the checks across keys (:mod:`racing.experiment.config.checks`),
and returns the resolved config (a plain dict, every learner
hyper-parameter filled in). Any problem raises :class:`PresetError` with one
line naming the key and the closest valid name. :func:`dump_toml` writes a
resolved config back as TOML, which is itself a valid preset.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import tomllib
import typing
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from racing.drivers.bots import LaneBotConfig
from racing.envs.observation_names import OBSERVATION_ALIASES, ObservationName
from racing.envs.spec import MultiCarSpec, RaceSpec
from racing.envs.stages import STAGES
from racing.errors import RacingError
from racing.experiment.config.checks import Blame, check_config, check_run_values, learner_fields
from racing.experiment.config.learner_registry import LEARNERS
from racing.experiment.config.pipeline_tables import (
    DISTILL_SCHEMA,
    TEACHER_SCHEMA,
    complete_pipeline,
)
from racing.experiment.config.schema import (
    SEED_MAX,
    AnyOf,
    Bounded,
    Choice,
    ListOf,
    PresetError,
    Scalar,
    Table,
    ValueRule,
    check_seed,
    dataclass_table,
    rule_for_hint,
    suggestion,
)
from racing.rewards.terms import TERM_NAMES
from racing.sensing.camera_config import CameraConfig
from racing.sensing.lidar import LIDAR_ALIASES, LidarConfig
from racing.sensing.randomization import ImageRandomization
from racing.sim.obstacles import ObstacleConfig

_ENV_HINTS = typing.get_type_hints(MultiCarSpec)
PRESETS_DIR = Path(__file__).resolve().parents[3] / "presets"

#: Where a preset's [env] differs from the env's own defaults (RaceSpec): training
#: presets learn from the state vector and name their reward "terms" (the default
#: term weights), while a bare env shows its camera.
PRESET_ENV_OVERRIDES: dict[str, Any] = {"observation": "state", "reward": "terms"}
#: The [env] keys every resolved config (config.toml) spells out, valued from RaceSpec.
RESOLVED_ENV_KEYS = ("track", "observation", "action_space", "speed_range", "reward",
                     "frame_stack", "max_steps", "laps")  # fmt: skip
#: [env] keys the run builder handles itself (not env options).
RUN_ENV_KEYS: dict[str, ValueRule] = {
    "object_features": Scalar(int),
    "object_features_view": Choice(("track", "camera")),
    "object_features_horizon": Bounded(Scalar(float), 0.5, 50.0),
}


def _toml_default(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value


DEFAULTS: dict[str, Any] = {
    "name": "",
    "description": "",
    "stage": "time_trial",
    "seed": 0,
    "env": {
        k: PRESET_ENV_OVERRIDES.get(k, _toml_default(getattr(RaceSpec, k)))
        for k in RESOLVED_ENV_KEYS
    },
    "learner": {"name": "ppo", "num_envs": 4},
    "train": {
        "total_steps": 100_000,
        "log_every": 2048,
        "eval_every": 20_000,
        "checkpoint_every": 10_000,
        "eval_episodes": 2,
        # Training-time evaluations start at the line, as `race eval` does; from a fixed
        # start a deterministic policy drives the same episode every time, so with
        # eval_random_start = true the episodes start at seeded random poses instead.
        "eval_random_start": False,
        # true: each of the learner's envs steps in a process of its own (both cores
        # step envs during a rollout; a single-car learner's envs only).
        "env_processes": False,
        # N > 0: the rollouts run in N forked worker processes, one message per
        # rollout (PPO: learner.num_envs split over them; MADDPG: chunks); Ray's
        # rollout workers on this machine without Ray (ppo, maddpg, robust_maddpg).
        "rollout_workers": 0,
    },
    "eval": {"episodes": 3, "seed": 10_000, "max_steps": 2000, "random_start": False},
}

_REWARD_WEIGHTS = Table({t: Scalar(float) for t in TERM_NAMES})
#: The preset (TOML) form of the env options whose Python type is richer than TOML's.
_ENV_VALUE_RULES: dict[str, ValueRule] = {
    "track": AnyOf(Scalar(str), ListOf(Scalar(str))),
    "observation": Choice(typing.get_args(ObservationName), OBSERVATION_ALIASES),
    "action_space": AnyOf(Choice(["continuous", "discrete"]), ListOf(ListOf(Scalar(float), 2))),
    "speed_range": ListOf(Scalar(float), 2),
    "steering_range": ListOf(Scalar(float), 2),
    "reward": AnyOf(Scalar(str), _REWARD_WEIGHTS),
    "camera": dataclass_table(CameraConfig),
    "lidar": dataclass_table(LidarConfig, aliases=LIDAR_ALIASES),
    "obstacles": AnyOf(Scalar(int), dataclass_table(ObstacleConfig)),
    "bots": ListOf(dataclass_table(LaneBotConfig)),
    "image_randomization": dataclass_table(ImageRandomization),
    "start_slots": ListOf(Scalar(int)),
}
#: The [env] table: every field of MultiCarSpec (RaceSpec plus the grid), typed from
#: its hints where TOML can say them, plus the run builder's own keys.
ENV_SCHEMA = Table(
    {
        **{
            f.name: _ENV_VALUE_RULES.get(f.name) or rule_for_hint(_ENV_HINTS[f.name])
            for f in dataclasses.fields(MultiCarSpec)
        },
        **RUN_ENV_KEYS,
    }
)
#: Seeds: torch, NumPy and PyBullet take any of these; beyond, some overflow.
SEED = Bounded(Scalar(int), 0, SEED_MAX)
_POSITIVE = Bounded(Scalar(int), 1)
#: ``eval_every = 0``: evaluate only at the end; ``checkpoint_every = 0``: save only
#: at the end (and on a stop signal). A run of 0 steps trains nothing: refused.
TRAIN_SCHEMA = Table(
    {
        "total_steps": _POSITIVE,
        "log_every": _POSITIVE,
        "eval_every": Bounded(Scalar(int), 0),
        "checkpoint_every": Bounded(Scalar(int), 0),
        "eval_episodes": _POSITIVE,
        "eval_random_start": Scalar(bool),
        "env_processes": Scalar(bool),
        "rollout_workers": Bounded(Scalar(int), 0, 256),
    }
)
EVAL_SCHEMA = Table(
    {
        "episodes": _POSITIVE,
        "seed": SEED,
        "max_steps": _POSITIVE,
        "random_start": Scalar(bool),
    }
)


#: Ranges of learner hyper-parameters, by name: a learning rate of 0 trains nothing
#: (every weight stays), above 1 the first update blows the nets up; discounts and
#: averaging rates are fractions.
_UNIT = Bounded(Scalar(float), 0.0, 1.0)
_LEARNER_BOUNDS: dict[str, ValueRule] = {
    "gamma": _UNIT,
    "gae_lambda": _UNIT,
    "tau": _UNIT,
    "clip_coef": Bounded(Scalar(float), 0.0, low_open=True),
    "ent_coef": Bounded(Scalar(float), 0.0),
    "vf_coef": Bounded(Scalar(float), 0.0),
    "max_grad_norm": Bounded(Scalar(float), 0.0),
    "noise_std": Bounded(Scalar(float), 0.0),
}
_LR = Bounded(Scalar(float), 0.0, 1.0, low_open=True)


def learner_schema(name: str) -> Table:
    """``name``, ``num_envs`` and every hyper-parameter of learner ``name`` but its seed."""
    entry = LEARNERS[name]
    fields: dict[str, ValueRule] = {"name": Choice(sorted(LEARNERS)), "num_envs": Scalar(int)}
    defaults = {f.name: f.default for f in dataclasses.fields(entry.config_cls)}
    for key, rule in dataclass_table(entry.config_cls, exclude=("seed",)).fields.items():
        bounded = _LEARNER_BOUNDS.get(key)
        if key == "lr" or key.endswith("_lr"):
            # A rate whose default is 0 means "another rate's" (term_critic_lr): 0 is valid.
            default = defaults.get(key)
            zero_ok = isinstance(default, int | float) and default == 0
            bounded = _UNIT if zero_ok else _LR
        fields[key] = bounded if bounded is not None and isinstance(rule, Scalar) else rule
    return Table(fields)


def top_schema(learner: str) -> Table:
    """The schema of a whole preset whose learner is ``learner`` (its [learner] table differs)."""
    return Table(
        {
            "name": Scalar(str),
            "description": Scalar(str),
            "stage": Choice(list(STAGES)),
            "seed": SEED,
            "env": ENV_SCHEMA,
            "learner": learner_schema(learner),
            "train": TRAIN_SCHEMA,
            "eval": EVAL_SCHEMA,
            "teacher": TEACHER_SCHEMA,
            "distill": DISTILL_SCHEMA,
        }
    )


# ---------------------------------------------------------------------- files
def preset_names() -> list[str]:
    """Names of the shipped presets (``presets/*.toml``)."""
    return sorted(p.stem for p in PRESETS_DIR.glob("*.toml"))


def preset_path(name_or_path: str | Path) -> Path:
    """The file of a shipped preset name, or the given path; missing -> PresetError."""
    text = str(name_or_path)
    if text.endswith(".toml") or "/" in text or Path(text).is_file():
        path = Path(text)
        if not path.is_file():
            raise PresetError(f"preset file {text!r} not found")
        return path
    path = PRESETS_DIR / f"{text}.toml"
    if not path.is_file():
        raise PresetError(f"unknown preset {text!r}{suggestion(text, preset_names())}")
    return path


def read_toml(path: Path) -> dict[str, Any]:
    """Read a TOML file; unreadable or invalid files raise one PresetError line.

    Decoded as "utf-8-sig": editors on Windows save UTF-8 with a byte-order mark,
    which TOML's parser would report as an invalid statement at line 1.
    """
    try:
        return tomllib.loads(path.read_bytes().decode("utf-8-sig"))
    except UnicodeDecodeError as exc:
        raise PresetError(
            f"{path}: not valid TOML (not UTF-8 text: byte {exc.object[exc.start]:#04x} "
            f"at offset {exc.start})"
        ) from exc
    except tomllib.TOMLDecodeError as exc:
        raise PresetError(f"{path}: not valid TOML ({exc})") from exc
    except OSError as exc:
        raise PresetError(f"{path}: cannot read ({exc.strerror or exc})") from exc


# ---------------------------------------------------------------------- overrides
def parse_override(text: str) -> tuple[list[str], Any]:
    """``"env.track=oval"`` -> (["env", "track"], "oval"); the value is read as a TOML
    value (numbers, booleans, arrays, inline tables) and otherwise taken as a string."""
    if "=" not in text:
        raise PresetError(f"--set {text!r}: expected KEY=VALUE, for example env.track=oval")
    key, raw = text.split("=", 1)
    key = key.strip()
    parts = key.split(".")
    if not key or any(not p for p in parts):
        raise PresetError(f"--set {text!r}: bad key {key!r}")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    return parts, value


def nest(parts: Sequence[str], value: Any) -> dict[str, Any]:
    """``(["a", "b"], v)`` -> ``{"a": {"b": v}}``: an override as a table to merge."""
    out: dict[str, Any] = {}
    cur = out
    for p in parts[:-1]:
        cur = cur.setdefault(p, {})
    cur[parts[-1]] = value
    return out


def deep_merge(base: Mapping[str, Any], extra: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` updated by ``extra``; tables merge, everything else is replaced."""
    out = copy.deepcopy(dict(base))
    for k, v in extra.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


# ---------------------------------------------------------------------- resolution
def _learner_name(*layers: Mapping[str, Any]) -> str:
    name = "ppo"
    for layer in layers:
        value = layer.get("learner", {})
        if isinstance(value, Mapping) and isinstance(value.get("name"), str):
            name = value["name"]
    return name


def _split_keys(
    table: Mapping[str, Any], keys: Mapping[str, str]
) -> tuple[dict[str, Any], list[tuple[str, Any]]]:
    """``table`` without the dotted ``keys`` it holds, and those keys with their values."""
    rest = copy.deepcopy(dict(table))
    picked: list[tuple[str, Any]] = []
    for key in keys:
        *heads, last = key.split(".")
        cur: Any = rest
        for head in heads:
            cur = cur.get(head) if isinstance(cur, Mapping) else None
        if isinstance(cur, dict) and last in cur:
            picked.append((key, cur.pop(last)))
    return rest, picked


def load_preset(
    name_or_path: str | Path,
    overrides: Sequence[str] = (),
    seed: int | None = None,
    *,
    source: str | None = None,
    origins: Mapping[str, str] | None = None,
) -> dict[str, Any]:
    """The resolved, validated config of a preset plus ``--set`` overrides and seed.

    A preset written by a program (``race import-deepracer``) is a temporary file
    the user never saw: ``source`` names it in messages instead of its path, and
    ``origins`` maps a dotted key to what the user gave for it (``"learner.lr"``:
    ``"DIR/hyperparameters.json: lr = 5.0"``), so a refused value names that.
    """
    path = preset_path(name_or_path)
    where = source or str(path)
    given = dict(origins or {})
    raw = read_toml(path)
    sets = [(text, parse_override(text)) for text in overrides]
    layers = [raw] + [nest(parts, value) for _, (parts, value) in sets]
    learner = _learner_name(DEFAULTS, *layers)
    if learner not in LEARNERS:
        src = where if _learner_name(raw) == learner else "--set"
        raise PresetError(
            f"{src}: learner.name = {learner!r} is not valid{suggestion(learner, sorted(LEARNERS))}"
        )
    schema = top_schema(learner)
    rest, picked = _split_keys(raw, given)
    merged = schema.check(rest, "", where)
    for key, value in picked:
        merged = deep_merge(merged, schema.check(nest(key.split("."), value), "", given[key]))
    for text, (parts, value) in sets:
        merged = deep_merge(merged, schema.check(nest(parts, value), "", f"--set {text}"))
    if seed is not None:
        check_seed(seed, "--seed")
        merged["seed"] = seed
    config = deep_merge(DEFAULTS, merged)
    if not config["name"]:
        config["name"] = path.stem
    entry = LEARNERS[learner]
    blame = Blame(where, {".".join(parts): f"--set {text}" for text, (parts, _) in sets}, given)
    if seed is not None:
        blame.sets["seed"] = f"--seed {seed}"
    try:  # older key names (an uncertainty spec's kind) under their current ones
        given_fields = entry.config_cls.current_fields(learner_fields(config["learner"]))
    except ValueError as exc:
        raise PresetError(f"{blame('learner')}: {str(exc).splitlines()[0]}") from exc
    fields = deep_merge(entry.config_fields(), given_fields)
    if entry.complete is not None:
        try:
            fields = entry.complete(fields, config["env"])
        except ValueError as exc:
            raise PresetError(f"{blame('learner')}: {str(exc).splitlines()[0]}") from exc
    head: dict[str, Any] = {"name": learner}
    if not entry.multi_agent:
        head["num_envs"] = config["learner"].get("num_envs", 4)
    elif "num_envs" in config["learner"] and "num_envs" in raw.get("learner", {}):
        raise PresetError(f"{where}: learner.num_envs is only for single-car learners (PPO)")
    config["learner"] = {**head, **fields}
    check_config(config, path, blame)
    check_run_values(config, blame)
    complete_pipeline(config, blame)
    return config


# ---------------------------------------------------------------------- TOML out
def _toml_key(k: str) -> str:
    return k if k.replace("_", "").replace("-", "").isalnum() else '"' + k.replace('"', '\\"') + '"'


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise RacingError(f"TOML cannot hold {v}")
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise RacingError(f"TOML cannot hold a {type(v).__name__}")


def dump_toml(config: Mapping[str, Any]) -> str:
    """TOML text for a config of scalars, arrays and tables (two levels of sections)."""
    lines: list[str] = []
    tables = {k: v for k, v in config.items() if isinstance(v, Mapping)}
    for k, v in config.items():
        if not isinstance(v, Mapping) and v is not None:
            lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
    for name, table in tables.items():
        lines.append("")
        lines.append(f"[{_toml_key(name)}]")
        for k, v in table.items():
            if v is not None:
                lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
    return "\n".join(lines) + "\n"


def summarize(config: Mapping[str, Any]) -> str:
    """One line about a resolved preset, for ``race presets``."""
    env = config["env"]
    return (
        f"stage {config['stage']}, {config['learner']['name']}, track {Path(str(env['track'])).stem}, "
        f"{env['observation']} obs, {config['train']['total_steps']:,} steps"
    )
