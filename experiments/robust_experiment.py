"""The arena experiment: per-arena MADDPG, nominal MADDPG and the robust learner.

The question: "what if different multi-car arenas use different
customised rewards?" Stage 3, two cars on their state vectors. The K arenas are
the vertices of the ``stage3_multicar_robust`` preset's hull (progress-heavy,
centre-line-heavy, collision-averse; the nominal reward is a vertex too).
Methods, all with the robust preset's MADDPG settings, the same env steps and
updates:

* ``maddpg``: MADDPG on the nominal reward;
* ``arena_<name>``: MADDPG on that arena's reward (each the equilibrium policy
  of its own arena);
* ``robust``: the robust learner over the hull.

Every trained pair of cars is scored by
:func:`robust_marl.robust.robust_scores.robust_evaluate` on the same evaluation
episodes: its return in every arena (hull vertex), the worst fixed arena, the
exact state-wise worst, a trained nature, completion % and collisions. With
``--cross-play`` also every ordered pair of methods in one race (car 0 from
one method, car 1 from the other, the same seed), scored in every arena.

Every evaluation episode (test, validation, a nature's training) starts the cars
at seeded random poses (``random_start``), the episode's reset seed drawing them:
the policies act deterministically and the race has no other noise, so from the
fixed grid every episode of a policy would be the same trajectory. Each split of
the episodes takes its seeds from its own range (:data:`SEED_OFFSETS`), so a
checkpoint is chosen on other starts than the ones it is scored on. Training
starts from the grid (the multi-car race's default), as ``race train`` does for
stage 3.

Per seed a number is the mean over evaluation episodes and both cars (car 0
only in cross-play); tables give the mean over seeds, a 95% Student-t interval
and a paired t-test of the robust learner against each other method, and the
spread within a job: the standard deviation over its evaluation episodes
(``std/<measure>`` in ``results.json``, ``episode_std`` in each job's result).

    python -m experiments.robust_experiment --seeds 5 --steps 15000 --jobs 2 [--cross-play]
        [--hidden 256] [--batch-size 128] [--select-every 1000] [--out runs/robust_experiment]

``--robust KEY=VALUE`` (a TOML value, repeatable) sets a field of the robust learner's
:class:`~robust_marl.robust.config.RobustMADDPGConfig`, for trying remedies (e.g.
``--robust nature_lr=3e-5``). ``--reuse-from RUN`` trains the robust learner only:
every other method's jobs (and the cross-play of pairs without the robust learner) are
linked from ``RUN``, whose settings must be this run's (:func:`reuse_mismatches`).

``--methods M [M ...]`` trains and scores only those methods (default: all), for
example ``--methods maddpg robust``, the two whose cars the held-out population race
(:mod:`experiments.population_race`) takes from an arena run; the paired tests are
then of the robust learner against the others named, or of the first against the rest
without it.

``--select-every N`` validates every run every N steps and scores its best
checkpoint, each method by its own objective (:func:`selection_metric`);
without it every run is scored by its last one.

Each (method, seed) job is a plain function (:func:`train_job`), so any
dispatcher can run it; run again with the same ``--out`` to resume a
half-finished experiment; ``--summarise-only`` rebuilds ``results.json``,
``table.md`` and ``plot.png`` from the finished jobs.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import torch

from experiments import multi_seed, robust_overrides
from experiments.reporting import SPREAD, per_seed, train_minutes
from racing import make_env
from racing.experiment.config.learner_registry import LEARNERS, learner_class
from racing.experiment.config.presets import load_preset
from racing.rewards.terms import TERM_NAMES
from robust_marl.algos.maddpg import MADDPG
from robust_marl.common.training import EvalCallback, MetricsLogger, train
from robust_marl.errors import ConfigError
from robust_marl.robust.experiments import job_dir, summarise, summary_table, write_json
from robust_marl.robust.learner import RobustMADDPG
from robust_marl.robust.robust_scores import robust_evaluate
from robust_marl.robust.weight_sets import make_weight_set

ROOT = Path(__file__).resolve().parent.parent
PRESET = ROOT / "presets" / "stage3_multicar_robust.toml"
INFO_KEYS = ("completion_pct", "crash_count", "offtrack_count")


@dataclasses.dataclass
class Settings:
    """Everything a job needs (picklable): the preset snapshot and this run's budget."""

    preset: dict[str, Any]
    steps: int
    batch_size: int
    hidden: int
    learning_starts: int
    episode_steps: int
    eval_episodes: int
    nature_episodes: int
    nature_steps: int
    eval_seed: int
    log_every: int
    out: str
    select_every: int = 0
    select_episodes: int = 3
    random_start: bool = True
    #: RobustMADDPGConfig fields the robust learner takes from ``--robust`` over the preset.
    robust: dict[str, Any] = dataclasses.field(default_factory=dict)
    #: The run every other method's jobs are linked from ("" = none: all are trained).
    reuse_from: str = ""


