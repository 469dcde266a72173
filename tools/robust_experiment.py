"""Racing experiment of issue 5: MADDPG vs robust MADDPG when the reward changes.

Stage 3, two cars on their state vectors, critics (and natures) on the
god-camera ``state()``. The env, the learner hyper-parameters and the
uncertainty set come from the presets ``stage3_multicar_maddpg`` /
``stage3_multicar_robust`` (a hull of three arena rewards, progress-heavy,
centre-line-heavy and collision-averse, plus the nominal reward); only the
budget is set here. Both methods get the same env steps and updates, for
``--seeds`` seeds each. Every trained pair of policies is then scored by
:func:`robust_marl.robust.evaluation.robust_evaluate` on the same evaluation
episodes: nominal return, each arena's return, the worst arena (worst fixed
reward of the hull), the exact state-dependent worst case and a nature
trained against the frozen policies, plus completion % and collisions.

Per seed a number is the mean over evaluation episodes and both cars; the
table gives the mean over seeds and a 95% Student-t interval (n = seeds).

    .venv/bin/python tools/robust_experiment.py [--steps 15000] [--seeds 3] [--jobs 2]
        [--batch-size 128] [--out runs/robust_experiment]

The defaults should take about 30-40 minutes on this 2-core machine (two runs
at a time; with the presets of 00:40 UTC, 256x256 networks and an update per
step, about 30 ms (MADDPG) and 45 ms (robust) per env step once updates start,
while other work shares the CPU). ``--steps 5000`` took about 8 minutes.

Writes ``results.json``, ``table.md`` and ``plot.png`` under ``--out`` and
prints the JSON summary.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time
import tomllib
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np
import torch

from racing import make_env
from racing.rewards.terms import TERM_NAMES
from robust_marl.algos.maddpg import MADDPG, MADDPGConfig
from robust_marl.common.training import MetricsLogger, train
from robust_marl.robust.evaluation import mean_ci95, robust_evaluate
from robust_marl.robust.learner import RobustMADDPG, RobustMADDPGConfig
from robust_marl.robust.weight_sets import make_weight_set

ROOT = Path(__file__).resolve().parent.parent
PRESETS = {
    "maddpg": ROOT / "presets" / "stage3_multicar_maddpg.toml",
    "robust": ROOT / "presets" / "stage3_multicar_robust.toml",
}
INFO_KEYS = ("completion_pct", "crash_count", "offtrack_count")


def read_presets() -> dict[str, dict[str, Any]]:
    """Both presets, read once when the experiment starts (every run uses this snapshot,
    so editing a preset during the experiment cannot mix settings between runs)."""
    out = {}
    for method, path in PRESETS.items():
        with path.open("rb") as fh:
            out[method] = tomllib.load(fh)
    if out["maddpg"]["env"] != out["robust"]["env"]:
        raise ValueError("the maddpg and robust presets must use the same env")
    return out


def env_options(args: argparse.Namespace) -> dict[str, Any]:
    """The presets' env, with this run's episode length."""
    opts = dict(args.presets["robust"]["env"])
    opts["max_steps"] = args.episode_steps
    return opts


def uncertainty(args: argparse.Namespace) -> dict[str, Any]:
    return dict(args.presets["robust"]["learner"]["uncertainty"])


def build_learner(method: str, env: Any, seed: int, args: argparse.Namespace) -> MADDPG:
    opts = {k: v for k, v in args.presets[method]["learner"].items() if k != "name"}
    maddpg_fields = {f.name for f in dataclasses.fields(MADDPGConfig)}
    common = {k: v for k, v in opts.items() if k in maddpg_fields}
    common["seed"] = seed
    common["batch_size"] = args.batch_size
    if method == "maddpg":
        # Every MADDPG setting of the robust run (rates, TD3's fixes, sizes): the only
        # difference is the reward model.
        robust_opts = args.presets["robust"]["learner"]
        common.update({k: v for k, v in robust_opts.items() if k in maddpg_fields})
        common["seed"] = seed
        common["batch_size"] = args.batch_size
        return MADDPG.from_env(env, MADDPGConfig(**common))
    extra = {k: v for k, v in opts.items() if k not in maddpg_fields}
    cfg = RobustMADDPGConfig(
        **common, **extra, term_names=TERM_NAMES, nominal_weights=env_options(args)["reward"]
    )
    return RobustMADDPG.from_env(env, cfg)


def run_one(method: str, seed: int, args: argparse.Namespace) -> dict[str, Any]:
    """Train one learner, then evaluate it robustly; returns the evaluation table."""
    torch.set_num_threads(1)
    out = Path(args.out) / f"{method}_s{seed}"
    out.mkdir(parents=True, exist_ok=True)
    env = make_env("multicar", **env_options(args))
    learner = build_learner(method, env, seed, args)
    (out / "metrics.jsonl").unlink(missing_ok=True)
    logger = MetricsLogger(every=args.log_every, path=out / "metrics.jsonl")
    t0 = time.perf_counter()
    train(learner, env, args.steps, callbacks=[logger])
    train_s = time.perf_counter() - t0
    learner.save(out / "final.pt", include_buffer=False)
    env.close()
    ws = make_weight_set(uncertainty(args), TERM_NAMES, env_options(args)["reward"])
    eval_env: Any = make_env("multicar", **env_options(args))
    t1 = time.perf_counter()
    result = robust_evaluate(
        learner, eval_env, dict.fromkeys(eval_env.possible_agents, ws),
        episodes=args.eval_episodes, seed=args.eval_seed, nature_episodes=args.nature_episodes,
        nature_seed=args.eval_seed + 10_000, nature_steps=args.nature_steps,
        info_keys=INFO_KEYS, torch_seed=seed,
    )  # fmt: skip
    eval_env.close()
    result.update(
        method=method, seed=seed, train_seconds=train_s, eval_seconds=time.perf_counter() - t1,
        updates=learner.updates, steps=learner.global_step,
        curve=[
            {"step": r["global_step"], "return": r.get("charts/episodic_return")}
            for r in logger.rows
        ],
    )  # fmt: skip
    (out / "eval.json").write_text(json.dumps(result, indent=1))
    return result


def per_seed_value(result: dict[str, Any], metric: str) -> float:
    """Mean over cars of one metric (``nominal``, ``points/<name>``, ``info/<key>``, ...)."""
    vals = []
    for row in result["agents"].values():
        if metric.startswith("points/"):
            vals.append(row["points"][metric.split("/", 1)[1]]["mean"])
        elif metric.startswith("info/"):
            vals.append(row["info"][metric.split("/", 1)[1]])
        else:
            vals.append(row[metric]["mean"])
    return float(np.mean(vals))


def summarise(results: list[dict[str, Any]]) -> dict[str, Any]:
    points = sorted(next(iter(results[0]["agents"].values()))["points"])
    metrics = ["nominal", "worst_fixed", "stepwise_worst", "nature"]
    metrics += [f"points/{p}" for p in points] + [f"info/{k}" for k in INFO_KEYS]
    summary: dict[str, Any] = {}
    for method in ("maddpg", "robust"):
        rs = [r for r in results if r["method"] == method]
        summary[method] = {m: mean_ci95([per_seed_value(r, m) for r in rs]) for m in metrics}
        summary[method]["seeds"] = [r["seed"] for r in rs]
        summary[method]["train_minutes"] = mean_ci95([r["train_seconds"] / 60 for r in rs])
    return summary


LABELS = {
    "nominal": "nominal return",
    "worst_fixed": "worst arena (hull vertex) return",
    "stepwise_worst": "exact state-wise worst return",
    "nature": "trained-nature return",
    "info/completion_pct": "completion %",
    "info/crash_count": "collisions / episode",
    "info/offtrack_count": "off-track / episode",
}


def fmt(x: dict[str, Any]) -> str:
    half = "n/a" if x["ci95"] is None else f"{x['ci95']:.2f}"
    return f"{x['mean']:.2f} ± {half}"


def table_md(summary: dict[str, Any], args: argparse.Namespace) -> str:
    metrics = [m for m in summary["maddpg"] if isinstance(summary["maddpg"][m], dict)]
    metrics = [m for m in metrics if m not in ("train_minutes",)]
    lines = [
        f"Stage 3, 2 state cars, {args.steps} env steps per run (batch {args.batch_size}), "
        f"{len(summary['maddpg']['seeds'])} "
        f"seeds per method, {args.eval_episodes} evaluation episodes of at most "
        f"{args.episode_steps} steps; mean over seeds ± 95% t-interval half-width.",
        "",
        "| metric | MADDPG (nominal reward) | robust MADDPG (hull) |",
        "|---|---|---|",
    ]
    for m in metrics:
        label = LABELS.get(m, m.replace("points/", "arena: "))
        lines.append(f"| {label} | {fmt(summary['maddpg'][m])} | {fmt(summary['robust'][m])} |")
    return "\n".join(lines) + "\n"


def plot(summary: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    returns = [m for m in summary["maddpg"] if m in LABELS and not m.startswith("info/")]
    returns += [m for m in summary["maddpg"] if m.startswith("points/")]
    infos = [m for m in summary["maddpg"] if m.startswith("info/")]
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.5), gridspec_kw={"width_ratios": [3, 1]})
    for ax, ms in ((axes[0], returns), (axes[1], infos)):
        x = np.arange(len(ms))
        for k, (method, color) in enumerate((("maddpg", "tab:blue"), ("robust", "tab:orange"))):
            means = [summary[method][m]["mean"] for m in ms]
            errs = [summary[method][m]["ci95"] or 0.0 for m in ms]
            ax.bar(x + (k - 0.5) * 0.38, means, 0.38, yerr=errs, capsize=3, color=color,
                   label="MADDPG" if method == "maddpg" else "robust MADDPG")  # fmt: skip
        ax.set_xticks(x)
        ax.set_xticklabels(
            [LABELS.get(m, m.replace("points/", "arena: ")) for m in ms],
            rotation=30, ha="right", fontsize=8,
        )  # fmt: skip
        ax.axhline(0, color="k", lw=0.5)
    axes[0].set_ylabel("episode return (mean over seeds, 95% CI)")
    axes[0].legend()
    axes[0].set_title("Returns under the nominal, each arena's and the worst-case reward")
    axes[1].set_title("Race statistics")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=15_000, help="env steps per training run")
    p.add_argument(
        "--batch-size", type=int, default=128, help="replay batch (the presets say 256; "
        "128 halves the update cost on this 2-core machine)",
    )  # fmt: skip
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--jobs", type=int, default=2, help="training runs in parallel (processes)")
    p.add_argument("--episode-steps", type=int, default=300, help="env max_steps per episode")
    p.add_argument("--eval-episodes", type=int, default=5)
    p.add_argument("--nature-episodes", type=int, default=5)
    p.add_argument("--nature-steps", type=int, default=300)
    p.add_argument("--eval-seed", type=int, default=50_000)
    p.add_argument("--log-every", type=int, default=2_000)
    p.add_argument("--out", default="runs/robust_experiment")
    p.add_argument(
        "--summarise-only", action="store_true",
        help="no training: rebuild results.json, table.md and plot.png from the runs' eval.json",
    )  # fmt: skip
    args = p.parse_args()
    if args.seeds < 1 or args.steps < 1:
        raise SystemExit("--seeds and --steps must be >= 1")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    args.presets = read_presets()
    jobs = [(m, s) for s in range(args.seeds) for m in ("maddpg", "robust")]
    t0 = time.perf_counter()
    if args.summarise_only:
        found = [out / f"{m}_s{s}" / "eval.json" for m, s in jobs]
        results = [json.loads(f.read_text()) for f in found if f.is_file()]
        if not {r["method"] for r in results} >= {"maddpg", "robust"}:
            raise SystemExit(f"--summarise-only: need eval.json of both methods under {out}")
        args.steps = int(results[0]["steps"])
    else:
        with ProcessPoolExecutor(max_workers=args.jobs) as pool:
            futures = [pool.submit(run_one, m, s, args) for m, s in jobs]
            results = [f.result() for f in futures]
    summary = summarise(results)
    summary["wall_minutes"] = (time.perf_counter() - t0) / 60
    summary["args"] = vars(args)
    (out / "results.json").write_text(json.dumps({"summary": summary, "runs": results}, indent=1))
    (out / "table.md").write_text(table_md(summary, args))
    plot(summary, out / "plot.png")
    print(json.dumps(summary, indent=1))
    print(table_md(summary, args))


if __name__ == "__main__":
    main()
