"""Training runs: a preset's envs and learner, a run directory, logging, stop and resume.

A run directory (``runs/<name>`` by default) holds::

    config.toml            the resolved preset (itself a valid preset file)
    metrics.csv            one row per log interval and per evaluation
    checkpoints/last.pt    the latest checkpoint (atomic writes)
    checkpoints/best.pt    the policy of the best evaluation so far (`race eval RUN --best`)
    learning_curve.png     training return / completion % and evaluation completion %
    run.json               status (finished | interrupted), steps, wall-clock, last evaluation
    tensorboard/           only when TensorBoard is installed

:func:`train_run` drives :func:`robust_marl.training.train` with a progress
bar, periodic evaluation and checkpoints. SIGINT or SIGTERM ends the current
rollout, saves a checkpoint and returns; ``resume=True`` continues from the
run's checkpoint to its budget.
"""

from __future__ import annotations

import csv
import json
import math
import shutil
import signal
import time
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from tqdm import tqdm

from racing.envs.factory import make_env
from racing.envs.multicar_env import MultiCarRaceEnv
from racing.envs.race_env import RaceEnv
from racing.evaluate import EvalResult, eval_scalars, eval_score, run_evaluation
from racing.learners import LEARNERS, LearnerEntry
from racing.object_features import ObjectFeatures
from racing.presets import PresetError, dump_toml, load_preset
from racing.quiet import quiet_native_output
from robust_marl.checkpoint import load_checkpoint
from robust_marl.ppo import make_vector_env
from robust_marl.training import Callback, CheckpointCallback, StepReport, TrainContext, train

# ---------------------------------------------------------------------- envs
CLI_ENV_KEYS = ("object_features",)  # [env] keys handled here, not by make_env


def env_spec(
    config: Mapping[str, Any],
    *,
    evaluation: bool = False,
    video: bool = False,
    bots: list[Any] | None = None,
) -> tuple[str, dict[str, Any]]:
    """(stage, make_env options) for a resolved config.

    A multi-agent learner always gets the PettingZoo env: stages 0-2 become a
    one-learner race (``num_cars=1``) with the stage's boxes or bots inside the
    env. ``evaluation`` applies the ``[eval]`` limits, ``video`` adds the
    on-car camera (observation "both") for the video inset, ``bots`` replaces
    the opponents.
    """
    stage = str(config["stage"])
    opts: dict[str, Any] = {k: v for k, v in config["env"].items() if k not in CLI_ENV_KEYS}
    opts["speed_range"] = tuple(opts["speed_range"])
    if evaluation:
        opts["max_steps"] = config["eval"]["max_steps"]
        opts["random_start"] = config["eval"]["random_start"]
    if video and opts["observation"] == "state":
        opts["observation"] = "both"
    if bots is not None:
        opts["bots"] = bots
    entry = LEARNERS[config["learner"]["name"]]
    if not entry.multi_agent or stage == "multicar":
        return stage, opts
    opts["num_cars"] = 1
    if stage == "fixed_opponent":
        opts.setdefault("bots", [{"speed": 1.0}])
    elif stage == "object_avoidance":
        opts.setdefault("obstacles", {"count": 3})
    if stage != "fixed_opponent":
        opts.setdefault("random_start", True)  # RaceEnv's default for these stages
    return "multicar", opts


class EpisodeStats(gym.Wrapper[Any, Any, Any, Any]):
    """Records each finished episode's DeepRacer metrics into a shared list."""

    def __init__(self, env: gym.Env[Any, Any], sink: list[dict[str, float]]) -> None:
        super().__init__(env)
        self.sink = sink
        self._ret = 0.0

    def reset(self, **kwargs: Any) -> Any:
        self._ret = 0.0
        return self.env.reset(**kwargs)

    def step(self, action: Any) -> Any:
        obs, reward, term, trunc, info = self.env.step(action)
        self._ret += float(reward)
        if term or trunc:
            self.sink.append(episode_record(info, self._ret))
        return obs, reward, term, trunc, info