#: RobustMADDPGConfig fields this experiment sets itself (not for ``--robust``): the
#: reward model every method is scored on, the budget every method shares, the seed.
FIXED_ROBUST_FIELDS = (
    "term_names", "nominal_weights", "uncertainty", "agent_uncertainty", "seed",
    "batch_size", "learning_starts", "actor_hidden", "critic_hidden", "term_critic_hidden",
)  # fmt: skip


def settings_dict(s: Settings) -> dict[str, Any]:
    """The settings without the preset snapshot (stored beside them)."""
    return {k: v for k, v in dataclasses.asdict(s).items() if k != "preset"}


def read_preset() -> dict[str, Any]:
    """The robust preset resolved and checked as ``race train`` reads it, once when the
    experiment starts (every job uses this snapshot, so editing the preset during the
    experiment cannot mix settings)."""
    return load_preset(PRESET)


def arenas(s: Settings) -> dict[str, dict[str, float]]:
    """The hull's vertices by name (the nominal reward is added as a vertex too)."""
    return dict(s.preset["learner"]["uncertainty"]["vertices"])


def env_options(s: Settings, method: str = "maddpg") -> dict[str, Any]:
    """The preset's env with this run's episode length; an arena's reward for ``arena_*``."""
    opts = dict(s.preset["env"])
    opts["max_steps"] = s.episode_steps
    if method.startswith("arena_"):
        opts["reward"] = dict(arenas(s)[method.removeprefix("arena_")])
    return opts


def eval_env_options(s: Settings) -> dict[str, Any]:
    """The race every evaluation plays: the preset's env (nominal reward, the rewards
    are re-weighted afterwards), started at the episode seed's random poses."""
    return {**env_options(s), "random_start": s.random_start}


#: Where each split of the episodes takes its reset seeds, as offsets from ``--eval-seed``:
#: the test episodes every score is read from, the episodes a trained nature learns
#: on, and the validation episodes that choose a checkpoint. Each split owns
#: :data:`SEED_RANGE_WIDTH` seeds, so no start pose serves two splits.
SEED_OFFSETS = {"test": 0, "nature": 10_000, "validation": 20_000}
SEED_RANGE_WIDTH = 10_000


def episode_seeds(s: Settings, split: str) -> range:
    """The reset seeds of one split of the episodes (:data:`SEED_OFFSETS`), one per episode."""
    if split not in SEED_OFFSETS:
        raise ConfigError(f"episode split must be one of {sorted(SEED_OFFSETS)}, got {split!r}")
    count = {"test": s.eval_episodes, "nature": s.nature_episodes, "validation": s.select_episodes}
    n = count[split]
    if not 0 <= n <= SEED_RANGE_WIDTH:
        raise ConfigError(f"{split} episodes must be in [0, {SEED_RANGE_WIDTH}], got {n}")
    start = s.eval_seed + SEED_OFFSETS[split]
    return range(start, start + n)


def seed_ranges(s: Settings) -> dict[str, list[int]]:
    """Every split's first and last reset seed (empty for a split with no episodes)."""
    out = {}
    for split in SEED_OFFSETS:
        seeds = episode_seeds(s, split)
        out[split] = [seeds.start, seeds.stop - 1] if len(seeds) else []
    return out


def hull(s: Settings) -> Any:
    return make_weight_set(s.preset["learner"]["uncertainty"], TERM_NAMES, env_options(s)["reward"])


