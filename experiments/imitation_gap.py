"""Where a camera student's imitation error lives: per action, and the teacher's own jitter.

The student drives its race (deterministic, the student env of ``race distill``:
camera for the student, state + box features for the teacher); at every step the
teacher labels the state. Prints one JSON object of means over steps and sub-envs,
in the unit action box ([-1, 1]; steering first, then speed):

* ``student_error``: mean |student - teacher|;
* ``teacher_jitter`` / ``student_jitter``: mean |a_t - a_{t-1}| of each policy's
  actions, the zig-zag: a teacher that swings its steering by a large part of the
  range every step sets its student a target whose phase two frames barely show;
* ``smoothed_error``: |EMA(student) - EMA(teacher)| (EMA weight 0.4), the error
  left at low frequency;
* ``teacher_saturated``: share of the teacher's actions at the box's edge;
* ``by_box_distance`` (a teacher with box features): ``student_error`` and the share of
  steps, by how far ahead the nearest box the teacher is told of stands (metres; "none":
  no box listed). Where the teacher begins to steer round a box, the student's error is
  several times its error elsewhere;
* ``by_car_gap`` (a teacher told of other cars, ``env.opponent_features``): the same by
  the gap along the track to the nearest car it is told of (metres, < 0 alongside or
  behind; "none": no car listed): whether a stage 2 student misreads the bots it passes
  or the road it drives alone.

    python -m experiments.imitation_gap TEACHER_RUN STUDENT_RUN [--steps 600] [--best]
"""

from __future__ import annotations

import argparse
import json
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray

from racing.envs.opponent_features import AHEAD, PER_CAR
from racing.experiment.config.learner_registry import LEARNERS
from racing.experiment.config.presets import load_preset
from racing.experiment.distill.single_car import build_student, make_distill_env
from racing.experiment.distill.student_run import teacher_checkpoint
from racing.experiment.runs.env_factory import object_features_horizon
from racing.experiment.runs.run_dir import find_run
from robust_marl.common.nets import ActionScaler


