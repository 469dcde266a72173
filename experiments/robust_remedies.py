"""Several runs of the robust learner side by side (:mod:`experiments.mpe_experiment`,
or :mod:`experiments.robust_experiment` ones, whose other methods are ignored).

Each run directory holds a robust learner variant (``robust_s<seed>``) and the same
MADDPG jobs (``maddpg_s<seed>``, linked from one run). The table has one row for
MADDPG and one per variant: the mean over seeds ± 95% interval of each measure, and
paired tests by seed of the variant minus MADDPG and minus a reference variant (the
default learner), on the seeds both have.

    python -m experiments.robust_remedies default=runs/why/base slow=runs/why/lr \\
        --reference default --seeds 5 --out runs/why/remedies
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from experiments.reporting import finished_results, interval_cell, per_seed
from robust_marl.robust.experiments import summarise, write_json

#: The measures compared, and their column heads.
MEASURES = {
    "nominal": "nominal return",
    "worst_fixed": "worst fixed arena",
    "stepwise_worst": "exact state-wise worst",
}


def collect(runs: Mapping[str, Path], seeds: int) -> list[dict[str, Any]]:
    """MADDPG's results from the first run, each run's robust results under its label."""
    out: list[dict[str, Any]] = []
    first = next(iter(runs.values()))
    out += finished_results(first, [("maddpg", s) for s in range(seeds)])
    for label, run in runs.items():
        for r in finished_results(run, [("robust", s) for s in range(seeds)]):
            out.append({**r, "method": label})
    return out


def compare(results: Sequence[Mapping[str, Any]], labels: Sequence[str], reference: str) -> dict:
    """Means and intervals, and the paired tests of every variant against MADDPG and
    against ``reference`` (as variant minus the other)."""
    methods = ["maddpg", *labels]
    by_maddpg = summarise(results, methods, list(MEASURES), per_seed, reference="maddpg")
    by_ref = summarise(results, methods, list(MEASURES), per_seed, reference=reference)
    return {
        "methods": by_maddpg["methods"],
        "minus_maddpg": {m: _negated(t) for m, t in by_maddpg["paired"].items()},
        f"minus_{reference}": {m: _negated(t) for m, t in by_ref["paired"].items()},
    }


def _negated(tests: Mapping[str, Any]) -> dict[str, Any]:
    """``summarise``'s paired tests are reference minus method; turn them round."""
    out = {}
    for k, t in tests.items():
        d = dict(t["diff"])
        d["mean"] = -d["mean"]
        out[k] = {"diff": d, "p": t["p"]}
    return out


def _test_cell(t: Mapping[str, Any] | None) -> str:
    if t is None:
        return "-"
    d = t["diff"]
    half = "n/a" if d["ci95"] is None else f"{d['ci95']:.2f}"
    p = "=n/a" if t["p"] is None else "<0.001" if t["p"] < 0.001 else f"={t['p']:.3f}"
    return f"{d['mean']:+.2f} ± {half} (p{p})"


def table(summary: Mapping[str, Any], names: Mapping[str, str], reference: str) -> str:
    """Markdown: the measures per row; then the paired differences, against MADDPG and
    against ``reference``, of each measure."""
    heads = list(MEASURES.values())
    means = [
        "| robust learner | seeds | " + " | ".join(heads) + " |",
        "|" + "---|" * (len(heads) + 2),
    ]
    diffs = [
        "| robust learner | against | " + " | ".join(heads) + " |",
        "|" + "---|" * (len(heads) + 2),
    ]
    for m, row in summary["methods"].items():
        name = names.get(m, m)
        cells = [interval_cell(row[k]) for k in MEASURES]
        means.append(f"| {name} | {len(row['seeds'])} | " + " | ".join(cells) + " |")
        for part, other in (("minus_maddpg", "MADDPG"), (f"minus_{reference}", reference)):
            if m == "maddpg":
                break
            tests = summary[part].get(m)
            if tests:
                cells = [_test_cell(tests[k]) for k in MEASURES]
                diffs.append(f"| {name} | − {other} | " + " | ".join(cells) + " |")
    return (
        "\n".join(means)
        + "\n\nPaired by seed, variant minus the other:\n\n"
        + "\n".join(diffs)
        + "\n"
    )


def parse_runs(items: Sequence[str]) -> dict[str, Path]:
    """``LABEL=RUN_DIR`` pairs, in order; one line on a bad one."""
    runs: dict[str, Path] = {}
    for item in items:
        label, eq, path = item.partition("=")
        if not eq or not label or label == "maddpg":
            raise SystemExit(f"{item!r}: expected LABEL=RUN_DIR with a label other than maddpg")
        if not Path(path).is_dir():
            raise SystemExit(f"{item!r}: {path} is not a run directory")
        runs[label] = Path(path)
    return runs


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("runs", nargs="+", metavar="LABEL=RUN_DIR")
    p.add_argument("--reference", required=True, help="the label of the default learner's run")
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--out", required=True, help="a folder for remedies.json and remedies.md")
    args = p.parse_args()
    runs = parse_runs(args.runs)
    if args.reference not in runs:
        raise SystemExit(f"--reference {args.reference!r}: not one of the labels {list(runs)}")
    results = collect(runs, args.seeds)
    summary = compare(results, list(runs), args.reference)
    text = table(summary, {"maddpg": "MADDPG (reference)"}, args.reference)
    out = Path(args.out)
    write_json(
        out / "remedies.json",
        {"runs": {k: str(v) for k, v in runs.items()}, "summary": summary, "per_seed": [
            {"method": r["method"], "seed": r["seed"], **{k: per_seed(r, k) for k in MEASURES}}
            for r in results
        ]},
    )  # fmt: skip
    (out / "remedies.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