def learner_config(method: str, seed: int, s: Settings) -> Any:
    """The preset's learner config with this run's budget; MADDPG (and each arena's) takes
    every MADDPG setting of the robust run: the only difference is the reward model. The
    robust learner also takes ``s.robust`` (``--robust``)."""
    entry = LEARNERS["robust_maddpg" if method == "robust" else "maddpg"]
    hidden = [s.hidden, s.hidden]
    fields = {k: v for k, v in s.preset["learner"].items() if k != "name"}
    fields.update(
        batch_size=s.batch_size, learning_starts=s.learning_starts,
        actor_hidden=hidden, critic_hidden=hidden,
    )  # fmt: skip
    if method == "robust":
        fields.update(s.robust, term_critic_hidden=hidden)
    else:
        known = {f.name for f in dataclasses.fields(entry.config_cls)}
        fields = {k: v for k, v in fields.items() if k in known}
    return entry.make_config(fields, seed)


def build_learner(method: str, env: Any, seed: int, s: Settings) -> MADDPG:
    """The learner of ``method`` (:func:`learner_config`) on ``env``'s spaces."""
    entry = LEARNERS["robust_maddpg" if method == "robust" else "maddpg"]
    learner: MADDPG = learner_class(entry.name).from_env(env, learner_config(method, seed, s))
    return learner


def chosen_methods(methods: list[str], chosen: list[str] | None) -> list[str]:
    """``methods`` less those ``--methods`` leaves out, in their order; one line for a
    name that is not a method."""
    if not chosen:
        return methods
    unknown = [m for m in chosen if m not in methods]
    if unknown:
        raise SystemExit(
            f"--methods: unknown {', '.join(unknown)}; the methods are {', '.join(methods)}"
        )
    return [m for m in methods if m in chosen]


def reused_methods(methods: list[str]) -> list[str]:
    """The methods ``--reuse-from`` links: all but the robust learner."""
    return [m for m in methods if m != "robust"]


def reuse_mismatches(s: Settings, run: Path) -> list[str]:
    """What differs between this run and ``run`` in what its linked jobs depend on: the
    settings (but the output folder and the robust learner's), the race, the arenas and
    every MADDPG field of the preset's learner. Empty: its jobs are this run's."""
    path = run / "settings.json"
    if not path.is_file():
        return [f"{path} does not exist"]
    old = json.loads(path.read_text())

    def plain(x: Any) -> Any:
        return json.loads(json.dumps(x))  # tuples as lists, as the file holds them

    maddpg = {f.name for f in dataclasses.fields(LEARNERS["maddpg"].config_cls)} - {"seed"}
    now_learner, old_learner = s.preset["learner"], old["preset"]["learner"]
    compared = {
        **{f"settings.{k}": (v, old["settings"].get(k)) for k, v in settings_dict(s).items()
           if k not in ("out", "robust", "reuse_from")},
        "preset.env": (s.preset["env"], old["preset"]["env"]),
        "arenas": (arenas(s), old_learner["uncertainty"].get("vertices")),
        **{f"preset.learner.{k}": (now_learner.get(k), old_learner.get(k)) for k in sorted(maddpg)
           if k in now_learner or k in old_learner},
    }  # fmt: skip
    return [
        f"{key} is {plain(now)!r} here, {plain(then)!r} there"
        for key, (now, then) in compared.items()
        if plain(now) != plain(then)
    ]


def link_reused_jobs(s: Settings, methods: list[str], seeds: int, cross_play: bool) -> None:
    """Link ``s.reuse_from``'s finished jobs of every method but the robust learner (all
    required), and its cross-play of the pairs without the robust learner (those it has;
    the others run here from the linked checkpoints); one line if the runs differ."""
    run, out = Path(s.reuse_from), Path(s.out)
    bad = reuse_mismatches(s, run)
    if bad:
        raise SystemExit(f"--reuse-from {run}: not this run's settings: {'; '.join(bad)}")
    others = reused_methods(methods)
    train = [(m, seed) for seed in range(seeds) for m in others]
    pairs = multi_seed.jobs_to_link(run, out, train, required=True, flag="--reuse-from")
    if cross_play:
        cross = [(f"{a}~{b}", seed) for seed in range(seeds) for a in others for b in others
                 if a != b]  # fmt: skip
        pairs += multi_seed.jobs_to_link(
            run / "cross", out / "cross", cross, required=False, flag="--reuse-from"
        )
    multi_seed.link_jobs(pairs)


