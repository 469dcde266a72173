"""The robust MARL paper's own test: reward noise on the particle environments.

Zhang et al. (NeurIPS 2020) trained on the multi-agent particle environments
with every reward replaced by a truncated Gaussian sample around it,
``R~ = N_trunc(R, lambda)``, at several levels ``lambda``, and compared their
robust MADDPG (R-MADDPG) with MADDPG and M3DDPG. This module holds that
experiment's parts; ``experiments/mpe_noise_experiment.py`` is its command line.

* The env: an ``mpe2`` scenario (continuous actions, 25-step episodes) inside
  :class:`~robust_marl.common.wrappers.RewardNoise` (std ``lambda``, truncated
  at ``+- width * lambda``).
* The robust learner's uncertainty set is the noise's support
  (:func:`noise_uncertainty`): the reward terms are ``(R~, 1)``, the nominal
  weighting ``(1, 0)``, and the set a box of radius ``width * lambda`` on the
  constant term, so nature picks ``R~ + b``, ``|b| <= width * lambda``. The
  critic regresses on expectations, and ``E[R~ | s, a] = R(s, a)``, so what the
  critic sees is nature choosing a reward in ``[R - width*lambda, R +
  width*lambda]``, the support of the noise around the true reward. With
  ``lambda = 0`` the box is a point and R-MADDPG is MADDPG exactly.
* One job trains one (scenario, lambda, method, seed) and evaluates the final
  deterministic policy on fresh episodes (seeds disjoint from training), on the
  noise-free reward (``info["reward_clean"]``) and on the noisy one, with a
  learning curve of the noise-free score on the way.

Scores. Cooperative navigation (``simple_spread``): the agents' mean return.
The competitive scenarios: the good agents' (``agent_*``) mean return and,
apart, the adversaries'; each method plays itself (its good agents against its
own adversaries).
"""

from __future__ import annotations

import dataclasses
import importlib
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import torch

from robust_marl.algos.m3ddpg import M3DDPG, M3DDPGConfig
from robust_marl.algos.maddpg import MADDPG, MADDPGConfig
from robust_marl.common.training import EvalCallback, train
from robust_marl.common.wrappers import CLEAN_KEY, RewardNoise
from robust_marl.errors import ConfigError
from robust_marl.robust.experiments import job_dir, paired_test
from robust_marl.robust.learner import RobustMADDPG, RobustMADDPGConfig
from robust_marl.robust.robust_scores import mean_ci95

__all__ = [
    "METHODS",
    "SCENARIOS",
    "NoiseSettings",
    "build_learner",
    "evaluate_noisy",
    "job_name",
    "make_noisy_env",
    "noise_uncertainty",
    "parse_job",
    "summarise_grid",
    "train_noise_job",
]

#: mpe2 module and keyword arguments per scenario (the paper's four: cooperative
#: navigation, keep-away, physical deception, predator-prey; mpe2's default sizes).
SCENARIOS: dict[str, tuple[str, dict[str, Any]]] = {
    "simple_spread": ("mpe2.simple_spread_v3", {"N": 3}),
    "simple_push": ("mpe2.simple_push_v3", {}),
    "simple_adversary": ("mpe2.simple_adversary_v3", {"N": 2}),
    "simple_tag": ("mpe2.simple_tag_v3", {}),
}
EPISODE_STEPS = 25
METHODS = ("maddpg", "m3ddpg", "robust")
#: The reward terms the noise wrapper reports and the nominal weighting of them.
NOISE_TERMS = RewardNoise.TERM_NAMES
NOISE_NOMINAL = {"reward": 1.0, "offset": 0.0}
#: Offset of the noise's seed from the job's seed (its own stream).
NOISE_SEED_OFFSET = 104_729


def noise_uncertainty(radius: float) -> dict[str, Any]:
    """The noise's support as a weight-set spec over :data:`NOISE_TERMS`: a box of
    ``radius`` on the constant term, none on the reward (module docstring)."""
    if not (np.isfinite(radius) and radius >= 0):
        raise ConfigError(f"noise radius must be finite and >= 0, got {radius}")
    return {"shape": "box", "radii": {"reward": 0.0, "offset": float(radius)}}