class ParallelEpisodeStats:
    """The same for a PettingZoo ParallelEnv; everything else is the wrapped env's.

    An episode ends, for the MADDPG learner, when any agent is done; every
    agent's metrics are recorded then.
    """

    def __init__(self, env: MultiCarRaceEnv, sink: list[dict[str, float]]) -> None:
        self.env = env
        self.sink = sink
        self._ret: dict[str, float] = {}

    def __getattr__(self, name: str) -> Any:
        return getattr(self.env, name)

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        self._ret = dict.fromkeys(self.env.possible_agents, 0.0)
        return self.env.reset(seed=seed, options=options)

    def step(self, actions: dict[str, Any]) -> Any:
        obs, rewards, terms, truncs, infos = self.env.step(actions)
        for a, r in rewards.items():
            self._ret[a] = self._ret.get(a, 0.0) + float(r)
        if any(terms.values()) or any(truncs.values()):
            for a in infos:
                self.sink.append(episode_record(infos[a], self._ret.get(a, 0.0)))
        return obs, rewards, terms, truncs, infos


def episode_record(info: Mapping[str, Any], ret: float) -> dict[str, float]:
    return {
        "return": ret,
        "completion_pct": float(info["completion_pct"]),
        "lap_complete": float(info["episode_status"] == "lap_complete"),
        "crashes": float(info["crash_count"]),
        "offtrack": float(info["offtrack_count"]),
    }


def make_train_env(config: Mapping[str, Any], sink: list[dict[str, float]]) -> Any:
    """The training env: a vector env of ``num_envs`` copies, or one ParallelEnv."""
    entry = LEARNERS[config["learner"]["name"]]
    stage, opts = env_spec(config)
    if entry.multi_agent:
        with quiet_native_output():
            env = make_env(stage, **opts)
        assert isinstance(env, MultiCarRaceEnv)
        return ParallelEpisodeStats(env, sink)

    def one() -> gym.Env[Any, Any]:
        env = make_env(stage, **opts)
        assert isinstance(env, RaceEnv)
        return EpisodeStats(with_object_features(config, env), sink)

    with quiet_native_output():
        return make_vector_env([one] * int(config["learner"]["num_envs"]))


def make_eval_env(
    config: Mapping[str, Any],
    video: bool = False,
    bots: list[Any] | None = None,
    training: bool = False,
) -> Any:
    """The evaluation env of ``config``; ``training``: the one of the periodic
    evaluations during training (``train.eval_random_start``)."""
    stage, opts = env_spec(config, evaluation=True, video=video, bots=bots)
    if training:
        opts["random_start"] = bool(config["train"].get("eval_random_start", False))
    with quiet_native_output():
        env = make_env(stage, **opts)
    return env if isinstance(env, MultiCarRaceEnv) else with_object_features(config, env)


def with_object_features(config: Mapping[str, Any], env: RaceEnv) -> Any:
    """``env`` wrapped with :class:`ObjectFeatures` when the preset asks for them."""
    k = int(config["env"].get("object_features", 0))
    return ObjectFeatures(env, k) if k > 0 else env


def build_learner(entry: LearnerEntry, config: Mapping[str, Any], env: Any) -> Any:
    fields = {k: v for k, v in config["learner"].items() if k not in ("name", "num_envs")}
    try:
        cfg = entry.make_config(fields, int(config["seed"]))
    except (ValueError, TypeError) as exc:
        raise PresetError(f"learner: {str(exc).splitlines()[0]}") from exc
    return entry.build(env, cfg, int(config["learner"].get("num_envs", 1)))


def policy_space(space: spaces.Space[Any], kind: str) -> spaces.Space[Any]:
    """The part of an observation space a policy trained on ``kind`` observations reads."""
    if isinstance(space, spaces.Dict) and kind in space.spaces:
        return space.spaces[kind]
    return space


class PolicySpaces:
    """A ParallelEnv's agents and spaces as the policy sees them (a "both" video env
    shows the policy only its ``kind`` part)."""

    def __init__(self, env: MultiCarRaceEnv, kind: str) -> None:
        self.env = env
        self.kind = kind
        self.possible_agents = list(env.possible_agents)
        self.state_space = env.state_space

    def observation_space(self, agent: str) -> spaces.Space[Any]:
        return policy_space(self.env.observation_space(agent), self.kind)

    def action_space(self, agent: str) -> spaces.Space[Any]:
        return self.env.action_space(agent)