def evaluate(
    policy: Any, s: Settings, seed: int, agents: list[str] | None, nature: bool,
    split: str = "test", env: Any = None,
) -> Any:  # fmt: skip
    """Score ``policy`` in every arena on the experiment's ``split`` of the episodes
    (:func:`episode_seeds`: ``test`` or ``validation``), a trained nature (on the
    ``nature`` episodes) with ``nature``; ``env`` (closed afterwards) replaces the
    state-vector race, e.g. by its camera twin."""
    if env is None:
        env = make_env("multicar", **eval_env_options(s))
    try:
        ws = hull(s)
        seeds, nature_seeds = episode_seeds(s, split), episode_seeds(s, "nature")
        return robust_evaluate(
            policy, env, dict.fromkeys(agents or env.possible_agents, ws),
            episodes=len(seeds), seed=seeds.start,
            nature_episodes=len(nature_seeds) if nature else 0,
            nature_seed=nature_seeds.start, nature_steps=s.nature_steps,
            info_keys=INFO_KEYS, torch_seed=seed,
        )  # fmt: skip
    finally:
        env.close()


def return_measures(s: Settings, nature: bool = True) -> list[str]:
    """The measures that are returns, whose spread over episodes a result keeps."""
    return [k for k in labels_for(s, nature) if not k.startswith("info/")]


def episode_spread(result: dict[str, Any], measures: list[str]) -> dict[str, float]:
    """A job's standard deviation over its evaluation episodes of each measure (mean over
    the scored cars): how much one start differs from another."""
    return {k: per_seed(result, SPREAD + k) for k in measures}


def selection_metric(method: str) -> str:
    """What a method's checkpoint is chosen by: the objective it was trained for.

    MADDPG maximises the nominal return, an arena's MADDPG that arena's return,
    the robust learner the worst case over the hull (its worst fixed arena).
    """
    if method == "robust":
        return "worst_fixed"
    if method.startswith("arena_"):
        return f"points/{method.removeprefix('arena_')}"
    return "nominal"


def checkpoint_name(s: Settings) -> str:
    """The checkpoint a job is scored (and cross-played) with."""
    return "best.pt" if s.select_every > 0 else "final.pt"


def train_job(method: str, seed: int, s: Settings) -> dict[str, Any]:
    """Train one (method, seed), save it, evaluate it in every arena; a plain function.

    With ``select_every > 0`` the policy is validated every that many steps on
    ``select_episodes`` episodes of their own seeds, and the checkpoint with the
    best score of :func:`selection_metric` (ties: the later one) is the one
    scored. Why: off-policy actor-critics oscillate, and in the 15,000-step
    experiment two robust runs that lapped in training ended on a policy that
    did not (``docs/results/robust_arena_5seeds.md``); every field's practice
    (SB3's ``EvalCallback``, ``race train --best``) is to keep the best one.
    """
    torch.set_num_threads(1)
    out = job_dir(s.out, method, seed)
    if out.is_symlink():  # another run's job (--reuse-from): never trained into
        raise ConfigError(f"{out} links to another run's job; it is not trained here")
    out.mkdir(parents=True, exist_ok=True)
    env = make_env("multicar", **env_options(s, method))
    learner = build_learner(method, env, seed, s)
    (out / "metrics.jsonl").unlink(missing_ok=True)
    logger = MetricsLogger(every=s.log_every, path=out / "metrics.jsonl")
    metric = selection_metric(method)
    best: dict[str, Any] = {"score": -float("inf"), "step": None}

    def validate(lrn: Any) -> dict[str, float]:
        res = evaluate(lrn, s, seed, None, nature=False, split="validation")
        score = per_seed(res, metric)
        if score >= best["score"]:
            best.update(score=score, step=lrn.global_step)
            lrn.save(out / "best.pt", include_buffer=False)
        if s.select_episodes < 2:
            return {"selection_score": score}
        return {"selection_score": score, "selection_std": per_seed(res, SPREAD + metric)}

    callbacks: list[Any] = [logger]
    selector = None
    if s.select_every > 0:
        selector = EvalCallback(validate, every=s.select_every)
        callbacks.append(selector)
    t0 = time.perf_counter()
    train(learner, env, s.steps, callbacks=callbacks)
    train_s = time.perf_counter() - t0
    learner.save(out / "final.pt", include_buffer=False)
    env.close()
    t1 = time.perf_counter()
    policy: Any = learner
    if selector is not None:
        spec_env = make_env("multicar", **env_options(s))
        policy = type(learner).from_checkpoint(out / "best.pt", spec_env)
        spec_env.close()
    result = multi_seed.scored(evaluate(policy, s, seed, None, nature=True))
    if s.eval_episodes > 1:
        result["episode_std"] = episode_spread(result, return_measures(s))
    result.update(
        train_seconds=train_s, eval_seconds=time.perf_counter() - t1,
        updates=learner.updates, steps=learner.global_step,
        curve=[
            {"step": r["global_step"], "return": r.get("charts/episodic_return")}
            for r in logger.rows
        ],
    )  # fmt: skip
    if selector is not None:
        result["selection"] = {
            "metric": metric, "best_step": best["step"], "best_score": best["score"],
            "seeds": seed_ranges(s)["validation"],
            "history": [
                {"step": step, "score": vals["eval/selection_score"],
                 "std": vals.get("eval/selection_std")}
                for step, vals in selector.history
            ],
        }  # fmt: skip
    return result


