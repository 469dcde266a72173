"""A single-car distillation pair: a PPO camera student of a single-car PPO teacher.

The student's race is a vector env of observation "camera_state" (the camera for the
student, the state vector and the teacher's box features for the teacher). With
``learner.critic_obs = "state"`` the student's value function reads what the
teacher's read, so it starts from the teacher's value head.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import torch

from racing.envs.object_features import HORIZON, ObjectFeatures
from racing.envs.race_env import RaceEnv
from racing.envs.stages import make_env
from racing.experiment.config.learner_registry import LEARNERS
from racing.experiment.distill.pair_setup import DistillSetup, PairInputs
from racing.experiment.distill.pairs import object_features_view
from racing.experiment.runs.env_factory import env_spec, make_eval_env, object_features_horizon
from racing.experiment.runs.episode_stats import (
    EpisodeRecords,
    EpisodeStats,
    stats_in_subprocess,
)
from racing.experiment.runs.learner_factory import build_learner
from racing.sim.quiet import quiet_native_output
from robust_marl.algos.distill import Auxiliary, Regressor
from robust_marl.algos.ppo import PPO, make_vector_env


def make_distill_env(
    student: Mapping[str, Any], teacher_k: int, sink: list[dict[str, float]],
    teacher_view: str = "track", processes: bool = False, teacher_horizon: float = HORIZON,
) -> Any:  # fmt: skip
    """The student's race as a vector env of observation "camera_state": the camera for
    the student, the state vector (+ the teacher's box features) for the teacher.
    ``processes`` (the student's ``train.env_processes``): each sub-env steps in a
    process of its own, its finished episodes reaching ``sink`` through the infos."""
    stage, opts = env_spec(student)
    opts["observation"] = "camera_state"

    def bare() -> Any:
        env = make_env(stage, **opts)
        assert isinstance(env, RaceEnv)
        if teacher_k < 1:
            return env
        return ObjectFeatures(env, teacher_k, horizon=teacher_horizon, view=teacher_view)

    n = int(student["learner"]["num_envs"])
    if processes:
        workers = [stats_in_subprocess(bare)] * n
        return EpisodeRecords(make_vector_env(workers, asynchronous=True), sink)
    with quiet_native_output():
        return make_vector_env([lambda: EpisodeStats(bare(), sink)] * n)


def build_student(student: Mapping[str, Any], venv: Any) -> PPO:
    """The student PPO learner, on the spaces ``race train`` would give it."""
    entry = LEARNERS["ppo"]
    if student["learner"].get("critic_obs") == "state":
        learner = build_learner(entry, student, venv)
    else:
        camera_only = _CameraOnly(venv)
        learner = build_learner(entry, student, camera_only)
    assert isinstance(learner, PPO)
    return learner


class _CameraOnly:
    """A vector env's metadata with the camera part of its observation space."""

    def __init__(self, venv: Any) -> None:
        self.metadata = venv.metadata
        self.single_observation_space = venv.single_observation_space.spaces["camera"]
        self.single_action_space = venv.single_action_space
        self.num_envs = venv.num_envs


def start_from_teacher(student: PPO, teacher: PPO) -> list[str]:
    """Copy the teacher's value head (when the student's critic reads the same state)
    and its exploration noise into the student; returns what was copied."""
    copied = []
    if student.config.critic_obs == "state":
        t_sd, s_sd = teacher.net.v_head.state_dict(), student.net.v_head.state_dict()
        same = t_sd.keys() == s_sd.keys() and all(t_sd[k].shape == s_sd[k].shape for k in t_sd)
        t_width = teacher.net.v_encoder.out_dim if teacher.net.v_encoder else -1
        s_width = student.net.v_encoder.out_dim if student.net.v_encoder else -2
        if same and t_width == s_width:
            student.net.v_head.load_state_dict(t_sd)
            copied.append("value head")
    with torch.no_grad():
        student.net.log_std.copy_(teacher.net.log_std)
    copied.append("log std")
    return copied


def teacher_state_head(net: Any, state_space: Any) -> Auxiliary:
    """A linear head from the student's image features to the teacher's observation
    (its state vector and box features), zero at the start: the auxiliary target of
    ``distill.aux_weight``. Fitted beside the student, never saved with it."""
    head = torch.nn.Linear(net.pi_encoder.out_dim, int(np.prod(state_space.shape)))
    with torch.no_grad():  # zeros: no draw from torch's global generator
        head.weight.zero_()
        head.bias.zero_()
    return Auxiliary(
        key="state",
        encode=lambda x: net.pi_encoder(net.actor_obs(x)),
        act=net.pi_head,
        head=head,
    )


def single_car_setup(pair: PairInputs) -> DistillSetup:
    """A PPO camera student of a single-car PPO teacher."""
    config, t_config = pair.config, pair.teacher_config
    t_k = int(t_config["env"].get("object_features", 0))
    processes = bool(config["train"].get("env_processes"))
    venv = make_distill_env(config, t_k, pair.episodes, object_features_view(t_config), processes,
                            object_features_horizon(t_config))  # fmt: skip
    eval_env = make_eval_env(config, training=True)
    state_space = venv.single_observation_space.spaces["state"]
    teacher = LEARNERS["ppo"].restore(
        pair.teacher_checkpoint, (state_space, venv.single_action_space)
    )
    assert isinstance(teacher, PPO)
    student = build_student(config, venv)
    copied = pair.warm_start(LEARNERS["ppo"], student, start_from_teacher(student, teacher))
    net = student.net
    teacher_policy = teacher.policy()

    def teach(obs: Mapping[str, Any]) -> Any:
        with torch.no_grad():
            raw = teacher_policy(torch.as_tensor(obs["state"], dtype=torch.float32))
        return raw.numpy()

    regressor = Regressor(
        lambda x: net.mean_action(x),
        [*net.pi_encoder.parameters(), *net.pi_head.parameters()],
        pair.dagger,
        auxiliary=teacher_state_head(net, state_space) if pair.dagger.aux_weight else None,
    )
    return DistillSetup(venv, eval_env, teach, regressor, student, teacher.global_step, copied)