def make_noisy_env(scenario: str, lam: float, width: float, seed: int = 0) -> RewardNoise:
    """The mpe2 scenario (continuous actions, 25-step episodes) with reward noise."""
    if scenario not in SCENARIOS:
        raise ConfigError(f"unknown scenario {scenario!r}; use one of {sorted(SCENARIOS)}")
    mod_name, kw = SCENARIOS[scenario]
    mod = importlib.import_module(mod_name)
    env = mod.parallel_env(continuous_actions=True, max_cycles=EPISODE_STEPS, **kw)
    return RewardNoise(env, lam, width, seed=seed)


def is_good(agent: str) -> bool:
    """Whether an agent is a good agent (mpe2 names adversaries ``adversary_*``)."""
    return not agent.startswith("adversary")


@dataclasses.dataclass
class NoiseSettings:
    """Everything a job needs (picklable)."""

    steps: int
    width: float
    learner: dict[str, Any]
    epsilon: float
    eval_episodes: int
    eval_seed: int
    curve_every: int
    curve_episodes: int
    robust: dict[str, Any] = dataclasses.field(default_factory=dict)
    out: str = ""  # where each job saves its final checkpoint ("" = nowhere)


def job_name(scenario: str, lam: float, method: str) -> str:
    """The ``method`` string of a grid job: ``scenario/lam<lambda>/method``."""
    if method not in METHODS:
        raise ConfigError(f"unknown method {method!r}; use one of {list(METHODS)}")
    return f"{scenario}/lam{lam:g}/{method}"


def parse_job(name: str) -> tuple[str, float, str]:
    """Inverse of :func:`job_name`."""
    try:
        scenario, lam, method = name.split("/")
        return scenario, float(lam.removeprefix("lam")), method
    except ValueError as exc:
        raise ConfigError(f"bad job name {name!r}; expected scenario/lam<x>/method") from exc


def build_learner(
    method: str, env: RewardNoise, seed: int, s: NoiseSettings
) -> MADDPG | M3DDPG | RobustMADDPG:
    """One learner of ``method`` for ``env``, all with the same MADDPG fields."""
    common = dict(s.learner, seed=seed)
    if method == "maddpg":
        return MADDPG.from_env(env, MADDPGConfig(**common))
    if method == "m3ddpg":
        return M3DDPG.from_env(env, M3DDPGConfig(**common, epsilon=s.epsilon))
    if method == "robust":
        cfg = RobustMADDPGConfig(
            **common, **s.robust, term_names=NOISE_TERMS, nominal_weights=NOISE_NOMINAL,
            uncertainty=noise_uncertainty(env.radius),
        )  # fmt: skip
        return RobustMADDPG.from_env(env, cfg)
    raise ConfigError(f"unknown method {method!r}; use one of {list(METHODS)}")


def evaluate_noisy(policy: Any, env: RewardNoise, episodes: int, seed: int) -> dict[str, Any]:
    """Deterministic episodes from reset seeds ``seed + k``: per agent, the lists of
    noise-free and noisy returns (the noise seeded by the same reset seeds)."""
    clean: dict[str, list[float]] = {a: [] for a in env.possible_agents}
    noisy: dict[str, list[float]] = {a: [] for a in env.possible_agents}
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + k)
        c = dict.fromkeys(env.possible_agents, 0.0)
        n = dict.fromkeys(env.possible_agents, 0.0)
        while env.agents:
            actions = policy.act(obs, explore=False)
            obs, rewards, terms, truncs, infos = env.step({a: actions[a] for a in env.agents})
            for a, r in rewards.items():
                n[a] += float(r)
                c[a] += float(infos[a][CLEAN_KEY])
            if any(bool(terms[a]) or bool(truncs[a]) for a in rewards):
                break
        for a in env.possible_agents:
            clean[a].append(c[a])
            noisy[a].append(n[a])
    return {"clean": clean, "noisy": noisy, "episodes": episodes, "seed": seed}


