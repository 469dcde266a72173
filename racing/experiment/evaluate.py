"""Evaluation of a trained policy on a preset's env: DeepRacer metrics, a table, a video.

:func:`run_evaluation` plays ``episodes`` deterministic episodes (episode ``k``
reset with ``seed + k``) and returns per-agent summaries of DeepRacer's
evaluation metrics: completion %, laps completed, lap time, off-track count,
crash count and resets (an episode that a DeepRacer evaluation would have reset:
it ended off the track, in a crash, reversed or immobilised), plus, for races,
the finishing position, overtakes and the win rate (finished first). With
``video`` the first episode is also written as an MP4 by
:class:`racing.render.video.RaceVideo` (top-down map of all cars, chase camera of the
learner, its own camera as an inset, HUD).

The policy is any object with ``act``: one observation to one action for a
Gymnasium env, or a dict of observations to a dict of actions for the
PettingZoo env (PPO and MADDPG learners both qualify).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from racing.envs.multicar_env import MultiCarRaceEnv
from racing.envs.race_env import RaceEnv
from racing.errors import RacingError
from racing.render.video import RaceVideo

RESET_STATUSES = ("offtrack", "crashed", "reversed", "immobilised")


@dataclass
class EpisodeOutcome:
    """One agent's result in one evaluation episode."""

    completion_pct: float
    lap_complete: bool
    lap_time: float | None
    offtrack: int
    crashes: int
    status: str
    position: int
    overtakes: int
    num_cars: int
    ret: float
    steps: int
    terms: dict[str, float] = field(default_factory=dict)  # reward terms summed over the episode

    @property
    def reset(self) -> bool:
        return self.status in RESET_STATUSES

    @property
    def win(self) -> bool:
        return self.lap_complete and self.position == 1


@dataclass
class EvalResult:
    """Per-agent episode outcomes and their summary."""

    episodes: dict[str, list[EpisodeOutcome]]
    video: str | None = None
    video_frames: int = 0
    race: bool = False
    extra: dict[str, Any] = field(default_factory=dict)

    def summary(self) -> dict[str, dict[str, float | None]]:
        out: dict[str, dict[str, float | None]] = {}
        for agent, eps in self.episodes.items():
            laps = [e.lap_time for e in eps if e.lap_time is not None]
            row: dict[str, float | None] = {
                "episodes": float(len(eps)),
                "completion_pct": float(np.mean([e.completion_pct for e in eps])),
                "laps_completed_pct": 100.0 * float(np.mean([e.lap_complete for e in eps])),
                "lap_time_s": float(np.mean(laps)) if laps else None,
                "best_lap_time_s": float(min(laps)) if laps else None,
                "offtrack": float(sum(e.offtrack for e in eps)),
                "crashes": float(sum(e.crashes for e in eps)),
                "resets": float(sum(e.reset for e in eps)),
                "return": float(np.mean([e.ret for e in eps])),
            }
            if self.race:
                row["position"] = float(np.mean([e.position for e in eps]))
                row["overtakes"] = float(np.mean([e.overtakes for e in eps]))
                row["win_rate_pct"] = 100.0 * float(np.mean([e.win for e in eps]))
            out[agent] = row
        return out

    def to_json(self) -> dict[str, Any]:
        return {
            "summary": self.summary(),
            "episodes": {
                a: [{**vars(e), "reset": e.reset, "win": e.win} for e in eps]
                for a, eps in self.episodes.items()
            },
            "video": self.video,
            "video_frames": self.video_frames,
            **self.extra,
        }

    def write_json(self, path: str | Path) -> Path:
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(json.dumps(self.to_json(), indent=2) + "\n")
        return p

    def table(self) -> str:
        """The summary as an aligned text table, one column per agent."""
        summary = self.summary()
        agents = list(summary)
        labels = {
            "episodes": "episodes",
            "completion_pct": "completion %",
            "laps_completed_pct": "laps completed %",
            "lap_time_s": "lap time (s)",
            "best_lap_time_s": "best lap (s)",
            "offtrack": "off-track",
            "crashes": "crashes",
            "resets": "resets",
            "return": "mean return",
            "position": "finishing position",
            "overtakes": "overtakes",
            "win_rate_pct": "win rate %",
        }
        keys = [k for k in labels if k in summary[agents[0]]]

        def fmt(v: float | None, k: str) -> str:
            if v is None:
                return "-"
            if k in ("episodes", "offtrack", "crashes", "resets"):
                return f"{v:.0f}"
            return f"{v:.2f}" if k.endswith("_s") or k in ("position", "overtakes") else f"{v:.1f}"

        width = max(len(labels[k]) for k in keys)
        cols = [max(len(a), 8) for a in agents]
        lines = [
            " " * width + "  " + "  ".join(a.rjust(c) for a, c in zip(agents, cols, strict=True))
        ]
        for k in keys:
            cells = [fmt(summary[a][k], k).rjust(c) for a, c in zip(agents, cols, strict=True)]
            lines.append(labels[k].ljust(width) + "  " + "  ".join(cells))
        return "\n".join(lines)


