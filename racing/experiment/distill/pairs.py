"""Which teacher may teach which student: ``race distill``'s pair checks.

A teacher labels the states of the student's race from the state vector it
learned on, so both must race the same race (stage, track, cars, action space)
and the teacher must be a state policy. A single-car pair is PPO teacher and PPO
camera student; a multi-car pair is two multi-agent learners. Every mismatch is
one :class:`~racing.experiment.config.schema.PresetError` line naming the key.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from racing.experiment.config.learner_registry import LEARNERS
from racing.experiment.config.schema import PresetError
from racing.experiment.runs.env_factory import object_features_horizon

#: Env keys on which teacher and student must agree (the teacher drives the student's race).
SAME_RACE = ("track", "num_cars", "action_space", "speed_range", "steering_range", "bots")


def is_multi_agent(config: Mapping[str, Any]) -> bool:
    """Whether the run's learner races on the PettingZoo env."""
    return LEARNERS[config["learner"]["name"]].multi_agent


def check_pair(teacher: Mapping[str, Any], student: Mapping[str, Any]) -> None:
    """The teacher must be a state policy and drive the student's race: a single-car
    PPO teacher a PPO camera student, a multi-agent one a multi-agent camera student."""
    if teacher["stage"] != student["stage"]:  # first: every other difference follows from it
        raise PresetError(
            f"race distill: stage differs: teacher {teacher['stage']!r}, "
            f"student {student['stage']!r}"
        )
    if is_multi_agent(teacher):
        check_multicar_pair(teacher, student)
        return
    if teacher["learner"]["name"] != "ppo":
        raise PresetError(
            f"race distill: the teacher must be a single-car PPO run or a multi-agent run, "
            f"got learner {teacher['learner']['name']!r}"
        )
    if teacher["env"]["observation"] != "state":
        raise PresetError(
            f"race distill: the teacher must have learned from the state vector, "
            f"got env.observation = {teacher['env']['observation']!r}"
        )
    if student["learner"]["name"] != "ppo" or student["env"]["observation"] != "camera":
        raise PresetError(
            f"race distill: a single-car PPO teacher needs a PPO student with env.observation "
            f"= 'camera', got {student['learner']['name']!r} on {student['env']['observation']!r}"
        )
    for key in ("track", "action_space", "speed_range"):
        if teacher["env"][key] != student["env"][key]:
            raise PresetError(
                f"race distill: env.{key} differs between teacher ({teacher['env'][key]!r}) "
                f"and student ({student['env'][key]!r})"
            )
    t_state, s_state = (str(c["env"].get("state_view", "full")) for c in (teacher, student))
    if t_state != s_state:
        # The teacher reads the student env's state vector: it must be the one it learned on.
        raise PresetError(
            f"race distill: env.state_view differs between teacher ({t_state!r}) and student "
            f"({s_state!r}): the teacher must read the state it learned from"
        )
    t_cam, s_cam = (c["env"].get("camera") for c in (teacher, student))
    if t_state == "camera" and t_cam != s_cam:
        # What a camera-view teacher was told it sees is set by its env.camera.
        raise PresetError(
            f"race distill: env.camera differs between the camera-view teacher ({t_cam!r}) "
            f"and its student ({s_cam!r}): the teacher must have seen what the student sees"
        )
    t_k = int(teacher["env"].get("object_features", 0))
    s_k = int(student["env"].get("object_features", 0))
    if student["learner"].get("critic_obs") == "state" and s_k != t_k:
        raise PresetError(
            f"race distill: the student's value function reads env.object_features = {s_k} "
            f"boxes, the teacher's state has {t_k}: make them equal"
        )
    t_view, s_view = object_features_view(teacher), object_features_view(student)
    if student["learner"].get("critic_obs") == "state" and t_k and s_view != t_view:
        raise PresetError(
            f"race distill: env.object_features_view differs between teacher ({t_view!r}) "
            f"and student ({s_view!r}): the student's value function starts from the teacher's"
        )
    t_far, s_far = (object_features_horizon(c) for c in (teacher, student))
    if student["learner"].get("critic_obs") == "state" and t_k and t_far != s_far:
        raise PresetError(
            f"race distill: env.object_features_horizon differs between teacher ({t_far}) "
            f"and student ({s_far}): the student's value function starts from the teacher's"
        )


def object_features_view(config: Mapping[str, Any]) -> str:
    return str(config["env"].get("object_features_view", "track"))


def check_multicar_pair(teacher: Mapping[str, Any], student: Mapping[str, Any]) -> None:
    """A multi-agent state teacher and a multi-agent camera student of the same race."""
    t_name, s_name = teacher["learner"]["name"], student["learner"]["name"]
    if teacher["env"]["observation"] != "state":
        raise PresetError(
            f"race distill: the teacher must have learned from the state vector, "
            f"got env.observation = {teacher['env']['observation']!r}"
        )
    if not is_multi_agent(student) or student["env"]["observation"] != "camera":
        raise PresetError(
            f"race distill: a multi-car teacher ({t_name}) needs a multi-car camera student "
            f"(mappo, maddpg or robust_maddpg with env.observation = 'camera'), got {s_name!r} "
            f"on {student['env']['observation']!r}"
        )
    for key in SAME_RACE:
        t_val, s_val = teacher["env"].get(key), student["env"].get(key)
        if t_val != s_val:
            raise PresetError(
                f"race distill: env.{key} differs between teacher ({t_val!r}) "
                f"and student ({s_val!r})"
            )
