"""The held-out opponent population race: the arena experiment's cars against
opponents trained on rewards the learners never saw.

The robust learner exists for a multi-car race whose other cars are other
people's models, trained on reward functions nobody tells us. The arena
experiment (:mod:`experiments.robust_experiment`) scores its policies in arenas
whose rewards lie in the learner's uncertainty set (the hull of
``stage3_multicar_robust``'s vertices); this one races them against opponents
whose rewards lie outside it.

**The population** (:data:`OPPONENTS`), each a weighting of the race's reward
terms (``racing/rewards/terms.py``), none of them in the hull nor a positive
multiple of a point of it (a rescaled reward trains the same policy, so a
multiple of a hull point would not be held out; :func:`held_out`, checked before
anything runs):

* ``aggressive``: a blocker. ``proximity`` (1 - distance to the nearest object
  / 1 m, clipped to [0, 1]) is positive, so staying on the other car's bumper
  pays every step; ``overtake`` (cars passed minus cars that passed us) is 10,
  five times the nominal reward's; ``crash`` (a contact with a box or a car) is
  only -3, the price of racing close. Progress, lap and off-track as nominal.
* ``cautious``: heavy ``crash`` (-50) and ``offtrack`` (-30) penalties, no speed
  reward, half the nominal progress, a strong centre-line term, ``heading``
  (cosine to the track direction) rewarded and ``proximity`` penalised, so it
  keeps away from the other car.
* ``fast_careless``: ``speed`` (commanded speed / max speed) rewarded every
  step, twice the progress, a double lap bonus, and crash and off-track
  penalties of only -2.

The hull's vertices weigh none of ``speed``, ``heading`` and ``proximity``, so
every opponent is outside the hull's span, not only outside the hull.

**Opponents are trained** (:func:`opponent_job`) as two-car MADDPG pairs on
their own reward with the arena experiment's training code
(:func:`experiments.robust_experiment.train_job`, its ``maddpg`` method on a
preset snapshot whose env reward is the opponent's) and the arena run's budget
(steps, networks, batch, episode length, checkpoint selection; each can be
overridden), at seeds from :data:`OPPONENT_SEED_BASE` on, never a learner's seed.
With checkpoint selection an opponent keeps the checkpoint best on its own reward.

**The race** (:func:`race_job`): for each learner seed, method and opponent,
car 0 is the method's car 0 from the arena run (the checkpoint that experiment
scores, :func:`~experiments.robust_experiment.checkpoint_name`), car 1 the
opponent pair's car 1. Episodes start at seeded random poses from a seed range of
their own (:func:`race_seeds`, the range after the arena's test, nature and
validation ranges, so no start is one a learner was chosen or scored on) and run
until both cars are done (``until="all"``: a car that finishes, crashes or
leaves the track is parked, the other races on to its own end or the step limit).

**A win** (:func:`race_outcome`), from each car's last info: if both cars
finished the race (a lap from their own start, ``lap_time`` set), the smaller
race time wins; if one finished, it wins; if neither, the one that drove more
of its race (``completion_pct``) wins. Equal times or completions are a tie,
counted as half a win. Completion rather than the race position: random starts
put one car up to half a lap ahead of the other, and the race position counts
that head start; completion is each car's progress from its own start.

Per episode: the win, car 0's crashes and off-track events, its completion %,
its return under the nominal reward (the arena preset's, the reward it was
trained to) and under the opponent's reward (both from the recorded reward
terms), the opponent's completion and the episode length. Per job the mean and
the standard deviation over its episodes; tables per opponent and over all
opponents (per seed the mean over opponents): the mean over learner seeds ± 95%
t-interval and a paired t-test over seeds of robust minus each other method.

    python -m experiments.population_race --arena runs/robust_experiment --seeds 5 --jobs 2
        [--methods maddpg robust] [--opponents aggressive cautious fast_careless]
        [--opponent-seeds 1] [--episodes 20] [--steps N] [--out runs/population_race]

Every opponent and race is a resumable job (``result.json`` under
``opponents/`` and ``race/``): run again with the same ``--out`` to go on;
``--summarise-only`` rebuilds ``results.json`` and ``table.md`` from the finished
race jobs.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np
import torch
from scipy.optimize import linprog

from experiments import robust_experiment as rx
from experiments.reporting import SPREAD, finished_results
from racing import make_env
from racing.rewards.terms import TERM_NAMES, make_reward_config
from robust_marl.algos.maddpg import MADDPG
from robust_marl.common.episodes import EpisodeRecord, play_episodes
from robust_marl.errors import ConfigError
from robust_marl.robust.experiments import (
    MixedTeam,
    job_dir,
    run_jobs,
    summarise,
    summary_table,
    write_json,
)
from robust_marl.robust.learner import RobustMADDPG
from robust_marl.robust.weight_sets import HullWeightSet

#: The held-out reward functions (module docstring says why each weight).
OPPONENTS: dict[str, dict[str, float]] = {
    "aggressive": {
        "progress": 1.0, "overtake": 10.0, "proximity": 1.0, "crash": -3.0,
        "offtrack": -10.0, "lap": 10.0,
    },
    "cautious": {
        "progress": 0.5, "center": 0.5, "heading": 0.2, "proximity": -1.0,
        "crash": -50.0, "offtrack": -30.0, "lap": 10.0,
    },
    "fast_careless": {
        "progress": 2.0, "speed": 1.0, "overtake": 1.0, "crash": -2.0,
        "offtrack": -2.0, "lap": 20.0,
    },
}  # fmt: skip

#: Opponent ``j`` of a reward trains at seed ``OPPONENT_SEED_BASE + j``; learner seeds
#: are 0, 1, ... below it, so an opponent never shares a learner's seed.
OPPONENT_SEED_BASE = 100

#: The race's seeds start this far after the arena's ``eval_seed``: past every split of
#: the arena's episodes (:data:`experiments.robust_experiment.SEED_OFFSETS`).
RACE_SEED_OFFSET = max(rx.SEED_OFFSETS.values()) + rx.SEED_RANGE_WIDTH

CAR0, CAR1 = "car_0", "car_1"

#: Per-episode measures, as the tables name them.
LABELS = {
    "win": "win rate (ties count 1/2)",
    "crashes": "car 0 crashes / episode",
    "offtrack": "car 0 off-track / episode",
    "completion_pct": "car 0 completion %",
    "return_nominal": "car 0 return, nominal reward",
    "return_opponent": "car 0 return, opponent's reward",
    "opponent_completion_pct": "opponent completion %",
}


@dataclasses.dataclass
class PopulationSettings:
    """Everything a job needs (picklable)."""

    arena: rx.Settings  # the arena run as it ran; ``out`` is its directory
    opponent: rx.Settings  # the opponents' budget; ``out`` unused (each job has its own)
    opponents: dict[str, dict[str, float]]
    opponent_seeds: list[int]
    episodes: int
    out: str


# ------------------------------------------------------------------ held out
def in_span_of_hull(hull: HullWeightSet, w: Sequence[float] | np.ndarray) -> bool:
    """Whether some positive multiple of ``w`` lies in the hull: ``w`` is a non-negative
    combination of the vertices (an LP). A rescaled reward trains the same policy, so
    such a ``w`` is not held out even when it lies outside the hull itself."""
    x = np.asarray(w, np.float64).reshape(hull.dim)
    if not np.any(x):
        return True
    k = hull.vertices.shape[0]
    res = linprog(np.zeros(k), A_eq=hull.vertices.T, b_eq=x, bounds=[(0, None)] * k, method="highs")
    return bool(res.status == 0)


def held_out(
    hull: HullWeightSet, opponents: Mapping[str, Mapping[str, float]]
) -> dict[str, dict[str, bool]]:
    """Per opponent: whether its weights lie in the hull, and in the hull's positive span."""
    out = {}
    for name, weights in opponents.items():
        w = make_reward_config(dict(weights)).weight_vector()
        out[name] = {"in_hull": hull.contains(w), "in_span": in_span_of_hull(hull, w)}
    return out