def cross_job(pair: str, seed: int, s: Settings) -> dict[str, Any]:
    """Cross-play ``row~col``: car 0 from ``row``'s run, car 1 from ``col``'s (same seed)."""
    torch.set_num_threads(1)
    env: Any = make_env("multicar", **env_options(s))
    first = env.possible_agents[0]

    def load(method: str, path: Path) -> MADDPG:
        return (RobustMADDPG if method == "robust" else MADDPG).from_checkpoint(path, env)

    team = multi_seed.mixed_team(
        pair, seed, s.out, checkpoint_name(s), load, [first], env.possible_agents
    )
    env.close()
    result = multi_seed.scored(evaluate(team, s, seed, [first], nature=False))
    if s.eval_episodes > 1:
        result["episode_std"] = episode_spread(result, return_measures(s, nature=False))
    return result


def labels_for(s: Settings, nature: bool = True) -> dict[str, str]:
    out = {
        "nominal": "nominal return",
        "worst_fixed": "worst fixed arena",
        "stepwise_worst": "exact state-wise worst",
    }
    if nature:
        out["nature"] = "trained-nature worst"
    out.update({f"points/{a}": f"arena: {a}" for a in [*arenas(s), "nominal"]})
    out.update(
        {
            "info/completion_pct": "completion %",
            "info/crash_count": "collisions / episode",
            "info/offtrack_count": "off-track / episode",
        }
    )
    return out