def _add_terms(total: dict[str, float], info: Mapping[str, Any]) -> None:
    for k, v in info.get("reward_terms", {}).items():
        total[k] = total.get(k, 0.0) + float(v)


def _outcome(
    info: Mapping[str, Any], ret: float, num_cars: int, terms: dict[str, float]
) -> EpisodeOutcome:
    lap_time = info.get("lap_time")
    return EpisodeOutcome(
        completion_pct=float(info["completion_pct"]),
        lap_complete=info.get("episode_status") == "lap_complete",
        lap_time=None if lap_time is None else float(lap_time),
        offtrack=int(info["offtrack_count"]),
        crashes=int(info["crash_count"]),
        status=str(info["episode_status"]),
        position=int(info.get("position", 1)),
        overtakes=int(info.get("overtakes", 0)),
        num_cars=num_cars,
        ret=ret,
        steps=int(info.get("steps", 0)),
        terms=dict(terms),
    )


def _policy_obs(obs: Any, kind: str) -> Any:
    """The part of a (possibly "both" / "camera_lidar") observation the policy was trained on."""
    if isinstance(obs, Mapping) and kind in ("camera", "state", "lidar") and kind in obs:
        return obs[kind]
    return obs


def _camera_of(obs: Any, core: Any, ego: int) -> Any:
    if isinstance(obs, Mapping) and "camera" in obs:
        return obs["camera"]
    if isinstance(obs, np.ndarray) and obs.dtype == np.uint8 and obs.ndim == 3:
        return obs
    return core.camera_image(ego) if core.camera is not None else None


def run_evaluation(
    policy: Any,
    env: RaceEnv | MultiCarRaceEnv | Any,
    episodes: int,
    seed: int,
    policy_obs: str,
    video: str | Path | None = None,
    label: str = "",
) -> EvalResult:
    """Play ``episodes`` episodes with ``policy`` (deterministic) on ``env``."""
    if episodes < 1:
        raise RacingError(f"episodes must be >= 1, got {episodes}")
    if isinstance(env, MultiCarRaceEnv):
        return _eval_parallel(policy, env, episodes, seed, policy_obs, video, label)
    return _eval_gym(policy, env, episodes, seed, policy_obs, video, label)


def _eval_gym(
    policy: Any,
    env: Any,
    episodes: int,
    seed: int,
    kind: str,
    video: str | Path | None,
    label: str,
) -> EvalResult:
    core = env.unwrapped.core  # the env may be wrapped (object features)
    assert core is not None
    num_cars = core.config.num_cars
    outcomes: list[EpisodeOutcome] = []
    writer: RaceVideo | None = None
    for k in range(episodes):
        obs, info = env.reset(seed=seed + k)
        if video is not None and k == 0:
            writer = RaceVideo(video, core.view, ego=0)
            writer.add_frame(_camera_of(obs, core, 0), extra=label)
        total, done = 0.0, False
        terms: dict[str, float] = {}
        while not done:
            obs, reward, term, trunc, info = env.step(policy.act(_policy_obs(obs, kind)))
            total += float(reward)
            _add_terms(terms, info)
            done = bool(term or trunc)
            if writer is not None and k == 0:
                writer.add_frame(_camera_of(obs, core, 0), extra=label)
        outcomes.append(_outcome(info, total, num_cars, terms))
    frames = 0
    if writer is not None:
        writer.close()
        frames = writer.frames
    return EvalResult(
        {"car_0": outcomes},
        video=None if video is None else str(video),
        video_frames=frames,
        race=num_cars > 1,
    )


