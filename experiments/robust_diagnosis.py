"""What a trained robust learner's parts get right: its term critic and its nature.

For every robust run of an :mod:`experiments.mpe_experiment` output (``robust_s<seed>/
final.pt``), this plays episodes with the trained actors and, at every step of every
uncertain agent, compares:

* the **term critic** ``T_i(x, a)`` (the expected reward terms of the joint action,
  what nature optimises against) with the terms the env returned: bias and RMSE per
  term. mpe2 is deterministic, so with deterministic actors ``E[t | s, a]`` *is* the
  realised ``t`` and any difference is the critic's error;
* **nature's weighting** ``pi^0_i(x)`` (or, without a nature network, the
  closed-form choice of its ``nature_mode``) with the exact worst weighting of the
  realised terms: its mean weights, which vertex is the exact worst how often, and
  the reward nature charges against the exact worst reward (what a perfect nature
  would charge), as a gap in % of the latter.

Episodes are played twice: deterministic (what the evaluation scores) and with the
training's exploration noise (the states and actions the critics learned from). The
output is JSON on stdout and in ``OUT/diagnosis.json``.

    python -m experiments.robust_diagnosis runs/spread_25k --seeds 3 --episodes 20
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np
import torch

from experiments.mpe_experiment import ENV_KW, make_env, weight_sets
from robust_marl.common.mpe_terms import MPETerms
from robust_marl.robust.experiments import job_dir
from robust_marl.robust.learner import RobustMADDPG
from robust_marl.robust.weight_sets import HullWeightSet


def record(
    learner: RobustMADDPG, env: MPETerms, episodes: int, seed: int, explore: bool
) -> dict[str, Any]:
    """Per step: the centralised input, the joint unit action and each agent's terms."""
    xs: list[np.ndarray] = []
    acts: list[np.ndarray] = []
    terms: dict[str, list[list[float]]] = {a: [] for a in env.possible_agents}
    names = env.term_names
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + k)
        while env.agents:
            unit = learner.act_unit(obs, explore=explore)
            xs.append(np.asarray(env.state(), np.float32).reshape(-1))
            acts.append(np.concatenate([unit[a] for a in learner.agents]).astype(np.float32))
            env_act = {a: learner.scalers[a].to_env(unit[a]) for a in env.agents}
            obs, _, done, trunc, infos = env.step(env_act)
            for a in env.possible_agents:
                t = infos[a][learner.config.terms_key]
                terms[a].append([float(t[n]) for n in names])
            if any(done.values()) or any(trunc.values()):
                break
    return {
        "x": np.stack(xs),
        "a": np.stack(acts),
        "terms": {a: np.asarray(v) for a, v in terms.items()},
    }


def _error(term: np.ndarray, err: np.ndarray) -> dict[str, float | None]:
    """Mean term, the critic's bias and RMSE, and its RMSE where the term is non-zero."""
    nonzero = term != 0
    return {
        "mean_term": float(term.mean()),
        "bias": float(err.mean()),
        "rmse": float(np.sqrt((err**2).mean())),
        "rmse_where_nonzero": float(np.sqrt((err[nonzero] ** 2).mean())) if nonzero.any() else None,
    }


def diagnose(learner: RobustMADDPG, env: MPETerms, data: dict[str, Any]) -> dict[str, Any]:
    sets = weight_sets(env.scenario, env.possible_agents)
    x = torch.from_numpy(data["x"])
    a = torch.from_numpy(data["a"])
    out: dict[str, Any] = {}
    for agent, ws in sets.items():
        t = data["terms"][agent]
        w_exact, worst = ws.worst_case(t)
        tc = learner.term_critics.get(agent)  # none with nature_mode = "per_sample"
        with torch.no_grad():
            pred = None if tc is None else tc([x], a).double().numpy()
            mode = learner.config.nature_mode
            if mode == "network":
                w_nat = learner.natures[agent]([x]).double().numpy()
        if mode == "exact":  # the worst case of the term critic at these actions
            assert pred is not None
            w_nat = ws.worst_case(pred)[0]
        elif mode == "soft_min":  # its softmax-weighted version
            assert pred is not None and isinstance(ws, HullWeightSet)
            w_nat = ws.soft_worst_case(pred, learner.config.nature_temperature)[0]
        elif mode == "per_sample":
            w_nat = w_exact
        charged = np.sum(w_nat * t, axis=1)
        verts = np.stack(list(ws.points().values()))
        exact = np.argmin(((w_exact[:, None, :] - verts[None]) ** 2).sum(-1), axis=1)
        names = list(ws.points())
        out[agent] = {
            "steps": len(t),
            "term_critic": None
            if pred is None
            else {n: _error(t[:, j], pred[:, j] - t[:, j]) for j, n in enumerate(ws.term_names)},
            "nature": {
                "mean_weights": dict(zip(ws.term_names, w_nat.mean(axis=0).tolist(), strict=True)),
                "exact_vertex_share": {n: float(np.mean(exact == i)) for i, n in enumerate(names)},
                "charged_per_step": float(charged.mean()),
                "exact_worst_per_step": float(worst.mean()),
                # How much less nature charges than a perfect one, % of the exact worst.
                "gap_to_exact_pct": float(
                    100 * (charged.mean() - worst.mean()) / abs(worst.mean())
                ),
                "nominal_per_step": float((t @ ws.nominal).mean()),
            },
        }
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("run", help="an experiments.mpe_experiment --out directory")
    p.add_argument("--scenario", default="simple_spread", choices=sorted(ENV_KW))
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--seed", type=int, default=123_000, help="first reset seed")
    p.add_argument("--method", default="robust")
    args = p.parse_args()
    torch.set_num_threads(1)
    report: dict[str, Any] = {"run": args.run, "scenario": args.scenario, "seeds": {}}
    for s in range(args.seeds):
        path = job_dir(args.run, args.method, s) / "final.pt"
        if not path.is_file():
            raise SystemExit(f"{path} does not exist: train the run first")
        learner = RobustMADDPG.from_checkpoint(path, make_env(args.scenario, "robust"))
        env = MPETerms(args.scenario, **ENV_KW[args.scenario])
        report["seeds"][s] = {
            mode: diagnose(learner, env, record(learner, env, args.episodes, args.seed, explore))
            for mode, explore in (("deterministic", False), ("exploring", True))
        }
    text = json.dumps(report, indent=1)
    (Path(args.run) / "diagnosis.json").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