def check_held_out(hull: Any, opponents: Mapping[str, Mapping[str, float]]) -> None:
    """Refuse an opponent whose reward the robust learner trained on (or a multiple of one)."""
    if not isinstance(hull, HullWeightSet):
        raise ConfigError(
            f"the arena run's uncertainty set is a {type(hull).__name__}; the held-out "
            "check needs a hull (learner.uncertainty.kind = 'hull')"
        )
    inside = [n for n, v in held_out(hull, opponents).items() if v["in_hull"] or v["in_span"]]
    if inside:
        raise ConfigError(
            f"opponent reward(s) {inside} lie in the learner's uncertainty set (or a multiple "
            "of a point of it): not held out"
        )


# ------------------------------------------------------------------ seeds
def race_seeds(arena: rx.Settings, episodes: int) -> range:
    """The race's reset seeds: a range of its own after the arena's (module docstring)."""
    if not 1 <= episodes <= rx.SEED_RANGE_WIDTH:
        raise ConfigError(f"--episodes must be in [1, {rx.SEED_RANGE_WIDTH}], got {episodes}")
    start = arena.eval_seed + RACE_SEED_OFFSET
    return range(start, start + episodes)


def opponent_seeds(count: int) -> list[int]:
    """The training seeds of each reward's opponent pairs."""
    if count < 1:
        raise ConfigError(f"--opponent-seeds must be >= 1, got {count}")
    return list(range(OPPONENT_SEED_BASE, OPPONENT_SEED_BASE + count))