def spread_labels(s: Settings, nature: bool = True) -> dict[str, str]:
    """Table labels of the returns' spread over a job's episodes (``std/<measure>``)."""
    labels = labels_for(s, nature)
    return {f"{SPREAD}{k}": f"{labels[k]}: std over episodes" for k in return_measures(s, nature)}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=15_000, help="env steps per training run")
    p.add_argument("--batch-size", type=int, default=128)
    p.add_argument("--hidden", type=int, default=256, help="width of every network's 2 layers")
    p.add_argument("--learning-starts", type=int, default=2_000)
    multi_seed.add_job_arguments(p, jobs=2, eval_episodes=5, eval_seed=50_000)
    p.add_argument("--episode-steps", type=int, default=300, help="env max_steps per episode")
    p.add_argument("--log-every", type=int, default=2_000)
    p.add_argument(
        "--select-every",
        type=int,
        default=0,
        help="validate every N steps and score each run's best checkpoint by its own "
        "objective (0: the last one)",
    )
    p.add_argument("--select-episodes", type=int, default=3, help="validation episodes")
    robust_overrides.add_robust_argument(p)
    p.add_argument(
        "--reuse-from",
        default="",
        metavar="RUN",
        help="train the robust learner only: link every other method's finished jobs (and "
        "cross-play without the robust learner) from RUN, a run with these settings",
    )
    p.add_argument(
        "--methods",
        nargs="+",
        metavar="METHOD",
        help="train and score only these methods (default: all of them)",
    )
    p.add_argument("--out", default="runs/robust_experiment")
    args = p.parse_args()
    overrides = robust_overrides.parse_robust_overrides(args.robust, FIXED_ROBUST_FIELDS)
    if args.seeds < 1 or args.steps < 1:
        raise SystemExit("--seeds and --steps must be >= 1")
    if args.select_every < 0 or args.select_episodes < 1:
        raise SystemExit("--select-every must be >= 0 and --select-episodes >= 1")
    if args.eval_episodes < 2:
        raise SystemExit("--eval-episodes must be >= 2 (the tables report the spread over them)")
    for flag, n in (
        ("--eval-episodes", args.eval_episodes),
        ("--nature-episodes", args.nature_episodes),
        ("--select-episodes", args.select_episodes),
    ):
        if n > SEED_RANGE_WIDTH:
            raise SystemExit(f"{flag} must be <= {SEED_RANGE_WIDTH} (one split's seed range)")
    if args.reuse_from and not Path(args.reuse_from).is_dir():
        raise SystemExit(f"--reuse-from {args.reuse_from}: no such run directory")
    out = Path(args.out)
    s = Settings(
        read_preset(), args.steps, args.batch_size, args.hidden, args.learning_starts,
        args.episode_steps, args.eval_episodes, args.nature_episodes, args.nature_steps,
        args.eval_seed, args.log_every, str(out), args.select_every, args.select_episodes,
        robust=overrides, reuse_from=args.reuse_from,
    )  # fmt: skip
    # A bad --robust value is one line here, before anything is written.
    robust_overrides.check_robust_config(lambda: learner_config("robust", 0, s))
    methods = chosen_methods(
        ["maddpg", "robust", *(f"arena_{a}" for a in arenas(s) if a != "nominal")], args.methods
    )
    reference = "robust" if "robust" in methods else methods[0]
    if s.reuse_from and not args.summarise_only:
        if Path(s.reuse_from).resolve() == out.resolve():
            raise SystemExit(f"--reuse-from {s.reuse_from}: that is --out itself")
        link_reused_jobs(s, methods, args.seeds, args.cross_play)  # checks all, then links
    out.mkdir(parents=True, exist_ok=True)
    # What the jobs run with, readable before the experiment ends (experiments/arena_camera_students.py).
    write_json(out / "settings.json", {"settings": settings_dict(s), "preset": s.preset})
    t0 = time.perf_counter()
    results = multi_seed.train_results(train_job, methods, s, out, args)
    labels = labels_for(s)
    spread = spread_labels(s)
    summary = summarise(results, methods, [*labels, *spread], per_seed, reference=reference)
    seeds = seed_ranges(s)
    table = (
        f"Stage 3, 2 state cars, {args.steps} env steps per run (batch {args.batch_size}, "
        f"{args.hidden}x{args.hidden} networks), {args.eval_episodes} evaluation episodes of at "
        f"most {args.episode_steps} steps, each from the random start poses of its seed "
        f"(test seeds {seeds['test'][0]}-{seeds['test'][1]}); per seed the mean over episodes "
        f"and both cars, then the mean over seeds ± 95% t-interval; last columns: {reference} "
        "minus each method, paired t-test over seeds."
        + (
            f" Each run is scored with its best checkpoint of a validation every "
            f"{args.select_every} steps ({args.select_episodes} episodes, seeds "
            f"{seeds['validation'][0]}-{seeds['validation'][1]}), chosen by its own objective "
            "(MADDPG: nominal return; arena MADDPG: its arena's return; robust: worst fixed "
            "arena)."
            if args.select_every > 0
            else " Each run is scored with its last checkpoint."
        )
        + "\n\n"
        + summary_table(summary, labels, {}, reference)
        + "\nSpread within a job: the standard deviation of each return over the job's "
        f"{args.eval_episodes} evaluation episodes (mean over both cars), then the mean over "
        "seeds ± 95% t-interval.\n\n"
        + summary_table({**summary, "paired": {}}, spread, {}, reference)
    )
    cross_summary = None
    if args.cross_play:
        clabels = labels_for(s, nature=False)
        cspread = spread_labels(s, nature=False)
        cross_summary = multi_seed.cross_play(
            cross_job, methods, s, out, args, [*clabels, *cspread]
        )
        keys = {k: v for k, v in clabels.items() if not k.startswith("info/crash")}
        keys[f"{SPREAD}nominal"] = cspread[f"{SPREAD}nominal"]
        table += multi_seed.cross_table(
            "row~col: car 0 from row, car 1 from col; car 0's numbers", cross_summary, keys
        )
    meta = {
        "episode_seeds": seeds,
        "random_start": s.random_start,
        "wall_minutes_this_invocation": (time.perf_counter() - t0) / 60,
        "load_average": os.getloadavg(),
        "train_minutes": train_minutes(results, methods),
        "settings": settings_dict(s),
        "preset": s.preset,
    }
    bars = {k: v for k, v in labels.items() if not k.startswith("info/")}
    title = "Arena experiment: every policy in every arena"
    multi_seed.write_report(out, meta, summary, cross_summary, results, table, (bars, title))


if __name__ == "__main__":
    main()
