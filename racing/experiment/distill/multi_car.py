"""``race distill`` for multi-agent runs: one camera student per car, each car's own teacher.

The teacher is a run of a multi-agent learner (MADDPG, MATD3, MAPPO, robust
MADDPG) that learned from the state vector, on the PettingZoo env
(:class:`~racing.envs.multicar_env.MultiCarRaceEnv`: stage 3, or stage 2's
learner among bots). DAgger drives the student's race with observation "camera_state":
every car's camera frame goes to its student, its state vector to its teacher,
and car ``i``'s label is car ``i``'s teacher actor on car ``i``'s own state
(:mod:`robust_marl.algos.distill_parallel`). Decentralised on both sides: no
student reads another car's camera, no teacher another car's state.

The default student is MAPPO (the learner of ``presets/stage3_camera_mappo.toml``:
camera actors, a value net on the god-camera ``state()``), for three reasons.
Its actor is a Gaussian whose mean is what DAgger fits, so the distilled policy
*is* the policy PPO fine-tunes, with an exploration noise we choose (the
teacher's log std for a MAPPO teacher), while a MADDPG student's RL would start
with ``learning_starts`` steps of uniform random actions and actor updates
against a critic that has never seen the student. Its value net reads
``state()``, which a MAPPO teacher's value net reads too, so it carries over.
And PPO's clipped updates keep the fine-tuned policy near the distilled one.
The student mirrors the teacher's actor sharing: a MADDPG teacher has one actor
per car, so each car gets its own camera student (``share_actor = false``); a
MAPPO teacher with a shared actor gives a shared student (one batched forward
pass for all cars). Any multi-agent camera preset may be the student instead
(``--preset stage3_camera_matd3`` is MATD3 with camera actors and critics on
``state()``); its critics start from the teacher's when they read the same input.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any

from racing.envs.multicar_env import MultiCarRaceEnv
from racing.envs.stages import make_parallel_env
from racing.experiment.config.learner_registry import LEARNERS
from racing.experiment.distill.pair_setup import DistillSetup, PairInputs
from racing.experiment.runs.env_factory import env_spec, make_eval_env
from racing.experiment.runs.episode_stats import ParallelEpisodeStats
from racing.experiment.runs.learner_factory import PolicySpaces, build_learner
from racing.sim.quiet import quiet_native_output
from robust_marl.algos.distill import Regressor
from robust_marl.algos.distill_parallel import (
    AgentStreams,
    start_from_teacher,
    student_of,
    sync_targets,
    teacher_of,
)

#: The default student's learner (presets/stage3_camera_mappo.toml's MAPPO), for
#: teachers that are not MAPPO runs; ``share_actor`` follows the teacher.
DEFAULT_STUDENT_LEARNER: dict[str, Any] = {
    "name": "mappo",
    "num_steps": 1024,
    "update_epochs": 5,
    "num_minibatches": 4,
    "actor_lr": 3e-4,
    "critic_lr": 1e-3,
    "share_actor": False,
    "init_log_std": -0.5,
    "actor_hidden": [64, 64],
    "critic_hidden": [256, 256],
}


def derive_student(teacher: Mapping[str, Any], student_env: Mapping[str, Any]) -> dict[str, Any]:
    """The default student config of a multi-agent teacher: its race through
    ``student_env``'s camera, with a MAPPO learner (the teacher's own table when the
    teacher is MAPPO)."""
    base = copy.deepcopy(dict(teacher))
    base["env"] = {**base["env"], **student_env, "opponent_features": 0}
    if teacher["learner"]["name"] == "mappo":
        base["learner"] = dict(teacher["learner"])
    else:
        base["learner"] = dict(DEFAULT_STUDENT_LEARNER)
    base["name"] = f"{teacher['name']}_camera"
    base["description"] = f"camera students of {teacher['name']} (race distill, one per car)"
    base["train"] = {**base["train"], "eval_random_start": True}
    return base


def multicar_setup(pair: PairInputs) -> DistillSetup:
    """The :class:`~racing.experiment.distill.pair_setup.DistillSetup` of a multi-car pair."""
    config, t_config = pair.config, pair.teacher_config
    stage, opts = env_spec(config)
    opts["observation"] = "camera_state"
    # The teacher's state vector: its own opponent features (the camera has none).
    opts["opponent_features"] = int(t_config["env"].get("opponent_features", 0))
    with quiet_native_output():
        raw = make_parallel_env(stage, **opts)
    assert isinstance(raw, MultiCarRaceEnv)
    streams = AgentStreams(ParallelEpisodeStats(raw, pair.episodes, until="all"), pair.dagger.seed)
    eval_env = make_eval_env(config, training=True)
    t_entry, s_entry = LEARNERS[t_config["learner"]["name"]], LEARNERS[config["learner"]["name"]]
    teacher = t_entry.restore(pair.teacher_checkpoint, PolicySpaces(raw, "state"))
    student = build_learner(s_entry, config, PolicySpaces(raw, "camera"))
    copied = start_from_teacher(student, teacher) or ["own fresh networks (nothing in common)"]
    copied = pair.warm_start(s_entry, student, copied)
    policy, params = student_of(student, streams.agents)
    return DistillSetup(
        env=streams,
        eval_env=eval_env,
        teacher=teacher_of(teacher, streams.agents, "state"),
        regressor=Regressor(policy, params, pair.dagger, by_stream=True),
        student=student,
        teacher_step=int(teacher.global_step),
        copied=copied,
        streams_per_step=len(streams.agents),
        before_save=lambda: sync_targets(student),
    )