# ------------------------------------------------------------------ opponents
def opponent_settings(ps: PopulationSettings, name: str, seed: int) -> rx.Settings:
    """The arena code's settings for one opponent: its reward as the preset's env reward
    (so ``maddpg`` trains on it and selects its checkpoint by it), its own directory."""
    preset = {**ps.opponent.preset, "env": {**ps.opponent.preset["env"]}}
    preset["env"]["reward"] = dict(ps.opponents[name])
    out = job_dir(Path(ps.out) / "opponents", name, seed)
    return dataclasses.replace(ps.opponent, preset=preset, out=str(out))


def opponent_checkpoint(ps: PopulationSettings, name: str, seed: int) -> Path:
    """Where the opponent's scored checkpoint lies (the arena code's ``maddpg`` job)."""
    s = opponent_settings(ps, name, seed)
    return job_dir(s.out, "maddpg", seed) / rx.checkpoint_name(s)


def opponent_job(name: str, seed: int, ps: PopulationSettings) -> dict[str, Any]:
    """Train one opponent pair on its own reward and score it (the arena job's scores:
    its ``nominal`` is its own reward); a plain function."""
    result = rx.train_job("maddpg", seed, opponent_settings(ps, name, seed))
    result["reward"] = dict(ps.opponents[name])
    return result


# ------------------------------------------------------------------ the race
def race_outcome(car0: Mapping[str, Any], car1: Mapping[str, Any]) -> float:
    """1 if car 0 wins, 0.5 a tie, 0 a loss, from the cars' last infos (module docstring)."""
    t0, t1 = car0.get("lap_time"), car1.get("lap_time")
    if t0 is not None and t1 is not None:
        a, b = -float(t0), -float(t1)
    elif t0 is not None or t1 is not None:
        return 1.0 if t0 is not None else 0.0
    else:
        a, b = float(car0["completion_pct"]), float(car1["completion_pct"])
    return 1.0 if a > b else 0.0 if a < b else 0.5


def episode_row(
    rec: EpisodeRecord, nominal: np.ndarray, opponent: np.ndarray, seed: int, opp_seed: int
) -> dict[str, Any]:
    """One race episode's measures (:data:`LABELS`), its reset seed and opponent seed."""
    me, them = rec.last_info[CAR0], rec.last_info[CAR1]
    sums = rec.terms[CAR0].sum(axis=0)
    return {
        "seed": seed,
        "opponent_seed": opp_seed,
        "win": race_outcome(me, them),
        "crashes": float(me["crash_count"]),
        "offtrack": float(me["offtrack_count"]),
        "completion_pct": float(me["completion_pct"]),
        "return_nominal": float(sums @ nominal),
        "return_opponent": float(sums @ opponent),
        "opponent_completion_pct": float(them["completion_pct"]),
        "env_return": rec.ret(CAR0),
        "finished": [me.get("lap_time") is not None, them.get("lap_time") is not None],
        "length": rec.length,
    }


def learner_checkpoint(arena: rx.Settings, method: str, seed: int) -> Path:
    return job_dir(arena.out, method, seed) / rx.checkpoint_name(arena)