def _eval_parallel(
    policy: Any,
    env: MultiCarRaceEnv,
    episodes: int,
    seed: int,
    kind: str,
    video: str | Path | None,
    label: str,
) -> EvalResult:
    core = env.core
    assert core is not None
    agents = list(env.possible_agents)
    num_cars = core.config.num_cars
    outcomes: dict[str, list[EpisodeOutcome]] = {a: [] for a in agents}
    writer: RaceVideo | None = None
    frames = 0
    for k in range(episodes):
        obs, infos = env.reset(seed=seed + k)
        last_obs = {a: _policy_obs(obs[a], kind) for a in agents}
        totals = dict.fromkeys(agents, 0.0)
        term_sums: dict[str, dict[str, float]] = {a: {} for a in agents}
        final: dict[str, Mapping[str, Any]] = dict(infos)
        recording = video is not None and k == 0
        if video is not None and k == 0:
            writer = RaceVideo(video, core.view, ego=0)
            writer.add_frame(_camera_of(obs[agents[0]], core, 0), extra=label)
        while env.agents:
            # Finished cars keep their last observation: the policy acts for every agent.
            actions = policy.act(last_obs)
            obs, rewards, _, _, infos = env.step({a: actions[a] for a in env.agents})
            for a, r in rewards.items():
                totals[a] += float(r)
                _add_terms(term_sums[a], infos[a])
                final[a] = infos[a]
                last_obs[a] = _policy_obs(obs[a], kind)
            if writer is not None and recording:
                if agents[0] in env.agents:
                    writer.add_frame(_camera_of(obs[agents[0]], core, 0), extra=label)
                else:  # the learner's race is over and its car parked: stop filming
                    recording = False
        for a in agents:
            outcomes[a].append(_outcome(final[a], totals[a], num_cars, term_sums[a]))
    if writer is not None:
        writer.close()
        frames = writer.frames
    return EvalResult(
        outcomes,
        video=None if video is None else str(video),
        video_frames=frames,
        race=num_cars > 1,
    )


def eval_scalars(result: EvalResult, agents: Sequence[str] | None = None) -> dict[str, float]:
    """Flat numbers for the training log: the mean over agents of each summary value."""
    summary = result.summary()
    names = list(agents or summary)
    out: dict[str, float] = {}
    for key in summary[names[0]]:
        values = [summary[a][key] for a in names if summary[a][key] is not None]
        if values and key != "episodes":
            out[key] = float(np.mean([v for v in values if v is not None]))
    return out


def eval_score(result: EvalResult) -> tuple[float, float, float, float]:
    """How good an evaluation is, for keeping the best checkpoint (higher is better).

    One learner racing bots (stage 2): its win rate first, then completion %, lap
    rate and the fastest mean lap; by completion first, a checkpoint that trails the
    bots round the lap without a crash beat one that overtakes and wins (measured:
    100% completion and 50% wins in training, 20% wins over 20 races). Otherwise
    the weakest car's completion %, then its lap rate, then the fastest mean lap.
    """
    summary = result.summary()
    weakest = min(summary.values(), key=lambda r: r["completion_pct"] or 0.0)
    lap = weakest["lap_time_s"]
    win = float(weakest.get("win_rate_pct") or 0.0) if result.race and len(summary) == 1 else 0.0
    return (
        win,
        float(weakest["completion_pct"] or 0.0),
        float(weakest["laps_completed_pct"] or 0.0),
        -float(lap) if lap is not None else -math.inf,
    )


def robust_returns(result: EvalResult, weight_sets: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """Per agent with an uncertainty set: the mean episode return under the nominal
    weighting, under each named extreme point (hull vertex, box corner), and in the
    exact worst case of the set (a nature that picks one weighting per episode)."""
    out: dict[str, dict[str, Any]] = {}
    for agent, ws in weight_sets.items():
        eps = result.episodes.get(agent, [])
        if not eps:
            continue
        t = np.array([[e.terms.get(k, 0.0) for k in ws.term_names] for e in eps])
        out[agent] = {
            "nominal": float(np.mean(t @ ws.nominal)),
            "worst_case": float(np.mean(ws.worst_value(t))),
            "points": {n: float(np.mean(t @ w)) for n, w in ws.points().items()},
        }
    return out


def robust_table(robust: Mapping[str, Mapping[str, Any]]) -> str:
    """The returns of :func:`robust_returns` as text, one column per agent."""
    agents = list(robust)
    names = sorted({n for r in robust.values() for n in r["points"]})
    rows = [("return, nominal reward", "nominal"), ("return, worst case of set", "worst_case")]
    labels = [r[0] for r in rows] + [f"return at {n}" for n in names]
    width = max(len(x) for x in labels)
    lines = [" " * width + "  " + "  ".join(a.rjust(9) for a in agents)]
    for label, key in rows:
        lines.append(
            label.ljust(width) + "  " + "  ".join(f"{robust[a][key]:9.1f}" for a in agents)
        )
    for n in names:
        cells = [
            f"{robust[a]['points'][n]:9.1f}" if n in robust[a]["points"] else " " * 9
            for a in agents
        ]
        lines.append(f"return at {n}".ljust(width) + "  " + "  ".join(cells))
    return "\n".join(lines)
