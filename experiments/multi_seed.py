"""How a multi-seed experiment runs from its command line: the options every one
takes (seeds, parallel or Ray jobs, evaluation episodes and seeds, cross-play, the
output folder, ``--summarise-only``), the (method, seed) training jobs run or
collected, the cross-play jobs of one seed's runs, and the files it leaves
(``results.json``, ``table.md``, ``plot.png``), and finished jobs of an earlier run
linked in (:func:`jobs_to_link`), so that a run can train one method and take the
others' jobs from a run that already has them.

An experiment supplies its own settings, its ``train_job(method, seed, settings)``
and ``cross_job("row~col", seed, settings)`` (plain functions, so any dispatcher
can run them), its measures and its table's head; what the reports hold is
:mod:`experiments.reporting`'s.
"""

from __future__ import annotations

import argparse
import json
import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from experiments.reporting import cross_play_table, finished_results, per_seed, plot_methods
from robust_marl.robust.experiments import MixedTeam, job_dir, run_jobs, summarise, write_json

Job = Callable[[str, int, Any], dict[str, Any]]


def add_job_arguments(
    p: argparse.ArgumentParser, *, jobs: int, eval_episodes: int, eval_seed: int
) -> None:
    """The options of every experiment: seeds, how the jobs run, how they are scored."""
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--jobs", type=int, default=jobs, help="(method, seed) jobs in parallel")
    p.add_argument(
        "--ray",
        nargs="?",
        const="local",
        metavar="ADDRESS",
        help="each job a Ray task instead (local cluster, or 'auto' / HEAD:PORT); --jobs unused",
    )
    p.add_argument("--cpus-per-job", type=float, default=1.0, help="with --ray: CPUs per job")
    p.add_argument("--eval-episodes", type=int, default=eval_episodes)
    p.add_argument("--nature-episodes", type=int, default=eval_episodes)
    p.add_argument("--nature-steps", type=int, default=300)
    p.add_argument("--eval-seed", type=int, default=eval_seed)
    p.add_argument("--cross-play", action="store_true", help="also mixed teams of methods")
    p.add_argument("--summarise-only", action="store_true")


def _run(job: Job, jobs: list[tuple[str, int]], settings: Any, out: Path, args: Any) -> list[Any]:
    return run_jobs(
        job, jobs, settings, out, args.jobs, ray=args.ray, cpus_per_job=args.cpus_per_job
    )


def train_results(
    train_job: Job, methods: Sequence[str], settings: Any, out: Path, args: argparse.Namespace
) -> list[dict[str, Any]]:
    """Every (method, seed) job's result: run (finished ones are reused), or with
    ``--summarise-only`` only those already finished."""
    jobs = [(m, seed) for seed in range(args.seeds) for m in methods]
    if args.summarise_only:
        return finished_results(out, jobs)
    return _run(train_job, jobs, settings, out, args)


def cross_play(
    cross_job: Job,
    methods: Sequence[str],
    settings: Any,
    out: Path,
    args: argparse.Namespace,
    measures: Sequence[str],
) -> dict[str, Any]:
    """Every ordered pair ``row~col`` of two methods on every seed, summarised on
    ``measures`` (no paired tests: the pairs share no reference)."""
    pairs = [f"{a}~{b}" for a in methods for b in methods if a != b]
    jobs = [(pair, seed) for seed in range(args.seeds) for pair in pairs]
    cross = _run(cross_job, jobs, settings, out / "cross", args)
    ran = [pair for pair in pairs if any(r["method"] == pair for r in cross)]
    summary = summarise(cross, ran, list(measures), per_seed, reference=ran[0])
    summary.pop("paired")
    return summary


def mixed_team(
    pair: str,
    seed: int,
    out: str,
    checkpoint: str,
    load: Callable[[str, Path], Any],
    row_agents: Sequence[str],
    agents: Sequence[str],
) -> MixedTeam:
    """The team of cross-play ``row~col``: ``row_agents`` from ``row``'s run of this
    seed, the other agents from ``col``'s; ``load(method, path)`` reads a checkpoint."""
    row, col = pair.split("~")
    learners = {m: load(m, job_dir(out, m, seed) / checkpoint) for m in (row, col)}
    return MixedTeam({a: learners[row if a in row_agents else col] for a in agents})


def jobs_to_link(
    source: Path, out: Path, jobs: Sequence[tuple[str, int]], *, required: bool, flag: str
) -> list[tuple[Path, Path]]:
    """The ``(source job, out job)`` folders to link of ``jobs`` finished under ``source``
    (a ``result.json``); with ``required`` every one of them must be, else one line
    (``flag`` names the option). Nothing is written: check every job before linking any.

    A job folder of ``out`` that already links to its ``source`` job (a resumed run) is
    left out; one that holds anything else is one line, as it is not the earlier run's.
    """
    pairs, missing = [], []
    for method, seed in jobs:
        src, dst = job_dir(source, method, seed), job_dir(out, method, seed)
        if not (src / "result.json").is_file():
            missing.append(src.name)
            continue
        if dst.is_symlink() and dst.resolve() == src.resolve():
            continue
        if dst.exists() or dst.is_symlink():
            raise SystemExit(f"{flag}: {dst} already exists and is not a link to {src}")
        pairs.append((src, dst))
    if required and missing:
        raise SystemExit(f"{flag}: {source} has no finished job {', '.join(missing)}")
    return pairs


def link_jobs(pairs: Sequence[tuple[Path, Path]]) -> None:
    """Link each ``(source job, out job)`` pair of :func:`jobs_to_link` by a relative path
    (the two runs can move together); the run then loads their results as its own."""
    for src, dst in pairs:
        dst.parent.mkdir(parents=True, exist_ok=True)
        dst.symlink_to(os.path.relpath(src.absolute(), dst.parent.absolute()))


def scored(result: dict[str, Any]) -> dict[str, Any]:
    """An evaluation's result as a job returns it (its seed named ``eval_seed``)."""
    result["eval_seed"] = result.pop("seed")
    return result


def write_report(
    out: Path,
    meta: Mapping[str, Any],
    summary: dict[str, Any],
    cross_summary: dict[str, Any] | None,
    results: list[dict[str, Any]],
    table: str,
    bars: tuple[Mapping[str, str], str],
) -> None:
    """``results.json``, ``table.md`` and ``plot.png`` (``bars``: the measures drawn and
    the title); the table and the meta (without a preset snapshot) are printed too."""
    write_json(
        out / "results.json",
        {"meta": meta, "summary": summary, "cross_play": cross_summary, "runs": results},
    )
    (out / "table.md").write_text(table)
    labels, title = bars
    plot_methods(summary, labels, out / "plot.png", title)
    print(table)
    print(json.dumps({k: v for k, v in meta.items() if k != "preset"}, indent=1))


def cross_table(head: str, cross_summary: Mapping[str, Any], labels: Mapping[str, str]) -> str:
    """The cross-play part of ``table.md``: ``head`` says who plays with whom."""
    return f"\nCross-play ({head}):\n\n" + cross_play_table(cross_summary["methods"], labels)
