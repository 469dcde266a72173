"""The ``[teacher]`` and ``[distill]`` tables of a camera preset that trains itself.

A camera preset with a ``[teacher]`` table is a pipeline: ``race train`` trains
(or reuses) the state teacher it names, distils it into the camera student the
rest of the preset describes (DAgger, ``[distill]``), and evaluates the student
(:mod:`racing.experiment.distill.pipeline`)::

    [teacher]
    preset = "stage1_camera_teacher"  # or run = "runs/teacher" (race train --teacher RUN)
    total_steps = 0                   # 0: the teacher preset's own train.total_steps
    set = []                          # more KEY=VALUE overrides for the teacher preset
    check_every = 20_480              # validate the teacher every N steps (0: never, train it all)
    check_episodes = 10               # random-start episodes per validation
    check_laps_pct = 95.0             # a validation passes at >= this share of laps
    check_crashes = 0                 # and at most this many crashes
    check_wins_pct = 0.0              # and, racing bots, wins at least this share (0: any)
    check_times = 2                   # stop after this many passes in a row
    check_seed = 20_000               # validation k plays seeds from 20_000 + k * check_episodes

    [distill]                         # DAgger (robust_marl.algos.distill.DAggerConfig)
    steps = 65_536
    iterations = 8
    updates_per_sample = 16.0
    batch_size = 128
    fit_threads = 0                   # torch threads of the fitting (0: the process's)
    fit_every = 0                     # fit every N samples beside the env steps, in a
                                      # process of its own (0: after each round's steps)
    check_episodes = 0                # validate each round on N random starts, the best
                                      # round is the student (0: the last round is)
    check_from = 0                    # the first round validated (from 0)
    check_seed = 50_000               # the validations' starts: seeds from 50_000
    average_rounds = 1                # the student: the mean weights of the last N rounds
    action_noise = 0.0                # std of noise on the executed actions while gathering
    aux_weight = 0.0                  # weight of predicting the teacher's observation from
                                      # the student's image features (0: no such loss)
    loss = "mse"                      # the action's loss: "mse" (the teacher's mean action
                                      # where frames look alike) or "l1" (its median)

The validations' seeds (the teacher's and the student's) must not reach the final
evaluation's, ``eval.seed`` to ``eval.seed + eval.episodes - 1``: the pipeline's
final evaluation then scores episodes that chose nothing.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from racing.experiment.config.learner_registry import LEARNERS
from racing.experiment.config.schema import Bounded, Choice, ListOf, PresetError, Scalar, Table
from robust_marl.algos.configs import DISTILL_LOSSES

TEACHER_DEFAULTS: dict[str, Any] = {
    "preset": "",
    "run": "",
    "total_steps": 0,
    "set": [],
    "check_every": 0,
    "check_episodes": 10,
    "check_laps_pct": 95.0,
    "check_crashes": 0,
    "check_wins_pct": 0.0,
    "check_times": 2,
    "check_seed": 20_000,
}
DISTILL_DEFAULTS: dict[str, Any] = {
    "steps": 65_536,
    "iterations": 8,
    "beta0": 1.0,
    "beta_decay": 0.5,
    "updates_per_sample": 16.0,
    "batch_size": 128,
    "lr": 1e-3,
    "fit_threads": 0,
    "fit_every": 0,
    "check_episodes": 0,
    "check_from": 0,
    "check_seed": 50_000,
    "average_rounds": 1,
    "action_noise": 0.0,
    "aux_weight": 0.0,
    "loss": "mse",
}
_POS = Bounded(Scalar(int), 1)
_UNIT = Bounded(Scalar(float), 0.0, 1.0)
TEACHER_SCHEMA = Table(
    {
        "preset": Scalar(str),
        "run": Scalar(str),
        "total_steps": Bounded(Scalar(int), 0),
        "set": ListOf(Scalar(str)),
        "check_every": Bounded(Scalar(int), 0),
        "check_episodes": _POS,
        "check_laps_pct": Bounded(Scalar(float), 0.0, 100.0),
        "check_crashes": Bounded(Scalar(int), 0),
        "check_wins_pct": Bounded(Scalar(float), 0.0, 100.0),
        "check_times": _POS,
        "check_seed": Bounded(Scalar(int), 0),
    }
)
DISTILL_SCHEMA = Table(
    {
        "steps": _POS,
        "iterations": _POS,
        "beta0": _UNIT,
        "beta_decay": _UNIT,
        "updates_per_sample": Bounded(Scalar(float), 0.0, low_open=True),
        "batch_size": _POS,
        "lr": Bounded(Scalar(float), 0.0, 1.0, low_open=True),
        "fit_threads": Bounded(Scalar(int), 0, 64),
        "fit_every": Bounded(Scalar(int), 0),
        "check_episodes": Bounded(Scalar(int), 0),
        "check_from": Bounded(Scalar(int), 0),
        "check_seed": Bounded(Scalar(int), 0),
        "average_rounds": _POS,
        "action_noise": _UNIT,
        "aux_weight": Bounded(Scalar(float), 0.0, 100.0),
        "loss": Choice(DISTILL_LOSSES),
    }
)


def is_pipeline(config: Mapping[str, Any]) -> bool:
    """Whether ``race train`` of this config runs teacher, student and evaluation."""
    return "teacher" in config


def without_pipeline(config: Mapping[str, Any]) -> dict[str, Any]:
    """The student's own config: ``config`` less its ``[teacher]`` and ``[distill]``.

    A student run's config.toml holds this, so that the run is a plain PPO camera run:
    ``race train --preset RUN/config.toml --init-from RUN`` fine-tunes it by RL.
    """
    return {k: v for k, v in config.items() if k not in ("teacher", "distill")}


def complete_pipeline(config: dict[str, Any], where: Callable[[str], str]) -> None:
    """Fill the defaults of ``[teacher]`` / ``[distill]`` and check them across keys;
    ``where(key)`` names the file or ``--set`` that gave a key."""
    if "distill" in config and "teacher" not in config:
        raise PresetError(
            f"{where('distill')}: a [distill] table needs a [teacher] table "
            "(teacher.preset or teacher.run)"
        )
    if "teacher" not in config:
        return
    teacher = {**TEACHER_DEFAULTS, **config["teacher"]}
    config["teacher"] = teacher
    config["distill"] = {**DISTILL_DEFAULTS, **config.get("distill", {})}
    if bool(teacher["preset"]) == bool(teacher["run"]):
        raise PresetError(
            f"{where('teacher')}: [teacher] needs exactly one of teacher.preset (a preset to "
            f"train) or teacher.run (a trained run), got preset = {teacher['preset']!r}, "
            f"run = {teacher['run']!r}"
        )
    if teacher["run"] and (teacher["total_steps"] or teacher["set"]):
        raise PresetError(
            f"{where('teacher')}: teacher.total_steps and teacher.set are for a teacher "
            "preset; a teacher run is used as it is"
        )
    if teacher["check_every"] and teacher["check_seed"] == config["eval"]["seed"]:
        raise PresetError(
            f"{where('teacher.check_seed')}: teacher.check_seed ({teacher['check_seed']}) "
            "must differ from eval.seed: the final evaluation's episodes must choose nothing"
        )
    distill = config["distill"]
    first, n = int(config["eval"]["seed"]), int(config["eval"]["episodes"])
    if distill["check_episodes"] and (
        distill["check_seed"] < first + n
        and first < distill["check_seed"] + distill["check_episodes"]
    ):
        raise PresetError(
            f"{where('distill.check_seed')}: the student's validations (seeds "
            f"{distill['check_seed']}-{distill['check_seed'] + distill['check_episodes'] - 1}) "
            f"meet the final evaluation's ({first}-{first + n - 1}): the final evaluation's "
            "episodes must choose nothing"
        )
    if distill["check_episodes"] and distill["check_from"] >= distill["iterations"]:
        raise PresetError(
            f"{where('distill.check_from')}: distill.check_from ({distill['check_from']}) "
            f"must be a round, below distill.iterations ({distill['iterations']})"
        )
    if distill["average_rounds"] > distill["iterations"]:
        raise PresetError(
            f"{where('distill.average_rounds')}: distill.average_rounds "
            f"({distill['average_rounds']}) must be at most distill.iterations "
            f"({distill['iterations']})"
        )
    if distill["average_rounds"] > 1 and distill["check_episodes"]:
        raise PresetError(
            f"{where('distill.average_rounds')}: distill.average_rounds > 1 makes a student no "
            "round was, and distill.check_episodes chooses one of the rounds: set one of them"
        )
    if distill["steps"] < distill["iterations"]:
        raise PresetError(
            f"{where('distill.steps')}: distill.steps ({distill['steps']}) must be at least "
            f"distill.iterations ({distill['iterations']})"
        )
    if distill["aux_weight"] and LEARNERS[config["learner"]["name"]].multi_agent:
        raise PresetError(
            f"{where('distill.aux_weight')}: distill.aux_weight is for a single-car camera "
            "student; a multi-car student has no auxiliary head"
        )
    if config["env"]["observation"] != "camera":
        raise PresetError(
            f"{where('teacher')}: a [teacher] table is for a camera student "
            f"(env.observation = 'camera'), got {config['env']['observation']!r}"
        )