def _load(method: str, path: Path, env: Any) -> MADDPG:
    return (RobustMADDPG if method == "robust" else MADDPG).from_checkpoint(path, env)


def race_job(pair: str, seed: int, ps: PopulationSettings) -> dict[str, Any]:
    """Race ``method~opponent`` at learner ``seed``: car 0 the method's, car 1 each of the
    opponent's pairs in turn, on the race seeds; a plain function."""
    torch.set_num_threads(1)
    method, name = pair.split("~")
    t0 = time.perf_counter()
    env: Any = make_env("multicar", **rx.eval_env_options(ps.arena))
    seeds = race_seeds(ps.arena, ps.episodes)
    nominal = np.asarray(make_reward_config(ps.arena.preset["env"]["reward"]).weight_vector())
    theirs = np.asarray(make_reward_config(dict(ps.opponents[name])).weight_vector())
    rows: list[dict[str, Any]] = []
    try:
        learner = _load(method, learner_checkpoint(ps.arena, method, seed), env)
        for opp_seed in ps.opponent_seeds:
            opponent = _load("maddpg", opponent_checkpoint(ps, name, opp_seed), env)
            team = MixedTeam({CAR0: learner, CAR1: opponent})
            recs = play_episodes(
                team, env, len(seeds), seeds.start, term_names=TERM_NAMES, until="all"
            )
            rows += [
                episode_row(r, nominal, theirs, seeds.start + k, opp_seed)
                for k, r in enumerate(recs)
            ]
    finally:
        env.close()
    means = {k: float(np.mean([r[k] for r in rows])) for k in LABELS}
    spread = {k: float(np.std([r[k] for r in rows], ddof=1)) if len(rows) > 1 else None
              for k in LABELS}  # fmt: skip
    return {
        "opponent": name,
        "learner": method,
        "means": means,
        "episode_std": spread,
        "race_seeds": [seeds.start, seeds.stop - 1],
        "opponent_seeds": list(ps.opponent_seeds),
        "episodes": rows,
        "race_seconds": time.perf_counter() - t0,
        "race_steps": int(sum(r["length"] for r in rows)),
    }


# ------------------------------------------------------------------ summaries
def value(result: Mapping[str, Any], measure: str) -> float:
    """A job's (or an over-opponents row's) mean of a measure, or with :data:`SPREAD`
    its standard deviation over the job's episodes."""
    if measure.startswith(SPREAD):
        v = result["episode_std"][measure.removeprefix(SPREAD)]
        if v is None:
            raise ValueError(f"{measure!r}: a spread needs >= 2 episodes")
        return float(v)
    return float(result["means"][measure])


def over_opponents(
    results: Sequence[Mapping[str, Any]], methods: Sequence[str], names: Sequence[str]
) -> list[dict[str, Any]]:
    """Per (method, seed) with every opponent raced: the mean over opponents of each
    measure and of each spread."""
    by: dict[tuple[str, int], dict[str, Mapping[str, Any]]] = {}
    for r in results:
        by.setdefault((r["learner"], int(r["seed"])), {})[r["opponent"]] = r
    rows = []
    for (method, seed), races in sorted(by.items()):
        if method not in methods or set(races) != set(names):
            continue
        keys = list(LABELS)
        stds = [races[n]["episode_std"] for n in names]
        rows.append(
            {
                "method": method,
                "seed": seed,
                "means": {k: float(np.mean([races[n]["means"][k] for n in names])) for k in keys},
                "episode_std": {
                    k: None if any(s[k] is None for s in stds) else float(np.mean([s[k] for s in stds]))
                    for k in keys
                },
            }
        )  # fmt: skip
    return rows


def summaries(
    results: Sequence[Mapping[str, Any]], methods: Sequence[str], names: Sequence[str]
) -> dict[str, Any]:
    """Per opponent and ``overall``: :func:`summarise`'s means over seeds, intervals and
    paired tests (robust minus each other method, when robust raced)."""
    measures = [*LABELS, *(SPREAD + k for k in LABELS)]
    reference = "robust" if "robust" in methods else methods[0]
    out = {}
    for name in names:
        rows = [{**r, "method": r["learner"]} for r in results if r["opponent"] == name]
        out[name] = summarise(rows, methods, measures, value, reference)
    out["overall"] = summarise(over_opponents(results, methods, names), methods, measures, value,
                               reference)  # fmt: skip
    return out


