"""Speed and accuracy of the robust-game solvers: prints JSON.

1. ``robust_hull_10x10``: wall time of ``solve_robust_nash`` on random 10x10
   two-player games whose payoff sets are hulls of 5 arrays per player (the
   nominal plus 4 perturbations), for several seeds, with the robust Nash gap
   of each returned profile recomputed here by ``robust_nash_gap`` and the
   method that produced it. With ``--baseline REV`` the same games are also
   solved by the package as it was at git revision ``REV`` (extracted to a
   temporary directory, run in a subprocess), in the same run, and its
   profiles are certified by the same current ``robust_nash_gap``.
   ``robust_box_10x10``: the same for box sets (radii uniform up to 0.3).
2. ``robust_value_iteration_racing``: robust value iteration on the two-car
   racing grid with a hull of two arena reward tables (convergence, sweeps,
   Bellman residual, stage gap).
3. ``robust_nash_q_racing``: robust Nash-Q on the same game: wall time,
   samples per second, the largest value difference to robust value
   iteration, the states whose selected profiles differ from it, and the
   change of Q between the last two checkpoints. Its reference is value
   iteration with the default selection settings, one of the game's several
   equilibria; ``experiments/nash_q_racing.py`` compares the phased learner with
   value iteration under one shared selection rule.
4. ``robust_n_player``: 3-player robust games with 2-3 actions (hull sets):
   time and gap; ``robust_correlated``: the robust CE LP on the same games.

Every timing is taken with the load average beside it (the machine is shared).

    .venv/bin/python -m benchmarks.bench_games [--seeds 5] [--samples 20000] [--baseline REV]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _hull_game(seed: int, set_shape: str = "hull"):  # -> RobustMatrixGame of the imported package
    """Random 10x10 game: hull of the nominal and 4 perturbations, or a box of radii up to 0.3."""
    from robust_marl.games import MatrixGame, RobustMatrixGame

    rng = np.random.default_rng(seed)
    a, b = rng.normal(size=(10, 10)), rng.normal(size=(10, 10))
    if set_shape == "box":
        radii = [rng.uniform(0.0, 0.3, size=(10, 10)) for _ in range(2)]
        return RobustMatrixGame.box(MatrixGame([a, b]), radii)
    verts = [np.concatenate([p[None], p + 0.3 * rng.normal(size=(4, 10, 10))]) for p in (a, b)]
    return RobustMatrixGame.hull(MatrixGame([a, b]), verts)


def solve_hull_games(seeds: int, set_shape: str = "hull") -> dict[str, list]:
    """Solve the benchmark games with whichever ``robust_marl`` is importable."""
    import robust_marl.games
    from robust_marl.games import solve_robust_nash

    times, methods, profiles = [], [], []
    for seed in range(seeds):
        game = _hull_game(seed, set_shape)
        t0 = time.perf_counter()
        res = solve_robust_nash(game)
        times.append(time.perf_counter() - t0)
        methods.append(res.method)
        profiles.append([s.tolist() for s in res.strategies])
    package = str(Path(robust_marl.games.__file__).parent)
    return {"seconds": times, "methods": methods, "profiles": profiles, "package": package}


def _summary(raw: dict[str, list], set_shape: str = "hull") -> dict[str, object]:
    from robust_marl.games import robust_nash_gap

    gaps = [
        robust_nash_gap(_hull_game(seed, set_shape), [np.array(s) for s in prof])
        for seed, prof in enumerate(raw["profiles"])
    ]
    return {
        "package": raw["package"],
        "seconds": [round(t, 3) for t in raw["seconds"]],
        "median_seconds": round(float(np.median(raw["seconds"])), 3),
        "max_robust_gap": float(max(gaps)),
        "methods": raw["methods"],
    }


def bench_hull(seeds: int, baseline: str | None, set_shape: str = "hull") -> dict[str, object]:
    out: dict[str, object] = {"size": "10x10", "sets": set_shape, "seeds": seeds}
    if set_shape == "hull":
        out["vertices_per_player"] = 5
    if baseline is not None:
        out["baseline"] = {
            "revision": baseline,
            **_summary(_run_baseline(baseline, seeds, set_shape), set_shape),
        }
    load = os.getloadavg()[0]
    out["current"] = {
        **_summary(solve_hull_games(seeds, set_shape), set_shape),
        "load_average_1min": load,
    }
    return out


def _run_baseline(revision: str, seeds: int, set_shape: str = "hull") -> dict[str, list]:
    """The benchmark games solved by the package at ``revision``, in a subprocess."""
    with tempfile.TemporaryDirectory() as tmp:
        archive = subprocess.run(
            ["git", "-C", str(ROOT), "archive", revision, "robust_marl"],
            check=True,
            capture_output=True,
        ).stdout
        subprocess.run(["tar", "-x", "-C", tmp], input=archive, check=True)
        # The old package first on the path, this checkout (for this module) after it.
        code = (
            "import json, sys; from benchmarks import bench_games as b;"
            "print(json.dumps(b.solve_hull_games(int(sys.argv[1]), sys.argv[2])))"
        )
        env = {**os.environ, "PYTHONPATH": os.pathsep.join([tmp, str(ROOT)])}
        done = subprocess.run(
            [sys.executable, "-c", code, str(seeds), set_shape],
            check=True,
            capture_output=True,
            text=True,
            env=env,
            cwd=tmp,
        )
        raw = json.loads(done.stdout.strip().splitlines()[-1])
        raw["load_average_1min"] = os.getloadavg()[0]
        return raw


def bench_racing(samples: int) -> dict[str, object]:
    from experiments.nash_q_racing import learn_robust_nash_q, racing_arenas
    from robust_marl.games import robust_value_iteration

    robust = racing_arenas()
    t0 = time.perf_counter()
    reference = robust_value_iteration(robust, tie_tol=1e-3)
    vi_seconds = time.perf_counter() - t0
    vi = {
        "seconds": round(vi_seconds, 2),
        "load_average_1min": os.getloadavg()[0],
        "converged": reference.converged,
        "sweeps": reference.iterations,
        "last_residuals": [float(x) for x in reference.curve["residual"][-2:]],
        "stage_gap": reference.gap,
    }
    t0 = time.perf_counter()
    res = learn_robust_nash_q(robust, samples)
    seconds = time.perf_counter() - t0
    s0 = robust.start_state
    differ = [
        robust.state_names[s]
        for s in np.flatnonzero(~robust.terminal)
        if not all(
            np.allclose(x, y, atol=1e-3)
            for x, y in zip(res.policy[s], reference.policy[s], strict=True)
        )
    ]
    nash_q = {
        "states": robust.n_states,
        "joint_actions": int(np.prod(robust.n_actions)),
        "samples": samples,
        "seconds": round(seconds, 2),
        "load_average_1min": os.getloadavg()[0],
        "samples_per_second": round(samples / seconds, 1),
        "start_values_learned": [round(float(v), 4) for v in res.values[:, s0]],
        "start_values_value_iteration": [round(float(v), 4) for v in reference.values[:, s0]],
        "max_abs_value_difference": float(np.max(np.abs(res.values - reference.values))),
        "states_with_another_profile": len(differ),
        "final_q_change": float(res.curve["q_change"][-1]),
        "stage_gap_of_learned_policy": res.gap,
    }
    return {"robust_value_iteration_racing": vi, "robust_nash_q_racing": nash_q}


def bench_small(count: int) -> dict[str, object]:
    from robust_marl.games import (
        HullSet,
        MatrixGame,
        RobustMatrixGame,
        robust_nash_gap,
        solve_robust_correlated,
        solve_robust_nash,
    )

    rng = np.random.default_rng(0)
    nash_t, nash_gap, ce_t, ce_feasible, methods = [], [], [], 0, []
    for _ in range(count):
        shape = tuple(int(v) for v in rng.integers(2, 4, size=3))
        pay = [rng.normal(size=shape) for _ in range(3)]
        sets = [
            HullSet(np.concatenate([p[None], p + 0.3 * rng.normal(size=(2, *shape))])) for p in pay
        ]
        game = RobustMatrixGame(MatrixGame(pay), sets)
        t0 = time.perf_counter()
        res = solve_robust_nash(game)
        nash_t.append(time.perf_counter() - t0)
        nash_gap.append(robust_nash_gap(game, res.strategies))
        methods.append(res.method)
        t0 = time.perf_counter()
        ce = solve_robust_correlated(game)
        ce_t.append(time.perf_counter() - t0)
        ce_feasible += ce.feasible
    return {
        "robust_n_player": {
            "games": count,
            "players": 3,
            "actions": "2-3 each",
            "vertices_per_player": 3,
            "median_seconds": round(float(np.median(nash_t)), 3),
            "max_seconds": round(float(np.max(nash_t)), 3),
            "max_robust_gap": float(max(nash_gap)),
            "methods": methods,
            "load_average_1min": os.getloadavg()[0],
        },
        "robust_correlated": {
            "games": count,
            "median_seconds": round(float(np.median(ce_t)), 4),
            "games_with_a_robust_ce": ce_feasible,
        },
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--samples", type=int, default=20_000)
    parser.add_argument("--baseline", default=None, help="git revision to time beside this tree")
    parser.add_argument("--small", type=int, default=8, help="3-player games to solve")
    parser.add_argument("--skip-racing", action="store_true")
    args = parser.parse_args()
    out: dict[str, object] = {
        "robust_hull_10x10": bench_hull(args.seeds, args.baseline),
        "robust_box_10x10": bench_hull(args.seeds, args.baseline, "box"),
    }
    if not args.skip_racing:
        out.update(bench_racing(args.samples))
    out.update(bench_small(args.small))
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
