"""Machinery of the robust experiments: resumable (method, seed) jobs, mixed teams,
per-seed summaries with 95% intervals and paired tests, a Markdown table.

An experiment is a list of jobs, each a plain function call ``fn(method, seed,
settings) -> dict`` (picklable, so a process pool, or any other dispatcher,
can run it). :func:`run_jobs` writes each job's result to
``out/<method>_s<seed>/result.json`` (atomically) and, run again on the same
``out``, loads the results already there instead of training again, so a
half-finished experiment resumes where it stopped.

Every number of a summary is first reduced to one value per seed (the mean
over evaluation episodes and agents), then given as the mean over seeds with a
95% Student-t interval; two methods are compared by a paired t-test over the
seeds they share (the same seed trains both on the same env seeds).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from robust_marl.errors import ConfigError
from robust_marl.robust.robust_scores import mean_ci95

__all__ = [
    "MixedTeam",
    "job_dir",
    "paired_test",
    "run_jobs",
    "summarise",
    "summary_table",
    "write_json",
]


def job_dir(out: str | os.PathLike[str], method: str, seed: int) -> Path:
    """Where the job ``(method, seed)`` keeps its files."""
    return Path(out) / f"{method}_s{seed}"


def write_json(path: Path, data: Any) -> None:
    """Write JSON atomically (a killed job never leaves half a result)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=1))
    os.replace(tmp, path)


def _run(
    fn: Callable[[str, int, Any], dict[str, Any]], method: str, seed: int, settings: Any
) -> dict[str, Any]:
    return {**fn(method, seed, settings), "method": method, "seed": seed}


def _run_and_store(
    fn: Callable[[str, int, Any], dict[str, Any]], method: str, seed: int, settings: Any, out: str
) -> dict[str, Any]:
    result = _run(fn, method, seed, settings)
    write_json(job_dir(out, method, seed) / "result.json", result)
    return result


def run_jobs(
    fn: Callable[[str, int, Any], dict[str, Any]],
    jobs: Sequence[tuple[str, int]],
    settings: Any,
    out: str | os.PathLike[str],
    n_jobs: int = 1,
    log: Callable[[str], None] = print,
    ray: str | None = None,
    cpus_per_job: float = 1.0,
) -> list[dict[str, Any]]:
    """Run every ``(method, seed)`` job not yet done under ``out``; all results in job order.

    ``n_jobs > 1`` runs them in that many processes. A job's result is kept
    only once the job returned, so a crash or Ctrl-C loses that job alone.
    ``ray`` (``"local"``, ``"auto"`` or the head's ``HOST:PORT``) runs each job as a
    Ray task with ``cpus_per_job`` CPUs instead, over every node of the cluster
    (:func:`robust_marl.common.ray_jobs.run_tasks`); this process writes each
    ``result.json`` as its job returns, so resuming works from here.
    """
    if n_jobs < 1:
        raise ConfigError(f"--jobs must be >= 1, got {n_jobs}")
    done: dict[tuple[str, int], dict[str, Any]] = {}
    todo = []
    for method, seed in jobs:
        path = job_dir(out, method, seed) / "result.json"
        if path.is_file():
            done[(method, seed)] = json.loads(path.read_text())
        else:
            todo.append((method, seed))
    log(f"{len(done)} of {len(jobs)} jobs already done under {out}; running {len(todo)}")
    if ray is not None:
        from robust_marl.common.ray_jobs import run_tasks

        address = None if ray == "local" else ray
        calls = [(fn, m, s, settings) for m, s in todo]
        for i, result in run_tasks(_run, calls, cpus_per_job, address):
            method, seed = todo[i]
            write_json(job_dir(out, method, seed) / "result.json", result)
            done[(method, seed)] = result
            log(f"done {method} seed {seed}")
    elif n_jobs == 1 or len(todo) <= 1:
        for method, seed in todo:
            done[(method, seed)] = _run_and_store(fn, method, seed, settings, str(out))
            log(f"done {method} seed {seed}")
    else:
        with ProcessPoolExecutor(max_workers=n_jobs) as pool:
            futures = {
                pool.submit(_run_and_store, fn, m, s, settings, str(out)): (m, s) for m, s in todo
            }
            for fut, key in futures.items():
                done[key] = fut.result()
                log(f"done {key[0]} seed {key[1]}")
    return [done[j] for j in jobs]


