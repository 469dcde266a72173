"""A trained run's deterministic episode, as its exports are checked against it."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from racing.experiment.config.presets import load_preset
from racing.experiment.runs.env_factory import make_eval_env
from racing.experiment.runs.learner_factory import restore_learner
from racing.experiment.runs.run_dir import find_run


def recorded_episode(run: Path, steps: int) -> tuple[list[Any], list[Any], Any]:
    """``steps`` steps of the run's evaluation env (reset with seed 0, again where an
    episode ends) driven by its torch policy: the observations, the actions and the
    env's action map (action -> steering, speed command)."""
    cfg_path, ckpt = find_run(run)
    config = load_preset(cfg_path)
    env = make_eval_env(config)
    learner = restore_learner(config, ckpt, env)
    obs, _ = env.reset(seed=0)
    observations, actions = [], []
    for _ in range(steps):
        action = learner.act(obs)
        observations.append(obs)
        actions.append(action)
        obs, _, term, trunc, _ = env.step(action)
        if term or trunc:
            obs, _ = env.reset()
    amap = env.unwrapped.action_map
    env.close()
    return observations, actions, amap
