"""Evaluation of a trained policy on a preset's env: DeepRacer metrics, a table, a video.

:func:`run_evaluation` plays ``episodes`` deterministic episodes (episode ``k``
reset with ``seed + k``) and returns per-agent summaries of DeepRacer's
evaluation metrics: completion %, laps completed, lap time, off-track count,
crash count and resets (an episode that a DeepRacer evaluation would have reset:
it ended off the track, in a crash, reversed or immobilised), plus, for races,
the finishing position, overtakes and the win rate (finished first). With
``video`` the first episode is also written as an MP4 by
:class:`racing.render.video.RaceVideo` (top-down map of all cars, chase camera of the
learner, its own camera as an inset, HUD); it is written to a temporary file and
renamed when complete, so a stop mid-episode leaves an existing file intact. With
``trace`` every step of every car is appended to DeepRacer's sim-trace CSV
(:class:`racing.rewards.sim_trace.SimTraceWriter`).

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
from racing.experiment.runs.safe_output import discard, partial_path, publish
from racing.render.video import RaceVideo
from racing.rewards.sim_trace import SimTraceWriter
from robust_marl.common.episodes import EpisodeRecord, play_episodes

RESET_STATUSES = ("offtrack", "crashed", "reversed", "immobilised")


@dataclass
class EpisodeOutcome:
    """One agent's result in one evaluation episode."""

    completion_pct: float
    race_finished: bool  # DeepRacer's status "lap_complete": every lap driven
    race_time: float | None  # seconds to the finish (DeepRacer's "lap_time")
    offtrack: int
    crashes: int
    status: str
    position: int
    overtakes: int
    num_cars: int
    ret: float
    steps: int
    terms: dict[str, float] = field(default_factory=dict)  # reward terms summed over the episode
    reset_count: int = 0  # times put back on the track (off-track penalty mode)
    lap_times: list[float] = field(default_factory=list)  # each lap completed, seconds

    @property
    def reset(self) -> bool:
        """The episode ended where a DeepRacer evaluation would have reset the car."""
        return self.status in RESET_STATUSES

    @property
    def resets(self) -> int:
        """DeepRacer's reset count: the resets made plus the one the end would have been."""
        return self.reset_count + int(self.reset)

    @property
    def win(self) -> bool:
        return self.race_finished and self.position == 1


@dataclass
class EvalResult:
    """Per-agent episode outcomes and their summary."""

    episodes: dict[str, list[EpisodeOutcome]]
    video: str | None = None
    video_frames: int = 0
    race: bool = False
    extra: dict[str, Any] = field(default_factory=dict)
    records: list[EpisodeRecord] = field(default_factory=list)  # the loop's own records

    def summary(self) -> dict[str, dict[str, Any]]:
        out: dict[str, dict[str, Any]] = {}
        for agent, eps in self.episodes.items():
            laps = [e.race_time for e in eps if e.race_time is not None]
            row: dict[str, Any] = {
                "episodes": float(len(eps)),
                "completion_pct": float(np.mean([e.completion_pct for e in eps])),
                "laps_completed_pct": 100.0 * float(np.mean([e.race_finished for e in eps])),
                "lap_time_s": float(np.mean(laps)) if laps else None,
                "best_lap_time_s": float(min(laps)) if laps else None,
                "offtrack": float(sum(e.offtrack for e in eps)),
                "crashes": float(sum(e.crashes for e in eps)),
                "resets": float(sum(e.resets for e in eps)),
                "return": float(np.mean([e.ret for e in eps])),
                "status": _status_counts(eps),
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
                a: [{**vars(e), "reset": e.reset, "resets": e.resets, "win": e.win} for e in eps]
                for a, eps in self.episodes.items()
            },
            "video": self.video,
            "video_frames": self.video_frames,
            **self.extra,
        }

    def write_json(self, path: str | Path) -> Path:
        """Write the JSON; a filesystem error is one line naming the file."""
        p = Path(path)
        try:
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_text(json.dumps(self.to_json(), indent=2) + "\n")
        except OSError as exc:
            raise RacingError(f"{p}: cannot write ({exc.strerror or exc})") from exc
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
            "status": "end status",
            "position": "finishing position",
            "overtakes": "overtakes",
            "win_rate_pct": "win rate %",
        }
        keys = [k for k in labels if k in summary[agents[0]]]

        def fmt(v: Any, k: str) -> str:
            if v is None:
                return "-"
            if k == "status":
                return v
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