def restore_learner(config: Mapping[str, Any], checkpoint: Path, env: Any) -> Any:
    """A learner from a checkpoint, for acting on ``env`` (a single eval env)."""
    entry = LEARNERS[config["learner"]["name"]]
    kind = str(config["env"]["observation"])
    if entry.multi_agent:
        return entry.restore(checkpoint, PolicySpaces(env, kind))
    return entry.restore(checkpoint, (policy_space(env.observation_space, kind), env.action_space))


# ---------------------------------------------------------------------- run directory
@dataclass(frozen=True)
class RunPaths:
    """The files of one run directory."""

    root: Path

    @property
    def config(self) -> Path:
        return self.root / "config.toml"

    @property
    def metrics(self) -> Path:
        return self.root / "metrics.csv"

    @property
    def checkpoint(self) -> Path:
        return self.root / "checkpoints" / "last.pt"

    @property
    def best_checkpoint(self) -> Path:
        return self.root / "checkpoints" / "best.pt"

    @property
    def curve(self) -> Path:
        return self.root / "learning_curve.png"

    @property
    def status(self) -> Path:
        return self.root / "run.json"

    @property
    def eval_dir(self) -> Path:
        return self.root / "eval"

    def exists(self) -> bool:
        return self.config.exists() or self.checkpoint.exists()


def find_run(path: str | Path, best: bool = False) -> tuple[Path, Path]:
    """(config.toml, checkpoint) for a run directory (its last checkpoint, or with
    ``best`` the best evaluated one) or a checkpoint file."""
    p = Path(path)
    if p.is_dir():
        run = RunPaths(p)
        if not run.config.is_file():
            raise PresetError(f"{p}: not a run directory (no config.toml)")
        ckpt = run.best_checkpoint if best else run.checkpoint
        if not ckpt.is_file():
            what = "no evaluated checkpoint" if best else "no checkpoint yet"
            raise PresetError(f"{p}: the run has {what} ({ckpt})")
        return run.config, ckpt
    if p.is_file():
        for d in (p.parent, p.parent.parent):
            if (d / "config.toml").is_file():
                return d / "config.toml", p
        raise PresetError(f"{p}: no config.toml beside the checkpoint or one folder up")
    raise PresetError(f"{p}: no such run directory or checkpoint file")


class CsvLog:
    """metrics.csv: rows of scalars; a new column rewrites the file with a wider header."""

    def __init__(self, path: Path, keep_until: int | None = None) -> None:
        self.path = path
        self.rows: list[dict[str, float]] = []
        self.columns: list[str] = []
        if keep_until is not None and path.is_file():
            with path.open(newline="") as fh:
                for row in csv.DictReader(fh):
                    vals = {k: float(v) for k, v in row.items() if v not in ("", None)}
                    if vals.get("global_step", 0.0) <= keep_until:
                        self.rows.append(vals)
            self._rewrite()
        elif path.exists():
            path.unlink()

    def _rewrite(self) -> None:
        rest = sorted({k for r in self.rows for k in r} - {"global_step", "time"})
        self.columns = ["global_step", "time", *rest]
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_suffix(".csv.tmp")
        with tmp.open("w", newline="") as fh:
            w = csv.DictWriter(fh, self.columns)
            w.writeheader()
            w.writerows(self.rows)
        tmp.replace(self.path)

    def write(self, row: dict[str, float]) -> None:
        self.rows.append(row)
        if set(row) - set(self.columns):
            self._rewrite()
            return
        with self.path.open("a", newline="") as fh:
            csv.DictWriter(fh, self.columns).writerow(row)


def tensorboard_writer(root: Path) -> Any:
    """A TensorBoard SummaryWriter, or None when TensorBoard is not installed."""
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:
        return None
    return SummaryWriter(str(root / "tensorboard"))