class MixedTeam:
    """A joint policy whose agents come from different learners (cross-play).

    ``members`` maps each agent to the learner that acts for it; every learner
    sees the whole joint observation and only its agents' actions are kept.
    """

    def __init__(self, members: Mapping[str, Any]) -> None:
        self.members = dict(members)

    def act(self, obs: Mapping[str, Any], explore: bool = False) -> dict[str, np.ndarray]:
        """Each learner acts once on the joint observation; only its own agents' actions count."""
        out: dict[str, np.ndarray] = {}
        by_learner: dict[int, list[str]] = {}
        learners: dict[int, Any] = {}
        for agent in obs:
            lrn = self.members[agent]
            by_learner.setdefault(id(lrn), []).append(agent)
            learners[id(lrn)] = lrn
        for key, agents in by_learner.items():
            acts = learners[key].act(obs, explore=explore)
            out.update({a: acts[a] for a in agents})
        return out


def paired_test(a: Sequence[float], b: Sequence[float]) -> dict[str, Any]:
    """Paired t-test of ``a - b`` over matched seeds: mean difference, its 95% interval, p."""
    x = np.asarray(a, np.float64) - np.asarray(b, np.float64)
    out = mean_ci95(x)
    p = None
    if x.size > 1:
        if np.all(x == x[0]):
            p = 1.0 if x[0] == 0 else 0.0
        else:
            p = float(stats.ttest_1samp(x, 0.0).pvalue)
    return {"diff": out, "p": p}


def summarise(
    results: Sequence[Mapping[str, Any]],
    methods: Sequence[str],
    metrics: Sequence[str],
    value: Callable[[Mapping[str, Any], str], float],
    reference: str,
) -> dict[str, Any]:
    """Per method and metric: mean over seeds with a 95% interval; and for every other
    method a paired test of ``reference`` minus it over the seeds both have."""
    per: dict[str, dict[int, Mapping[str, Any]]] = {m: {} for m in methods}
    for r in results:
        if r["method"] in per:
            per[r["method"]][int(r["seed"])] = r
    out: dict[str, Any] = {"methods": {}, "paired": {}}
    for m in methods:
        rows = per[m]
        out["methods"][m] = {
            k: mean_ci95([value(r, k) for r in rows.values()]) for k in metrics if rows
        }
        out["methods"][m]["seeds"] = sorted(rows)
    for m in methods:
        if m == reference:
            continue
        seeds = sorted(set(per[m]) & set(per[reference]))
        if not seeds:
            continue
        out["paired"][m] = {
            k: paired_test(
                [value(per[reference][s], k) for s in seeds], [value(per[m][s], k) for s in seeds]
            )
            for k in metrics
        }
    return out


def _fmt(x: Mapping[str, Any] | None, digits: int = 2) -> str:
    if not x:
        return "-"
    half = "n/a" if x["ci95"] is None else f"{x['ci95']:.{digits}f}"
    return f"{x['mean']:.{digits}f} ± {half}"


def summary_table(
    summary: Mapping[str, Any],
    labels: Mapping[str, str],
    method_labels: Mapping[str, str],
    reference: str,
) -> str:
    """Markdown: one row per metric, one column per method, then the paired tests of
    ``reference`` against each other method (difference ± 95% interval, p)."""
    methods = list(summary["methods"])
    others = [m for m in methods if m in summary["paired"]]
    head = ["metric", *(method_labels.get(m, m) for m in methods)]
    head += [
        f"{method_labels.get(reference, reference)} − {method_labels.get(m, m)} (p)" for m in others
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for k, label in labels.items():
        cells = [label] + [_fmt(summary["methods"][m].get(k)) for m in methods]
        for m in others:
            t = summary["paired"][m].get(k)
            p = "n/a" if t is None or t["p"] is None else f"{t['p']:.3f}"
            cells.append("-" if t is None else f"{_fmt(t['diff'])} (p={p})")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