def _status_counts(eps: Sequence[EpisodeOutcome]) -> str:
    """How the episodes ended, e.g. ``3 lap_complete`` or ``2 lap_complete, 1 crashed``."""
    counts: dict[str, int] = {}
    for e in eps:
        counts[e.status] = counts.get(e.status, 0) + 1
    return ", ".join(f"{n} {status}" for status, n in sorted(counts.items(), key=lambda kv: -kv[1]))


def _outcome(
    info: Mapping[str, Any], ret: float, num_cars: int, terms: dict[str, float]
) -> EpisodeOutcome:
    lap_time = info.get("lap_time")
    return EpisodeOutcome(
        completion_pct=float(info["completion_pct"]),
        race_finished=info.get("episode_status") == "lap_complete",
        race_time=None if lap_time is None else float(lap_time),
        offtrack=int(info["offtrack_count"]),
        crashes=int(info["crash_count"]),
        status=str(info["episode_status"]),
        position=int(info.get("position", 1)),
        overtakes=int(info.get("overtakes", 0)),
        num_cars=num_cars,
        ret=ret,
        steps=int(info.get("steps", 0)),
        terms=dict(terms),
        reset_count=int(info.get("reset_count", 0)),
        lap_times=[float(t) for t in info.get("lap_times", [])],
    )


def _policy_obs(obs: Any, observation: str) -> Any:
    """The part of a (possibly "camera_state" / "camera_lidar") observation the policy was trained on."""
    if isinstance(obs, Mapping) and observation in ("camera", "state", "lidar") and observation in obs:
        return obs[observation]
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
    term_names: Sequence[str] = (),
    record_inputs: bool = False,
    trace: str | Path | None = None,
) -> EvalResult:
    """Play ``episodes`` episodes with ``policy`` (deterministic) on ``env``.

    The loop is the project's one, :func:`robust_marl.common.episodes.play_episodes`
    (a race runs until every car is done); the records are kept in
    ``EvalResult.records`` for the robust scores. ``term_names``: the reward terms
    recorded per step as vectors (a term an info lacks is an error);
    ``record_inputs``: also the centralised input a nature network reads;
    ``trace``: the sim-trace CSV to append every car's every step to.
    """
    if episodes < 1:
        raise RacingError(f"episodes must be >= 1, got {episodes}")
    parallel = isinstance(env, MultiCarRaceEnv)
    race_env: Any = env

    def current_core() -> Any:
        """The env's race now: a track-pool env builds a race per track at its reset."""
        return race_env.core if parallel else race_env.unwrapped.core  # the env may be wrapped

    core = current_core()
    assert core is not None
    num_cars = core.config.num_cars
    ego = "car_0"
    state: dict[str, Any] = {"writer": None, "recording": False}

    partial = None if video is None else partial_path(video)

    def on_reset(k: int, obs: Any) -> None:
        if partial is None or k != 0:
            return
        state["core"] = current_core()
        state["writer"] = RaceVideo(partial, state["core"].view, ego=0)
        state["recording"] = True
        frame = _camera_of(obs[ego] if parallel else obs, state["core"], 0)
        state["writer"].add_frame(frame, extra=label)

    def on_step(k: int, obs: Any, live: list[str]) -> None:
        writer = state["writer"]
        if writer is None or k != 0 or not state["recording"]:
            return
        if not parallel:
            writer.add_frame(_camera_of(obs, state["core"], 0), extra=label)
        elif ego in live:
            writer.add_frame(_camera_of(obs[ego], state["core"], 0), extra=label)
        else:  # the learner's race is over and its car parked: stop filming
            state["recording"] = False

    # The trace too is written aside and renamed when the evaluation is complete: it
    # replaces an older trace of the same name rather than appending to it.
    trace_partial = None if trace is None else partial_path(trace)
    played: Any = env
    if trace_partial is not None:
        discard(trace_partial)
        played = _TracedEnv(env, SimTraceWriter(trace_partial), parallel)
    try:
        records = play_episodes(
            policy, played, episodes, seed, term_names=term_names, record_inputs=record_inputs,
            until="all", obs_fn=lambda o: _policy_obs(o, policy_obs), on_reset=on_reset,
            on_step=on_step, gym_agent=ego,
        )  # fmt: skip
        frames = 0
        if state["writer"] is not None:
            state["writer"].close()
            frames = state["writer"].frames
            assert partial is not None and video is not None
            publish(partial, video)
        if trace_partial is not None and trace is not None:
            publish(trace_partial, trace)
    finally:
        if trace_partial is not None:
            discard(trace_partial)
        if partial is not None:
            if state["writer"] is not None:
                state["writer"].close()  # idempotent: releases the file on a failure too
            discard(partial)
    agents = list(race_env.possible_agents) if parallel else [ego]
    outcomes = {
        a: [_outcome(r.last_info[a], r.ret(a), num_cars, r.term_sums[a]) for r in records]
        for a in agents
    }
    return EvalResult(
        outcomes,
        video=None if video is None else str(video),
        video_frames=frames,
        race=num_cars > 1,
        records=records,
    )