# ---------------------------------------------------------------------- callbacks
class RunLogger(Callback):
    """Progress bar (steps, episodes, mean return, completion %, steps/s, ETA) and
    metrics rows every ``every`` steps."""

    def __init__(
        self,
        every: int,
        log: CsvLog,
        episodes: list[dict[str, float]],
        tb: Any = None,
        progress: bool = True,
    ) -> None:
        self.every = every
        self.log = log
        self.episodes = episodes
        self.tb = tb
        self.progress = progress
        self.bar: tqdm[Any] | None = None
        self.count = 0
        self.recent: deque[dict[str, float]] = deque(maxlen=20)
        self._sums: dict[str, float] = {}
        self._n: dict[str, int] = {}
        self._window: list[dict[str, float]] = []
        self._t0 = time.perf_counter()
        self._step0 = 0

    def on_start(self, ctx: TrainContext) -> None:
        self._t0 = time.perf_counter()
        self._step0 = ctx.step
        self.bar = tqdm(
            total=ctx.total_steps,
            initial=ctx.step,
            unit="step",
            disable=not self.progress,
            mininterval=0.5,
            dynamic_ncols=True,
        )

    def on_report(self, ctx: TrainContext, report: StepReport) -> None:
        for k, v in report.metrics.items():
            if math.isfinite(v):
                self._sums[k] = self._sums.get(k, 0.0) + v
                self._n[k] = self._n.get(k, 0) + 1
        new, self.episodes[:] = list(self.episodes), []
        self.count += len(new)
        self.recent.extend(new)
        self._window.extend(new)
        if self.bar is not None:
            self.bar.update(report.steps)
            if self.recent:
                self.bar.set_postfix(
                    ep=self.count,
                    ret=f"{np.mean([e['return'] for e in self.recent]):.1f}",
                    done=f"{np.mean([e['completion_pct'] for e in self.recent]):.0f}%",
                    refresh=False,
                )
        if ctx.step // self.every > (ctx.step - report.steps) // self.every:
            self.flush(ctx)

    def flush(self, ctx: TrainContext) -> None:
        row: dict[str, float] = {"global_step": float(ctx.step), "time": ctx.elapsed}
        row.update({k: self._sums[k] / self._n[k] for k in sorted(self._sums)})
        if self._window:
            for key in ("return", "completion_pct", "lap_complete", "crashes", "offtrack"):
                row[f"train/{key}"] = float(np.mean([e[key] for e in self._window]))
            row["train/episodes"] = float(self.count)
        row["train/steps_per_s"] = (ctx.step - self._step0) / max(
            time.perf_counter() - self._t0, 1e-9
        )
        self._sums, self._n, self._window = {}, {}, []
        self.log.write(row)
        if self.tb is not None:
            for k, v in row.items():
                if k not in ("global_step", "time"):
                    self.tb.add_scalar(k, v, int(ctx.step))

    def on_end(self, ctx: TrainContext) -> None:
        if self._n or self._window:
            self.flush(ctx)
        if self.bar is not None:
            self.bar.close()