def tables(summary: Mapping[str, Any], head: str, reference: str) -> str:
    """The Markdown report: per opponent, then over all, the means and the spreads."""
    spread = {SPREAD + k: f"{v}: std over episodes" for k, v in LABELS.items()}
    parts = [head, ""]
    for name, s in summary.items():
        title = "All opponents (per seed the mean over opponents)" if name == "overall" else (
            f"Opponent `{name}`"
        )  # fmt: skip
        parts += [f"## {title}", "", summary_table(s, LABELS, {}, reference)]
        over = ", the mean over opponents" if name == "overall" else ""
        parts += [
            f"Spread within a job (std over its episodes{over}, then the mean over seeds):",
            "",
            summary_table({**s, "paired": {}}, spread, {}, reference),
        ]
    return "\n".join(parts)


def opponent_table(results: Sequence[Mapping[str, Any]]) -> str:
    """How each opponent pair drives on its own (the arena code's scores of its job: its
    ``nominal`` is its own reward), so a race against a pair that never left the grid
    reads as such."""
    lines = [
        "",
        "## The opponents on their own",
        "",
        "Each pair on the arena run's test episodes, mean over episodes and both cars.",
        "",
        "| opponent | seed | return, own reward | completion % | collisions / episode "
        "| training minutes |",
        "|---|---|---|---|---|---|",
    ]
    for r in results:
        own = float(np.mean([a["nominal"]["mean"] for a in r["agents"].values()]))
        info = {
            k: float(np.mean([a["info"][k] for a in r["agents"].values()]))
            for k in ("completion_pct", "crash_count")
        }
        lines.append(
            f"| {r['method']} | {r['seed']} | {own:.2f} | {info['completion_pct']:.1f} "
            f"| {info['crash_count']:.2f} | {r['train_seconds'] / 60:.1f} |"
        )
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------ command line
def read_arena(run_dir: Path) -> rx.Settings:
    """The arena run's settings as it ran, ``out`` its directory: its ``settings.json``,
    or the copy in its ``results.json`` (a run whose ``settings.json`` is gone)."""
    path, summary = run_dir / "settings.json", run_dir / "results.json"
    if path.is_file():
        data = json.loads(path.read_text())
    elif summary.is_file():
        data = json.loads(summary.read_text())["meta"]
    else:
        raise ConfigError(
            f"--arena {run_dir}: no settings.json or results.json (not a robust_experiment run)"
        )
    known = {f.name for f in dataclasses.fields(rx.Settings)} - {"preset"}
    fields = {k: v for k, v in data["settings"].items() if k in known}
    fields["out"] = str(run_dir)
    return rx.Settings(preset=data["preset"], **fields)


def check_learners(arena: rx.Settings, methods: Sequence[str], seeds: int) -> None:
    """Every learner checkpoint the race needs exists (before any opponent trains)."""
    missing = [
        str(learner_checkpoint(arena, m, s)) for s in range(seeds) for m in methods
        if not learner_checkpoint(arena, m, s).is_file()
    ]  # fmt: skip
    if missing:
        raise ConfigError(
            f"--arena {arena.out}: missing learner checkpoint(s) {missing[:3]}"
            f"{' ...' if len(missing) > 3 else ''}; run the arena experiment with these "
            "--seeds first"
        )


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--arena", required=True, help="a robust_experiment output directory")
    p.add_argument("--seeds", type=int, default=5, help="learner seeds 0..N-1 of the arena run")
    p.add_argument("--methods", nargs="+", default=["maddpg", "robust"])
    p.add_argument("--opponents", nargs="+", default=list(OPPONENTS), choices=list(OPPONENTS))
    p.add_argument("--opponent-seeds", type=int, default=1, help="opponent pairs per reward")
    p.add_argument("--episodes", type=int, default=20, help="race episodes per opponent pair")
    p.add_argument("--steps", type=int, help="opponent training steps (default: the arena's)")
    p.add_argument("--select-every", type=int, help="opponent validation (default: the arena's)")
    p.add_argument("--jobs", type=int, default=2, help="jobs in parallel")
    p.add_argument("--summarise-only", action="store_true")
    p.add_argument("--out", default="runs/population_race")
    return p.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> None:
    args = parse_args(argv)
    try:
        run(args)
    except ConfigError as exc:
        raise SystemExit(f"population_race: {exc}") from exc