class _TracedEnv:
    """``env`` with every step's rows appended to a sim trace (one per car that acted).

    Everything else is the env's own (attribute access is passed through), so the
    evaluation loop sees the same env; the episode index is the number of resets
    so far, as DeepRacer numbers its evaluation episodes from 0."""

    def __init__(self, env: Any, writer: SimTraceWriter, parallel: bool) -> None:
        self._env = env
        self._writer = writer
        self._parallel = parallel
        self._episode = -1

    def __getattr__(self, name: str) -> Any:
        return getattr(self._env, name)

    def reset(self, *args: Any, **kwargs: Any) -> Any:
        self._episode += 1
        return self._env.reset(*args, **kwargs)

    def step(self, action: Any) -> Any:
        out = self._env.step(action)
        if self._parallel:
            _, rewards, terms, truncs, infos = out
            for agent, reward in rewards.items():
                done = bool(terms[agent]) or bool(truncs[agent])
                self._writer.write_step(
                    self._episode, infos[agent], action[agent], float(reward), done
                )
        else:
            _, reward, term, trunc, info = out
            self._writer.write_step(
                self._episode, info, action, float(reward), bool(term) or bool(trunc)
            )
        return out


def eval_scalars(result: EvalResult, agents: Sequence[str] | None = None) -> dict[str, float]:
    """Flat numbers for the training log: the mean over agents of each summary value."""
    summary = result.summary()
    names = list(agents or summary)
    out: dict[str, float] = {}
    for key in summary[names[0]]:
        values = [summary[a][key] for a in names if summary[a][key] is not None]
        if values and key not in ("episodes", "status"):
            out[key] = float(np.mean([v for v in values if v is not None]))
    return out


def eval_score(result: EvalResult) -> tuple[float, float, float, float]:
    """How good an evaluation is, for keeping the best checkpoint (higher is better).

    One learner racing bots (stage 2): its win rate first, then completion %, lap
    rate and the fastest mean lap; by completion first, a checkpoint that trails the
    bots round the lap without a crash would beat one that overtakes and wins
    (the --best checkpoints of docs/results/stage2_ppo.md are ranked this way). Otherwise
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