class PeriodicEval(Callback):
    """Evaluates every ``every`` steps and at the end (not after a stop signal)."""

    def __init__(
        self,
        evaluate: Callable[[Any], EvalResult],
        every: int,
        log: CsvLog,
        stopper: GracefulStop,
        tb: Any = None,
        best_path: Path | None = None,
    ) -> None:
        self.evaluate = evaluate
        self.best_path = best_path
        self.best: dict[str, float] = {}
        self.best_step = -1
        self._best_score: tuple[float, ...] | None = None
        self.every = every
        self.log = log
        self.stopper = stopper
        self.tb = tb
        self.last: dict[str, float] = {}
        self.last_step = -1

    def run(self, ctx: TrainContext) -> None:
        result = self.evaluate(ctx.learner)
        scalars = eval_scalars(result)
        self.last = scalars
        self.last_step = ctx.step
        score = eval_score(result)
        if self._best_score is None or score > self._best_score:
            # Off-policy learners can fall apart after learning to lap; keep the best.
            self._best_score, self.best, self.best_step = score, scalars, ctx.step
            if self.best_path is not None:
                ctx.learner.save(self.best_path, include_buffer=False)
        row = {"global_step": float(ctx.step), "time": ctx.elapsed}
        row.update({f"eval/{k}": v for k, v in scalars.items()})
        self.log.write(row)
        if self.tb is not None:
            for k, v in scalars.items():
                self.tb.add_scalar(f"eval/{k}", v, int(ctx.step))
        tqdm.write(
            f"eval @ {ctx.step:,} steps: completion {scalars['completion_pct']:.1f}%, "
            f"laps {scalars['laps_completed_pct']:.0f}%, crashes {scalars['crashes']:.0f}, "
            f"off-track {scalars['offtrack']:.0f}"
        )

    def on_report(self, ctx: TrainContext, report: StepReport) -> None:
        if self.every > 0 and ctx.step // self.every > (ctx.step - report.steps) // self.every:
            self.run(ctx)

    def on_end(self, ctx: TrainContext) -> None:
        if self.stopper.signum is None and self.last_step != ctx.step:
            self.run(ctx)


class GracefulStop(Callback):
    """SIGINT / SIGTERM ask the loop to stop after the current step (then the
    checkpoint callback saves); a second signal interrupts at once."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self._old: dict[int, Any] = {}

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.signum is not None:
            raise KeyboardInterrupt
        self.signum = signum
        tqdm.write(
            f"{signal.Signals(signum).name}: stopping after this step and saving a checkpoint "
            "(again to abort)"
        )

    def __enter__(self) -> GracefulStop:
        for s in (signal.SIGINT, signal.SIGTERM):
            self._old[s] = signal.signal(s, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for s, old in self._old.items():
            signal.signal(s, old)

    def on_report(self, ctx: TrainContext, report: StepReport) -> None:
        if self.signum is not None:
            ctx.stop = True


# ---------------------------------------------------------------------- plots
def plot_curve(rows: list[dict[str, float]], path: Path, title: str) -> Path | None:
    """A learning-curve PNG (training return, completion %, evaluation completion %)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def series(key: str) -> tuple[list[float], list[float]]:
        pts = [(r["global_step"], r[key]) for r in rows if key in r and math.isfinite(r[key])]
        return [p[0] for p in pts], [p[1] for p in pts]

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    x, y = series("train/return")
    ax1.plot(x, y, color="tab:blue", label="training episodes")
    ax1.set_xlabel("env steps")
    ax1.set_ylabel("mean episode return")
    ax1.set_title("return")
    ax1.grid(alpha=0.3)
    x, y = series("train/completion_pct")
    ax2.plot(x, y, color="tab:blue", label="training episodes")
    x, y = series("eval/completion_pct")
    ax2.plot(x, y, "o-", color="tab:red", label="evaluation")
    ax2.set_xlabel("env steps")
    ax2.set_ylabel("completion %")
    ax2.set_ylim(0, 105)
    ax2.set_title("lap completion")
    ax2.grid(alpha=0.3)
    ax2.legend(loc="lower right")
    fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


# ---------------------------------------------------------------------- training
@dataclass
class TrainSummary:
    run_dir: Path
    status: str
    global_step: int
    seconds: float
    last_eval: dict[str, float]
    signum: int | None


def prepare_run_dir(run: RunPaths, resume: bool, overwrite: bool) -> None:
    if resume:
        if not run.config.is_file():
            raise PresetError(f"--resume: {run.root} is not a run directory (no config.toml)")
        if not run.checkpoint.is_file():
            raise PresetError(f"--resume: {run.root} has no checkpoint to resume from")
        return
    if run.exists():
        if not overwrite:
            raise PresetError(
                f"{run.root} already holds a run; continue it with --resume, "
                "or pick another --out, or start over with --overwrite"
            )
        for p in (run.config, run.metrics, run.curve, run.status):
            p.unlink(missing_ok=True)
        for d in (run.root / "checkpoints", run.eval_dir, run.root / "tensorboard"):
            shutil.rmtree(d, ignore_errors=True)
    run.root.mkdir(parents=True, exist_ok=True)


