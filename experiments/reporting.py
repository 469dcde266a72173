"""What the multi-seed experiments report alike: one number per seed from a job's
result, the mean ± 95% interval cell, the cross-play table, the bar chart of every
method on every measure, the per-method training time, and the results of finished
jobs (for ``--summarise-only``).

A job's result has ``agents: {agent: row}``, where a row holds ``{metric: {"mean": x}}``,
``points: {arena: {"mean": x}}`` and optionally ``info: {key: x}`` (an evaluation's cells
also hold ``"std"``, the spread over its episodes); the summaries are
``robust_marl.robust.experiments.summarise``'s.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from robust_marl.robust.experiments import job_dir

#: The prefix naming a measure's spread over a job's evaluation episodes instead of its
#: mean (``std/nominal``, ``std/points/<arena>``).
SPREAD = "std/"


def per_seed(result: Mapping[str, Any], metric: str) -> float:
    """Mean over the scored agents of one metric (``nominal``, ``points/<arena>``,
    ``info/<key>``), or with the :data:`SPREAD` prefix of its standard deviation over
    the job's episodes (not for ``info/``: those are stored as means only)."""
    field = "std" if metric.startswith(SPREAD) else "mean"
    key = metric.removeprefix(SPREAD)
    vals = []
    for row in result["agents"].values():
        if key.startswith("info/"):
            if field == "std":
                raise ValueError(f"{metric!r}: info measures keep no per-episode spread")
            vals.append(row["info"][key.split("/", 1)[1]])
            continue
        cell = row["points"][key.split("/", 1)[1]] if key.startswith("points/") else row[key]
        if cell.get(field) is None:
            raise ValueError(
                f"{metric!r}: this result has no {field} (a spread needs >= 2 episodes, "
                "recorded by an evaluation that stores it)"
            )
        vals.append(cell[field])
    return float(np.mean(vals))


def interval_cell(x: Mapping[str, Any]) -> str:
    """``mean ± half-width`` of a 95% interval (``n/a`` with one seed)."""
    half = "n/a" if x["ci95"] is None else f"{x['ci95']:.2f}"
    return f"{x['mean']:.2f} ± {half}"


def cross_play_table(methods: Mapping[str, Mapping[str, Any]], labels: Mapping[str, str]) -> str:
    """Markdown: one row per team, one column per measure in ``labels``."""
    rows = ["| team | " + " | ".join(labels.values()) + " |", "|" + "---|" * (len(labels) + 1)]
    for team, vals in methods.items():
        rows.append(f"| {team} | " + " | ".join(interval_cell(vals[k]) for k in labels) + " |")
    return "\n".join(rows) + "\n"


def plot_methods(
    summary: Mapping[str, Any], labels: Mapping[str, str], path: Path, title: str
) -> None:
    """Bars of every method's mean over seeds (95% interval whiskers) on each measure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    methods = list(summary["methods"])
    keys = list(labels)
    fig, ax = plt.subplots(figsize=(12, 4.5))
    width = 0.8 / len(methods)
    x = np.arange(len(keys))
    for k, m in enumerate(methods):
        means = [summary["methods"][m][key]["mean"] for key in keys]
        errs = [summary["methods"][m][key]["ci95"] or 0.0 for key in keys]
        ax.bar(x + (k - (len(methods) - 1) / 2) * width, means, width, yerr=errs, capsize=3,
               label=m)  # fmt: skip
    ax.set_xticks(x)
    ax.set_xticklabels([labels[k] for k in keys], rotation=20, ha="right", fontsize=8)
    ax.set_ylabel("episode return (mean over seeds, 95% CI)")
    ax.set_title(title)
    ax.axhline(0, color="k", lw=0.5)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def train_minutes(results: Sequence[Mapping[str, Any]], methods: Iterable[str]) -> dict[str, float]:
    """Mean training minutes per method over its finished jobs."""
    out = {}
    for m in methods:
        secs = [r["train_seconds"] for r in results if r["method"] == m]
        if secs:
            out[m] = float(np.mean(secs) / 60)
    return out


def finished_results(
    out: str | os.PathLike[str], jobs: Iterable[tuple[str, int]]
) -> list[dict[str, Any]]:
    """The stored results of the jobs that finished (the others are skipped)."""
    paths = [job_dir(out, m, seed) / "result.json" for m, seed in jobs]
    return [json.loads(p.read_text()) for p in paths if p.is_file()]