def ema(x: NDArray[Any], weight: float = 0.4) -> NDArray[Any]:
    """Exponential moving average along axis 0."""
    out = np.zeros_like(x)
    acc = x[0]
    for i in range(len(x)):
        acc = weight * x[i] + (1 - weight) * acc
        out[i] = acc
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("teacher")
    p.add_argument("student")
    p.add_argument("--steps", type=int, default=600, help="vector-env steps (4 sub-envs each)")
    p.add_argument("--best", action="store_true", help="the student's best checkpoint, not last")
    p.add_argument("--seed", type=int, default=123)
    args = p.parse_args()
    torch.set_num_threads(1)
    t_cfg_path, t_ckpt = teacher_checkpoint(args.teacher)
    t_cfg = load_preset(t_cfg_path)
    s_cfg_path, s_ckpt = find_run(args.student, best=args.best)
    s_cfg = load_preset(s_cfg_path)
    k = int(t_cfg["env"].get("object_features", 0))
    view = str(t_cfg["env"].get("object_features_view", "track"))
    horizon = object_features_horizon(t_cfg)
    venv = make_distill_env(s_cfg, k, [], view, teacher_horizon=horizon)
    space = venv.single_observation_space.spaces["state"]
    teacher = LEARNERS["ppo"].restore(t_ckpt, (space, venv.single_action_space))
    student = build_student(s_cfg, venv)
    LEARNERS["ppo"].warm_start(student, s_ckpt)
    scaler = ActionScaler(venv.single_action_space)
    obs, _ = venv.reset(seed=args.seed)
    cars = int(t_cfg["env"].get("opponent_features", 0))
    t_rows, s_rows, near_rows, car_rows = [], [], [], []
    for _ in range(args.steps):
        if cars:  # opponent slots end the state vector: (gap / AHEAD, lateral, speed, present)
            first = obs["state"][:, -PER_CAR * cars - 3 * k : len(obs["state"][0]) - 3 * k]
            first = first.reshape(len(first), cars, PER_CAR)[:, 0]
            car_rows.append(np.where(first[:, 3] > 0, first[:, 0] * AHEAD, np.inf))
        if k:  # the nearest listed box: (distance / horizon, lateral, present) first
            first = obs["state"][:, -3 * k :].reshape(len(obs["state"]), k, 3)[:, 0]
            near_rows.append(np.where(first[:, 2] > 0, first[:, 0] * horizon, np.inf))
        with torch.no_grad():
            t = teacher.net.mean_action(torch.as_tensor(obs["state"], dtype=torch.float32))
            s = student.net.mean_action(torch.as_tensor(obs["camera"]))
        t_rows.append(np.clip(t.numpy(), -1, 1))
        s_rows.append(np.clip(s.numpy(), -1, 1))
        obs, *_ = venv.step(scaler.to_env(s_rows[-1]))
    venv.close()
    T, S = np.array(t_rows), np.array(s_rows)  # (steps, envs, action dims)

    def per_dim(x: NDArray[Any]) -> list[float]:
        return [round(float(v), 4) for v in x.mean((0, 1))]

    print(json.dumps({
        "teacher": str(t_ckpt), "student": str(s_ckpt), "steps": int(T.shape[0] * T.shape[1]),
        "actions": ["steering", "speed"],
        "student_error": per_dim(np.abs(S - T)),
        "teacher_jitter": per_dim(np.abs(np.diff(T, axis=0))),
        "student_jitter": per_dim(np.abs(np.diff(S, axis=0))),
        "smoothed_error": per_dim(np.abs(ema(S) - ema(T))),
        "teacher_saturated": per_dim((np.abs(T) > 0.999).astype(float)),
        "by_box_distance": by_box_distance(np.array(near_rows), np.abs(S - T), horizon) if k else [],
        "by_car_gap": by_car_gap(np.array(car_rows), np.abs(S - T)) if cars else [],
    }))  # fmt: skip


def by_box_distance(
    near: NDArray[Any], error: NDArray[Any], horizon: float
) -> list[dict[str, Any]]:
    """Mean error per action and share of steps, by the nearest listed box's distance
    (``near``: (steps, envs) metres, inf where no box is listed): 1 m bins (the first
    one also holds a box just behind the car's centre), then "none"."""
    top = int(np.ceil(horizon))
    bins = [(-np.inf if lo == 0 else float(lo), float(lo + 1)) for lo in range(top)]
    return binned(near, error, bins, [f"{b}-{b + 1}" for b in range(top)], "box_m")


def by_car_gap(near: NDArray[Any], error: NDArray[Any]) -> list[dict[str, Any]]:
    """Mean error per action and share of steps, by the gap along the track to the
    nearest listed car (``near``: (steps, envs) metres, inf where none is listed):
    alongside or behind (< 0), then 1 m bins up to ``AHEAD``, then "none"."""
    top = int(np.ceil(AHEAD))
    bins = [(-np.inf, 0.0)] + [(float(lo), float(lo + 1)) for lo in range(top)]
    labels = ["behind"] + [f"{b}-{b + 1}" for b in range(top)]
    return binned(near, error, bins, labels, "car_m")


def binned(
    near: NDArray[Any], error: NDArray[Any], bins: list[tuple[float, float]],
    labels: list[str], key: str,
) -> list[dict[str, Any]]:  # fmt: skip
    """The rows of :func:`by_box_distance` and :func:`by_car_gap`; an empty bin is left out."""
    rows = []
    for (lo, hi), label in [*zip(bins, labels, strict=True), ((np.inf, np.inf), "none")]:
        m = np.isinf(near) if label == "none" else (near >= lo) & (near < hi)
        if m.any():
            rows.append({key: label, "share": round(float(m.mean()), 4),
                         "student_error": [round(float(v), 4) for v in error[m].mean(0)]})  # fmt: skip
    return rows


if __name__ == "__main__":
    main()