def team_scores(per_agent: Mapping[str, Sequence[float]]) -> dict[str, float]:
    """``good``: the good agents' mean return; ``adversary``: the adversaries' (if any)."""
    good = [float(np.mean(v)) for a, v in per_agent.items() if is_good(a)]
    bad = [float(np.mean(v)) for a, v in per_agent.items() if not is_good(a)]
    out = {"good": float(np.mean(good))}
    if bad:
        out["adversary"] = float(np.mean(bad))
    return out


def train_noise_job(name: str, seed: int, s: NoiseSettings) -> dict[str, Any]:
    """Train one grid job (``name`` from :func:`job_name`) and evaluate it."""
    torch.set_num_threads(1)
    scenario, lam, method = parse_job(name)
    env = make_noisy_env(scenario, lam, s.width, seed=seed + NOISE_SEED_OFFSET)
    learner = build_learner(method, env, seed, s)
    curve_env = make_noisy_env(scenario, lam, s.width)

    def curve_point(lrn: Any) -> dict[str, float]:
        ev = evaluate_noisy(lrn, curve_env, s.curve_episodes, s.eval_seed + 500_000)
        return team_scores(ev["clean"])

    curve = EvalCallback(curve_point, every=s.curve_every)
    t0, c0 = time.perf_counter(), time.process_time()
    train(learner, env, s.steps, callbacks=[curve])
    train_s = time.perf_counter() - t0
    # CPU seconds as well as wall: on a shared machine only the former measures the job.
    train_cpu = time.process_time() - c0
    if s.out:
        learner.save(job_dir(s.out, name, seed) / "final.pt", include_buffer=False)
    ev = evaluate_noisy(learner, make_noisy_env(scenario, lam, s.width), s.eval_episodes,
                        s.eval_seed)  # fmt: skip
    return {
        "scenario": scenario, "lam": lam, "algo": method, "radius": s.width * lam,
        "clean": team_scores(ev["clean"]), "noisy": team_scores(ev["noisy"]),
        "per_agent": {k: {a: float(np.mean(v)) for a, v in ev[k].items()} for k in ("clean", "noisy")},
        "curve": [{"step": st, **{k.removeprefix("eval/"): v for k, v in r.items()}}
                  for st, r in curve.history],
        "train_seconds": train_s, "train_cpu_seconds": train_cpu, "updates": learner.updates,
        "env_steps": learner.global_step,
    }  # fmt: skip


def summarise_grid(
    results: Sequence[Mapping[str, Any]], reference: str = "maddpg"
) -> dict[str, Any]:
    """Per (scenario, lambda, method): mean over seeds ± 95% t-interval of the clean and
    noisy scores and of the training minutes; per other method a paired test of it
    minus ``reference`` over the seeds both have."""
    cells: dict[tuple[str, float], dict[str, dict[int, Mapping[str, Any]]]] = {}
    for r in results:
        cells.setdefault((r["scenario"], float(r["lam"])), {}).setdefault(r["algo"], {})[
            int(r["seed"])
        ] = r
    out: dict[str, Any] = {}
    for (scen, lam), by_method in sorted(cells.items()):
        cell: dict[str, Any] = {"methods": {}, "paired": {}}
        first = next(iter(next(iter(by_method.values())).values()))
        keys = [(e, t) for e in ("clean", "noisy") for t in first["clean"]]
        for m, runs in by_method.items():
            row: dict[str, Any] = {
                f"{e}/{t}": mean_ci95([r[e][t] for r in runs.values()]) for e, t in keys
            }
            row["train_minutes"] = mean_ci95([r["train_seconds"] / 60 for r in runs.values()])
            cpu = [r["train_cpu_seconds"] / 60 for r in runs.values() if "train_cpu_seconds" in r]
            row["train_cpu_minutes"] = mean_ci95(cpu) if len(cpu) == len(runs) else None
            row["seeds"] = sorted(runs)
            cell["methods"][m] = row
        ref = by_method.get(reference, {})
        for m, runs in by_method.items():
            shared = sorted(set(runs) & set(ref))
            if m == reference or not shared:
                continue
            cell["paired"][m] = {
                f"{e}/{t}": paired_test(
                    [runs[s][e][t] for s in shared], [ref[s][e][t] for s in shared]
                )
                for e, t in keys
            }
        out.setdefault(scen, {})[f"{lam:g}"] = cell
    return out
