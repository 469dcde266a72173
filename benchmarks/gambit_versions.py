"""Do two pygambit versions give the same answers? Records one version's, or compares two.

Recording (``--out FILE``) runs, with whichever pygambit is importable, a fixed set of
seeded games through every Gambit call the solvers make and through the solvers above
them, and writes JSON:

* ``raw``: Gambit's own candidates, unpolished: ``enummixed`` (floating point and
  rational), ``lcp`` (both) and ``logit`` (``maxregret=1e-12``) on random two-player
  games of 2x2 to 6x6, a 10x10 (``lcp`` only) and degenerate ones (all zero, tied rows);
  ``logit`` and ``ipa`` on random three- and six-player games (the n-player solver's
  starts and its nature game), with ``maxregret=1e-6``; a method that reports no
  equilibrium gives an empty list;
* ``solvers``: ``solve_nash`` (method ``auto`` and each Gambit method),
  ``solve_robust_nash`` on two-player hull, box and ball games and
  ``solve_robust_nash_n_player`` on three-player ones: method, equilibria, selected
  profile, gap;

with each case's wall time and the load average (the machine may be shared).

Comparing (``--compare A B``) prints, per case, whether the two files found the same
number of equilibria, the largest difference of a probability between matched
equilibria (each of A's matched to B's nearest), and whether the solvers' methods agree.

    PYTHONPATH=. python -m benchmarks.gambit_versions --out pygambit16.json
    PYTHONPATH=. python -m benchmarks.gambit_versions --compare pygambit16.json pygambit17.json
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import os
import time
from collections.abc import Callable
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from robust_marl.games import MatrixGame, RobustMatrixGame, gambit_api, solve_nash
from robust_marl.games.robust_n_player import solve_robust_nash_n_player
from robust_marl.games.robust_nash import solve_robust_nash

Profiles = list[list[list[float]]]


def _two_player_games() -> dict[str, list[np.ndarray]]:
    games: dict[str, list[np.ndarray]] = {}
    for n in (2, 3, 4, 5, 6):
        for seed in range(4):
            rng = np.random.default_rng(100 * n + seed)
            games[f"random_{n}x{n}_seed{seed}"] = [rng.normal(size=(n, n)) for _ in range(2)]
    rng = np.random.default_rng(7)
    games["integer_4x4"] = [rng.integers(-3, 4, size=(4, 4)).astype(float) for _ in range(2)]
    games["all_zero_3x3"] = [np.zeros((3, 3)), np.zeros((3, 3))]
    games["tied_rows_3x3"] = [
        np.array([[1.0, 0.0, 2.0], [1.0, 0.0, 2.0], [0.0, 1.0, 0.0]]),
        np.array([[0.0, 1.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.0, 1.0]]),
    ]
    return games


def _many_player_games() -> dict[str, list[np.ndarray]]:
    games = {}
    for seed in range(3):
        rng = np.random.default_rng(300 + seed)
        games[f"random_2x2x2_seed{seed}"] = [rng.normal(size=(2, 2, 2)) for _ in range(3)]
        games[f"random_3x3x2_seed{seed}"] = [rng.normal(size=(3, 3, 2)) for _ in range(3)]
    rng = np.random.default_rng(400)
    # The nature game of a 3-player hull game: 3 agents and 3 vertex-choosing natures.
    agents = [rng.normal(size=(2, 2, 2, 3)) for _ in range(3)]
    full = (2, 2, 2, 3, 3, 3)
    payoffs = []
    for i, verts in enumerate(agents):
        idx: list[slice | None] = [None] * 3
        idx[i] = slice(None)
        payoffs.append(np.broadcast_to(verts[(..., *idx)], full).copy())
    games["nature_game_2x2x2_hull3"] = payoffs + [-p for p in payoffs]
    return games


def _candidates(payoffs: list[np.ndarray], method: str) -> dict[str, Any]:
    gbt = gambit_api.gambit()
    rational = method.endswith("_rational")
    arrays = [np.vectorize(Fraction, otypes=[object])(p) for p in payoffs] if rational else payoffs
    g = gambit_api.game_from_arrays(*arrays)
    solve: dict[str, Callable[[Any], Any]] = {
        "enummixed": lambda gg: gbt.nash.enummixed_solve(gg, rational=False),
        "enummixed_rational": lambda gg: gbt.nash.enummixed_solve(gg, rational=True),
        "lcp": lambda gg: gbt.nash.lcp_solve(gg, rational=False),
        "lcp_rational": lambda gg: gbt.nash.lcp_solve(gg, rational=True),
        "logit": lambda gg: gbt.nash.logit_solve(gg, maxregret=1e-12),
        "logit_start": lambda gg: gbt.nash.logit_solve(gg, maxregret=1e-6),
        "ipa": gbt.nash.ipa_solve,
    }
    res = solve[method](g)
    out: dict[str, Any] = {
        "equilibria": [
            [s.tolist() for s in gambit_api.profile_arrays(g, eq)]
            for eq in gambit_api.equilibria(res)
        ]
    }
    if hasattr(res, "reason"):  # pygambit 17's one-equilibrium methods say why they stopped
        out["reason"] = str(res.reason)
    return out


def _timed(fn: Callable[[], dict[str, Any]]) -> dict[str, Any]:
    t0 = time.perf_counter()
    try:
        out = fn()
    except Exception as exc:  # a failure is an answer too: recorded, and compared
        out = {"equilibria": [], "error": f"{type(exc).__name__}: {exc}"}
    return {**out, "seconds": time.perf_counter() - t0}


def _raw_cases() -> dict[str, dict[str, Any]]:
    cases: dict[str, dict[str, Any]] = {}
    for name, payoffs in _two_player_games().items():
        methods = ["lcp", "lcp_rational"]
        if payoffs[0].shape[0] <= 6:
            methods += ["enummixed", "enummixed_rational", "logit"]
        for m in methods:
            cases[f"{name}/{m}"] = _timed(lambda p=payoffs, m=m: _candidates(p, m))
    rng = np.random.default_rng(10)
    big = [rng.normal(size=(10, 10)) for _ in range(2)]
    for m in ("lcp", "lcp_rational"):
        cases[f"random_10x10/{m}"] = _timed(lambda m=m: _candidates(big, m))
    for name, payoffs in _many_player_games().items():
        for m in ("logit_start", "ipa"):
            cases[f"{name}/{m}"] = _timed(lambda p=payoffs, m=m: _candidates(p, m))
    return cases


def _nash_record(res: Any) -> dict[str, Any]:
    return {
        "method": res.method,
        "equilibria": [[s.tolist() for s in e.strategies] for e in res.equilibria],
        "selected": [s.tolist() for s in res.selected.strategies],
        "gap": float(res.selected.gap),
    }


def _robust_record(res: Any) -> dict[str, Any]:
    return {
        "method": res.method,
        "equilibria": [[s.tolist() for s in e.strategies] for e in res.equilibria],
        "selected": [s.tolist() for s in res.strategies],
        "gap": float(res.gap),
        "converged": bool(res.converged),
    }


def _robust_game(set_shape: str, shape: tuple[int, ...], seed: int) -> RobustMatrixGame:
    rng = np.random.default_rng(seed)
    nominal = MatrixGame([rng.normal(size=shape) for _ in shape])
    if set_shape == "box":
        return RobustMatrixGame.box(nominal, [rng.uniform(0, 0.3, size=shape) for _ in shape])
    if set_shape == "ball":
        return RobustMatrixGame.ball(nominal, 0.2)
    verts = [
        np.concatenate([p[None], p + 0.3 * rng.normal(size=(3, *shape))]) for p in nominal.payoffs
    ]
    return RobustMatrixGame.hull(nominal, verts)


def _solver_cases() -> dict[str, dict[str, Any]]:
    cases: dict[str, dict[str, Any]] = {}
    for name, payoffs in _two_player_games().items():
        game = MatrixGame(payoffs)
        for m in ("auto", "enummixed", "lcp"):
            cases[f"solve_nash/{name}/{m}"] = _timed(
                lambda g=game, m=m: _nash_record(solve_nash(g, method=m, selection="welfare"))
            )
    for name, payoffs in _many_player_games().items():
        if len(payoffs) == 3:
            game = MatrixGame(payoffs)
            cases[f"solve_nash/{name}/logit"] = _timed(
                lambda g=game: _nash_record(solve_nash(g, method="logit"))
            )
    for set_shape in ("hull", "box", "ball"):
        for seed in range(3):
            game2 = _robust_game(set_shape, (3, 3), 500 + seed)
            cases[f"solve_robust_nash/{set_shape}_3x3_seed{seed}"] = _timed(
                lambda g=game2: _robust_record(solve_robust_nash(g, find_all=True))
            )
            game3 = _robust_game(set_shape, (2, 2, 2), 600 + seed)
            cases[f"solve_robust_nash_n_player/{set_shape}_2x2x2_seed{seed}"] = _timed(
                lambda g=game3: _robust_record(solve_robust_nash_n_player(g))
            )
    return cases


def record(path: Path) -> None:
    t0 = time.perf_counter()
    out: dict[str, Any] = {
        "pygambit": importlib.metadata.version("pygambit"),
        "load_average_1min_start": os.getloadavg()[0],
        "raw": _raw_cases(),
        "solvers": _solver_cases(),
    }
    out["seconds"] = time.perf_counter() - t0
    out["load_average_1min_end"] = os.getloadavg()[0]
    path.write_text(json.dumps(out, indent=1) + "\n")
    print(
        f"{out['pygambit']}: {len(out['raw'])} raw and {len(out['solvers'])} solver cases in {out['seconds']:.1f} s"
    )


def _largest_difference(a: Profiles, b: Profiles) -> float:
    """Largest probability difference when each of ``a``'s profiles is matched to ``b``'s nearest."""
    if not a or not b:
        return 0.0 if not a and not b else float("inf")

    def flat(p: list[list[float]]) -> np.ndarray:
        return np.concatenate([np.asarray(s) for s in p])

    fb = [flat(q) for q in b]
    worst = 0.0
    for p in a:
        fp = flat(p)
        worst = max(worst, min(float(np.abs(fp - q).max()) for q in fb))
    return worst


def compare(path_a: Path, path_b: Path, atol: float) -> None:
    a, b = json.loads(path_a.read_text()), json.loads(path_b.read_text())
    report: dict[str, Any] = {"a": a["pygambit"], "b": b["pygambit"], "atol": atol, "differ": {}}
    for section in ("raw", "solvers"):
        for case, ra in a[section].items():
            rb = b[section][case]
            diff: dict[str, Any] = {
                "count": [len(ra["equilibria"]), len(rb["equilibria"])],
                "largest_difference": max(
                    _largest_difference(ra["equilibria"], rb["equilibria"]),
                    _largest_difference(rb["equilibria"], ra["equilibria"]),
                ),
            }
            if "error" in ra or "error" in rb:
                diff["error"] = [ra.get("error"), rb.get("error")]
            if "selected" in ra and "selected" in rb:
                diff["selected_difference"] = _largest_difference(
                    [ra["selected"]], [rb["selected"]]
                )
                diff["method"] = [ra["method"], rb["method"]]
            same = (
                diff["count"][0] == diff["count"][1]
                and diff["largest_difference"] <= atol
                and diff.get("selected_difference", 0.0) <= atol
                and ra.get("method") == rb.get("method")
                and ra.get("error") == rb.get("error")
            )
            if not same:
                report["differ"][f"{section}/{case}"] = diff
    report["cases"] = len(a["raw"]) + len(a["solvers"])
    report["seconds"] = [a["seconds"], b["seconds"]]
    print(json.dumps(report, indent=1))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, help="record this pygambit's answers here")
    parser.add_argument("--compare", type=Path, nargs=2, metavar=("A", "B"))
    parser.add_argument("--atol", type=float, default=1e-9)
    args = parser.parse_args()
    if args.out is not None:
        record(args.out)
    if args.compare is not None:
        path_a, path_b = args.compare
        compare(path_a, path_b, atol=args.atol)
    if args.out is None and args.compare is None:
        parser.error("give --out FILE or --compare A B")


if __name__ == "__main__":
    main()