def run(args: argparse.Namespace) -> None:
    if not 1 <= args.seeds <= OPPONENT_SEED_BASE:
        raise ConfigError(f"--seeds must be in [1, {OPPONENT_SEED_BASE}], got {args.seeds}")
    if args.episodes < 2:
        raise ConfigError(
            f"--episodes must be >= 2 (the tables report the spread over them), got {args.episodes}"
        )
    arena = read_arena(Path(args.arena))
    changes = {
        k: getattr(args, k) for k in ("steps", "select_every") if getattr(args, k) is not None
    }
    if changes.get("steps", 1) < 1 or changes.get("select_every", 0) < 0:
        raise ConfigError("--steps must be >= 1 and --select-every >= 0")
    names = list(dict.fromkeys(args.opponents))
    methods = list(dict.fromkeys(args.methods))
    out = Path(args.out)
    ps = PopulationSettings(
        arena=arena, opponent=dataclasses.replace(arena, **changes),
        opponents={n: OPPONENTS[n] for n in names}, opponent_seeds=opponent_seeds(args.opponent_seeds),
        episodes=args.episodes, out=str(out),
    )  # fmt: skip
    seeds = race_seeds(arena, args.episodes)
    hull = rx.hull(arena)
    check_held_out(hull, ps.opponents)
    check_learners(arena, methods, args.seeds)
    pairs = [f"{m}~{n}" for n in names for m in methods]
    race_jobs = [(pair, s) for s in range(args.seeds) for pair in pairs]
    t0 = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    opp_jobs = [(n, s) for n in names for s in ps.opponent_seeds]
    if args.summarise_only:
        opp_results = finished_results(out / "opponents", opp_jobs)
        results = finished_results(out / "race", race_jobs)
    else:
        opp_results = run_jobs(opponent_job, opp_jobs, ps, out / "opponents", args.jobs)
        results = run_jobs(race_job, race_jobs, ps, out / "race", args.jobs)
    summary = summaries(results, methods, names)
    reference = "robust" if "robust" in methods else methods[0]
    head = (
        f"# The held-out opponent population race\n\n"
        f"Arena run `{arena.out}` (checkpoint `{rx.checkpoint_name(arena)}`), learner seeds "
        f"0-{args.seeds - 1}: car 0 of each method against car 1 of each opponent pair "
        f"(opponent seeds {ps.opponent_seeds[0]}-{ps.opponent_seeds[-1]}, trained "
        f"{ps.opponent.steps} steps on their own rewards), {args.episodes} episodes per pair "
        f"from random starts (seeds {seeds.start}-{seeds.stop - 1}), raced until both cars "
        "are done. A win: the faster finisher, the only finisher, or else the car with more "
        "completion; ties count 1/2. Per seed the mean over episodes, then the mean over seeds "
        f"± 95% t-interval; last columns: {reference} minus each method, paired t-test over "
        "seeds."
    )
    table = tables(summary, head, reference) + opponent_table(opp_results)
    meta = {
        "opponents": ps.opponents,
        "held_out": held_out(hull, ps.opponents),
        "opponent_seeds": ps.opponent_seeds,
        "race_seeds": [seeds.start, seeds.stop - 1],
        "arena_episode_seeds": rx.seed_ranges(arena),
        "arena": arena.out,
        "checkpoint": rx.checkpoint_name(arena),
        "opponent_budget": rx.settings_dict(ps.opponent),
        "wall_minutes_this_invocation": (time.perf_counter() - t0) / 60,
        "load_average": os.getloadavg(),
    }
    opponents = [
        {k: r.get(k) for k in ("method", "seed", "reward", "train_seconds", "agents", "selection")}
        for r in opp_results
    ]
    write_json(
        out / "results.json",
        {"meta": meta, "summary": summary, "opponents": opponents, "races": results},
    )
    (out / "table.md").write_text(table)
    print(table)


if __name__ == "__main__":
    main()