def resumed_config(run: RunPaths, overrides: list[str]) -> dict[str, Any]:
    """The run's saved config; on resume only ``train.*`` may be overridden."""
    saved = load_preset(run.config)
    config = load_preset(run.config, overrides)
    for key in config:
        if key != "train" and config[key] != saved[key]:
            raise PresetError(
                f"--resume: only train.* settings may change (got a change of {key!r})"
            )
    return config


def train_run(
    config: dict[str, Any],
    run_dir: Path,
    *,
    resume: bool = False,
    init_from: str | Path | None = None,
    overwrite: bool = False,
    progress: bool = True,
    say: Callable[[str], None] = print,
) -> TrainSummary:
    """Train the learner of ``config`` into ``run_dir`` (see the module docstring)."""
    run = RunPaths(run_dir)
    prepare_run_dir(run, resume, overwrite)
    entry = LEARNERS[config["learner"]["name"]]
    warm: Path | None = None
    if init_from is not None:
        warm = find_run(init_from)[1] if Path(init_from).is_dir() else Path(init_from)
        load_checkpoint(warm)  # a missing or corrupt file fails here, before any work
    run.config.write_text(dump_toml(config))
    episodes: list[dict[str, float]] = []
    env = make_train_env(config, episodes)
    eval_env = make_eval_env(config, training=True)
    try:
        learner = build_learner(entry, config, env)
        start = 0
        if resume:
            learner.load(run.checkpoint)
            start = int(learner.global_step)
            say(f"resuming {run.root} from step {start:,}")
        elif warm is not None:
            loaded = entry.warm_start(learner, warm)
            say(f"warm start from {warm}: {', '.join(loaded)}")
        log = CsvLog(run.metrics, keep_until=start if resume else None)
        tb = tensorboard_writer(run.root)
        obs_kind = str(config["env"]["observation"])
        n_eval = int(config["train"]["eval_episodes"])
        seed = int(config["eval"]["seed"])

        def evaluate(lrn: Any) -> EvalResult:
            return run_evaluation(lrn, eval_env, n_eval, seed, obs_kind)

        stopper = GracefulStop()
        callbacks: list[Callback] = [
            stopper,
            RunLogger(int(config["train"]["log_every"]), log, episodes, tb, progress),
            PeriodicEval(
                evaluate, int(config["train"]["eval_every"]), log, stopper, tb, run.best_checkpoint
            ),
            CheckpointCallback(run.checkpoint, int(config["train"]["checkpoint_every"])),
        ]
        ev = callbacks[2]
        assert isinstance(ev, PeriodicEval)
        t0 = time.perf_counter()
        with stopper:
            result = train(learner, env, int(config["train"]["total_steps"]), callbacks)
        seconds = time.perf_counter() - t0
        total = int(config["train"]["total_steps"])
        stopped = stopper.signum is not None and result.global_step < total
        status = "interrupted" if stopped else "finished"
        plot_curve(log.rows, run.curve, f"{config['name']} ({entry.name}, seed {config['seed']})")
        previous = json.loads(run.status.read_text()) if resume and run.status.is_file() else {}
        record = {
            "status": status,
            "global_step": result.global_step,
            "total_steps": int(config["train"]["total_steps"]),
            "seconds": round(float(previous.get("seconds", 0.0)) + seconds, 2),
            "seconds_this_session": round(seconds, 2),
            "last_eval": ev.last,
            "last_eval_step": ev.last_step,
            "best_eval": ev.best,
            "best_eval_step": ev.best_step,
            "best_checkpoint": str(run.best_checkpoint) if ev.best_step >= 0 else None,
            "checkpoint": str(run.checkpoint),
            "signal": signal.Signals(stopper.signum).name if stopped and stopper.signum else None,
        }
        run.status.write_text(json.dumps(record, indent=2) + "\n")
        if tb is not None:
            tb.close()
        signum = stopper.signum if stopped else None
        return TrainSummary(run.root, status, result.global_step, seconds, ev.last, signum)
    finally:
        env.close()
        eval_env.close()
