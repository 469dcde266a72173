"""Robust MADDPG vs MADDPG on the paper's test bed, the particle environments (mpe2).

Scenarios (reward terms from :class:`robust_marl.common.mpe_terms.MPETerms`):

* ``simple_spread`` (cooperative navigation, 2 agents, 2 landmarks): terms
  ``cover`` and ``collide``; nominal = mpe2's reward ``0.5 cover + 0.5 collide``;
  the uncertainty set of both agents is the hull of the nominal weighting and
  two arenas, ``coverage`` (cover 1, collide 0.1) and ``safety`` (cover 0.25,
  collide 10);
* ``simple_adversary`` (physical deception, 2 good agents, 1 adversary): terms
  ``goal`` and ``deceive``; nominal = mpe2's reward (goal 1, deceive 1); the
  good agents' set is the hull of the nominal and two arenas, ``reach`` (goal
  1.5, deceive 1) and ``calm`` (goal 0.5, deceive 0.5); the adversary's reward
  is certain (its own distance to the goal) in every method.

Why these arenas. With ``goal < 0 < deceive`` (or ``cover``, ``collide`` both
<= 0 but of very different sizes), an arena that weights the negative term more
and the other less is the worst one for *every* policy, and the robust problem
collapses to training on that arena. The first design (spread: safety = cover
0.2, collide 2) was like that: on seed 0 the coverage arena was the worst for
all four methods (results in ``docs/results/mpe_robust.md``). Here the worst
arena depends on the policy: on spread the safety arena is the worse one when
collisions per step exceed about 0.095 x the coverage distance; on adversary
the reach arena is the worse one when the good agents' distance to the goal
exceeds half the adversary's.

Methods, all with the same hyper-parameters, env steps and updates: ``maddpg``
(trained on the nominal reward), ``robust`` (the robust learner over the hull),
and with ``--arena-methods`` one MADDPG per arena, trained on that arena's
reward. Each trained policy is scored by
:func:`robust_marl.robust.robust_scores.robust_evaluate` on the same evaluation
episodes: nominal return, each arena's return, worst arena (worst fixed
weighting of the hull), exact state-wise worst and a trained nature; with
``--cross-play`` also teams mixing methods of one seed (simple_adversary: the
good agents of one method against the adversary of another; simple_spread:
agent 0 of one method with agent 1 of another).

    python -m experiments.mpe_experiment --scenario simple_spread --seeds 5 --steps 12000 --jobs 2
        [--out runs/mpe_simple_spread] [--arena-methods] [--cross-play]
        [--robust nature_lr=3e-5 --robust nature_target='"replay"']
        [--nature-mode soft_min --robust nature_temperature=0.2]

``--robust KEY=VALUE`` (a TOML value) sets a field of the robust learner's
:class:`~robust_marl.robust.config.RobustMADDPGConfig`, for trying remedies.

Run again with the same ``--out`` to resume; ``--summarise-only`` rebuilds
``results.json``, ``table.md`` and ``plot.png`` from the finished jobs.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import torch

from experiments import multi_seed, robust_overrides
from experiments.reporting import per_seed, train_minutes
from robust_marl.algos.maddpg import MADDPG, MADDPGConfig
from robust_marl.common.mpe_terms import MPE_NOMINAL, SCENARIOS, MPETerms
from robust_marl.common.training import train
from robust_marl.robust.config import NATURE_MODES
from robust_marl.robust.experiments import job_dir, summarise, summary_table
from robust_marl.robust.learner import RobustMADDPG, RobustMADDPGConfig
from robust_marl.robust.robust_scores import robust_evaluate
from robust_marl.robust.weight_sets import WeightSet, make_weight_set

ARENAS: dict[str, dict[str, dict[str, float]]] = {
    "simple_spread": {
        "coverage": {"cover": 1.0, "collide": 0.1},
        "safety": {"cover": 0.25, "collide": 10.0},
    },
    "simple_adversary": {
        "reach": {"goal": 1.5, "deceive": 1.0},
        "calm": {"goal": 0.5, "deceive": 0.5},
    },
}
ENV_KW: dict[str, dict[str, Any]] = {
    "simple_spread": {"N": 2, "max_cycles": 25},
    "simple_adversary": {"N": 2, "max_cycles": 25},
}


@dataclasses.dataclass
class Settings:
    """Everything a job needs (picklable)."""

    scenario: str
    steps: int
    batch_size: int
    train_every: int
    eval_episodes: int
    nature_episodes: int
    nature_steps: int
    eval_seed: int
    learner: dict[str, Any]
    out: str
    nature_start: str = "centre"
    nature_mode: str = "network"
    robust: dict[str, Any] = dataclasses.field(default_factory=dict)
    #: A run directory whose ``maddpg_s<seed>/final.pt`` actors the robust learner
    #: starts from ("" = its own initialisation): does it keep a good policy?
    init_actors_from: str = ""


#: RobustMADDPGConfig fields this experiment sets itself (not for --robust).
FIXED_ROBUST_FIELDS = ("term_names", "nominal_weights", "uncertainty", "agent_uncertainty",
                       "nature_start", "nature_mode", "seed", "batch_size", "train_every")  # fmt: skip


def parse_robust_overrides(items: list[str]) -> dict[str, Any]:
    """``KEY=VALUE`` pairs (TOML values) for :class:`RobustMADDPGConfig`; one line on error."""
    return robust_overrides.parse_robust_overrides(items, FIXED_ROBUST_FIELDS)


def uncertain_agents(scenario: str, agents: list[str]) -> list[str]:
    """The agents whose reward is uncertain (the adversary's is not)."""
    return [a for a in agents if not a.startswith("adversary")]


def hull_spec(scenario: str) -> dict[str, Any]:
    return {"shape": "hull", "vertices": ARENAS[scenario], "include_nominal": True}


def weight_sets(scenario: str, agents: list[str]) -> dict[str, WeightSet]:
    ws = make_weight_set(hull_spec(scenario), SCENARIOS[scenario], MPE_NOMINAL[scenario])
    return dict.fromkeys(uncertain_agents(scenario, agents), ws)


def make_env(scenario: str, method: str = "maddpg") -> MPETerms:
    """The env a method trains on: mpe2's reward, or an arena's for ``arena_<name>``."""
    if method.startswith("arena_"):
        w = ARENAS[scenario][method.removeprefix("arena_")]
        agents = MPETerms(scenario, **ENV_KW[scenario]).possible_agents
        agent_w = {a: w for a in uncertain_agents(scenario, agents)}
        return MPETerms(scenario, agent_weights=agent_w, **ENV_KW[scenario])
    return MPETerms(scenario, **ENV_KW[scenario])


def build(method: str, env: MPETerms, seed: int, s: Settings) -> MADDPG:
    common = dict(s.learner, seed=seed, batch_size=s.batch_size, train_every=s.train_every)
    if method != "robust":
        return MADDPG.from_env(env, MADDPGConfig(**common))
    fixed = {a: {"shape": "nominal"} for a in env.possible_agents if a.startswith("adversary")}
    cfg = RobustMADDPGConfig(
        **{**common, **s.robust}, term_names=SCENARIOS[s.scenario],
        nominal_weights=MPE_NOMINAL[s.scenario], uncertainty=hull_spec(s.scenario),
        agent_uncertainty=fixed, nature_start=s.nature_start, nature_mode=s.nature_mode,
    )  # fmt: skip
    return RobustMADDPG.from_env(env, cfg)


def evaluate(policy: Any, s: Settings, seed: int, nature: bool) -> dict[str, Any]:
    env = MPETerms(s.scenario, **ENV_KW[s.scenario])
    return robust_evaluate(
        policy, env, weight_sets(s.scenario, env.possible_agents),
        episodes=s.eval_episodes, seed=s.eval_seed,
        nature_episodes=s.nature_episodes if nature else 0, nature_seed=s.eval_seed + 10_000,
        nature_steps=s.nature_steps, torch_seed=seed,
    )  # fmt: skip


def start_from_maddpg_actors(learner: MADDPG, run: Path, seed: int, s: Settings) -> None:
    """Copy the actors (and target actors) of the MADDPG job of ``seed`` in ``run``."""
    path = job_dir(run, "maddpg", seed) / "final.pt"
    if not path.is_file():
        raise SystemExit(f"--init-actors-from: {path} does not exist; train that MADDPG run first")
    nominal = MADDPG.from_checkpoint(path, make_env(s.scenario, "maddpg"))
    for a in learner.agents:
        learner.actors[a].load_state_dict(nominal.actors[a].state_dict())
        learner.target_actors[a].load_state_dict(nominal.target_actors[a].state_dict())


def train_job(method: str, seed: int, s: Settings) -> dict[str, Any]:
    """Train one (method, seed) and evaluate it; a plain function (any dispatcher can run it)."""
    torch.set_num_threads(1)
    env = make_env(s.scenario, method)
    learner = build(method, env, seed, s)
    if method == "robust" and s.init_actors_from:
        start_from_maddpg_actors(learner, Path(s.init_actors_from), seed, s)
    t0 = time.perf_counter()
    train(learner, env, s.steps)
    train_s = time.perf_counter() - t0
    learner.save(job_dir(s.out, method, seed) / "final.pt", include_buffer=False)
    t1 = time.perf_counter()
    result = multi_seed.scored(evaluate(learner, s, seed, nature=True))
    result.update(
        train_seconds=train_s, eval_seconds=time.perf_counter() - t1, updates=learner.updates
    )
    return result


def cross_job(pair: str, seed: int, s: Settings) -> dict[str, Any]:
    """Cross-play ``row~col`` of one seed's runs. simple_adversary: the good agents
    from ``row``, the adversary from ``col`` (robust good agents against the
    adversary another method trained); simple_spread: agent 0 from ``row``, the
    rest from ``col``. The ``row`` agents are scored."""
    torch.set_num_threads(1)
    env = MPETerms(s.scenario, **ENV_KW[s.scenario])
    good = uncertain_agents(s.scenario, env.possible_agents)
    mine = good if len(good) < len(env.possible_agents) else good[:1]

    def load(method: str, path: Path) -> MADDPG:
        cls = RobustMADDPG if method == "robust" else MADDPG
        return cls.from_checkpoint(path, make_env(s.scenario, method))

    team = multi_seed.mixed_team(pair, seed, s.out, "final.pt", load, mine, env.possible_agents)
    ws = weight_sets(s.scenario, env.possible_agents)
    result = robust_evaluate(
        team, env, {a: ws[a] for a in mine}, episodes=s.eval_episodes, seed=s.eval_seed,
        nature_episodes=0, torch_seed=seed,
    )  # fmt: skip
    return multi_seed.scored(result)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", choices=sorted(ARENAS), default="simple_spread")
    p.add_argument("--steps", type=int, default=12_000)
    multi_seed.add_job_arguments(p, jobs=1, eval_episodes=50, eval_seed=90_000)
    p.add_argument("--batch-size", type=int, default=256)
    p.add_argument("--train-every", type=int, default=4)
    p.add_argument("--learning-starts", type=int, default=1_000)
    p.add_argument("--arena-methods", action="store_true", help="also one MADDPG per arena")
    p.add_argument(
        "--nature-start",
        choices=("centre", "nominal"),
        default="centre",
        help="where the robust learner's natures start: the hull's centroid, or its nominal "
        "vertex (RobustMADDPGConfig.nature_start)",
    )
    p.add_argument(
        "--nature-mode",
        choices=NATURE_MODES,
        default="network",
        help="the robust learner's nature: a network, the exact worst case of the term "
        "critic, each sample's own worst case, or the term critic's softmax-weighted worst "
        "case (RobustMADDPGConfig.nature_mode)",
    )
    robust_overrides.add_robust_argument(p)
    p.add_argument(
        "--init-actors-from",
        default="",
        metavar="RUN",
        help="start the robust learner's actors from RUN's maddpg_s<seed>/final.pt",
    )
    p.add_argument("--out", default=None)
    args = p.parse_args()
    overrides = parse_robust_overrides(args.robust)
    out = Path(args.out or f"runs/mpe_{args.scenario}")
    learner = dict(
        gamma=0.95, tau=0.01, actor_lr=1e-3, critic_lr=1e-3, buffer_size=100_000,
        learning_starts=args.learning_starts, noise_std=0.1, actor_hidden=(64, 64), critic_hidden=(64, 64),
        critic_input="state",
    )  # fmt: skip
    settings = Settings(
        args.scenario, args.steps, args.batch_size, args.train_every, args.eval_episodes,
        args.nature_episodes, args.nature_steps, args.eval_seed, learner, str(out),
        args.nature_start, args.nature_mode, overrides, args.init_actors_from,
    )  # fmt: skip
    robust_overrides.check_robust_config(  # a bad --robust value: one line, before any job
        lambda: RobustMADDPGConfig(
            **{**learner, **overrides}, term_names=SCENARIOS[args.scenario],
            nominal_weights=MPE_NOMINAL[args.scenario], uncertainty=hull_spec(args.scenario),
            nature_start=args.nature_start, nature_mode=args.nature_mode,
        )
    )  # fmt: skip
    if args.init_actors_from and not Path(args.init_actors_from).is_dir():
        raise SystemExit(f"--init-actors-from {args.init_actors_from}: no such run directory")
    out.mkdir(parents=True, exist_ok=True)
    methods = ["maddpg", "robust"]
    if args.arena_methods:
        methods += [f"arena_{n}" for n in ARENAS[args.scenario]]
    t0 = time.perf_counter()
    results = multi_seed.train_results(train_job, methods, settings, out, args)
    arenas = [*ARENAS[args.scenario], "nominal"]
    labels = {
        "nominal": "nominal return",
        "worst_fixed": "worst arena (worst fixed weighting)",
        "stepwise_worst": "exact state-wise worst",
        "nature": "trained-nature worst",
        **{f"points/{a}": f"arena: {a}" for a in arenas},
    }
    cross_labels = {k: v for k, v in labels.items() if k != "nature"}
    cross_summary = None
    if args.cross_play:
        cross_summary = multi_seed.cross_play(
            cross_job, methods, settings, out, args, list(cross_labels)
        )
    wall = time.perf_counter() - t0
    summary = summarise(results, methods, list(labels), per_seed, reference="robust")
    meta = {
        "scenario": args.scenario, "steps": args.steps, "seeds": args.seeds, "jobs": args.jobs,
        "wall_minutes_this_invocation": wall / 60, "load_average": os.getloadavg(),
        "train_minutes": train_minutes(results, methods),
        "settings": dataclasses.asdict(settings),
    }  # fmt: skip
    head = (
        f"mpe2 {args.scenario} ({ENV_KW[args.scenario]}), {args.steps} env steps per run, "
        f"update every {args.train_every} steps (batch {args.batch_size}), "
        f"{len(summary['methods']['robust']['seeds'])} seeds per method, {args.eval_episodes} "
        "evaluation episodes; per seed the mean over episodes and uncertain agents, then the "
        "mean over seeds ± 95% t-interval half-width; last columns: paired t-test over seeds.\n\n"
    )
    table = head + summary_table(summary, labels, {}, "robust")
    if cross_summary:
        who = "row~col: the row method's scored agents with the col method's others"
        table += multi_seed.cross_table(who, cross_summary, cross_labels)
    title = f"mpe2 {args.scenario}: robust vs MADDPG"
    multi_seed.write_report(out, meta, summary, cross_summary, results, table, (labels, title))


if __name__ == "__main__":
    main()
