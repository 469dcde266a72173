"""Robust Nash-Q against robust value iteration on the two-car racing grid: prints JSON.

The game is ``benchmarks/bench_games.py``'s: the racing grid (5 cells, two lanes)
with a hull of two arenas' reward tables. Sections of the output:

1. ``equilibria``: robust value iteration under three selection settings
   (the defaults, ``tie_tol=0.1``, and no refresh with ``tie_tol=0.02``, the
   rule the phased learner shares), each with its independent certificate
   ``markov_perfect_gap`` (exact robust policy evaluation, then every stage
   game's robust Nash gap), the start values and the largest value
   difference between each pair: the game has several robust Markov perfect
   equilibria, so "within 1e-2 of robust value iteration" needs one rule.
2. ``margins``: at the shared rule's fixed point, the smallest non-zero
   robust gap of a pure profile in any stage game (pure profiles closer
   than that to equilibrium would be confused with equilibria), and the
   largest standard deviation of a target ``gamma V(s')`` under ``P(.|s,a)``
   (what sampling noise is made of).
3. ``trajectory_nash_q``: :func:`robust_nash_q` (one update at a time along
   trajectories, the earlier learner) after ``--trajectory-samples`` samples.
4. ``phased``: :func:`phased_robust_nash_q` for several samples per phase
   and seeds: the largest value difference to the shared-rule value
   iteration after every phase (seed 0) and at the end (every seed), the
   exact values of the learned policy and its Markov-perfect gap.
5. ``phased_tie_below_noise``: the same learner with ``tie_tol=1e-3``
   (welfare ties smaller than the estimation error).
6. ``sensitivity`` (largest samples per phase, 3 seeds): the learner's
   ``pure_tol`` from exact (``None``) to 8e-3; and ``tie_tol`` 0.05 and 0.1,
   where value iteration with policy evaluation and with plain sweeps reach
   different equilibria, against the plain-sweep one.

    python -m experiments.nash_q_racing [--seeds 5] [--phases 20] > docs/results/nash_q_racing.json
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHARED_TIE = 0.02


def racing_arenas():  # -> MarkovGame
    """The 5-cell racing grid game in two arenas: its own rewards and a harsher one."""
    from robust_marl.games import racing_grid_game, with_hull_rewards

    game = racing_grid_game(length=5)
    r = np.stack(game.rewards)
    alt = np.where(r < 0, 3.0 * r, 0.8 * r)  # harsher collisions (-3), smaller prize (8)
    return with_hull_rewards(game, [[r[i], alt[i]] for i in range(2)])


def _equilibria(game) -> tuple[dict[str, object], object]:
    from robust_marl.games import markov_perfect_gap, robust_value_iteration

    settings = {
        "defaults (tie_tol=1e-3, refresh_tol=1e-3)": {"tie_tol": 1e-3},
        "tie_tol=0.1, refresh_tol=1e-3": {"tie_tol": 0.1},
        "shared rule: tie_tol=0.02, no refresh": {"tie_tol": SHARED_TIE, "refresh_tol": np.inf},
        "shared rule, plain sweeps": {
            "tie_tol": SHARED_TIE,
            "refresh_tol": np.inf,
            "policy_evaluation": False,
        },
    }
    sols = {name: robust_value_iteration(game, **kw) for name, kw in settings.items()}  # type: ignore[arg-type]
    s0 = game.start_state
    out: dict[str, object] = {}
    for name, sol in sols.items():
        out[name] = {
            "converged": sol.converged,
            "sweeps": sol.iterations,
            "markov_perfect_gap": markov_perfect_gap(game, sol.policy, robust=True),
            "start_values": [round(float(v), 4) for v in sol.values[:, s0]],
        }
    names = list(sols)
    out["max_value_difference"] = {
        f"{a} | {b}": float(np.max(np.abs(sols[a].values - sols[b].values)))
        for i, a in enumerate(names)
        for b in names[i + 1 :]
    }
    first, shared = sols[names[0]], sols[names[2]]
    differ = np.max(np.abs(first.values - shared.values), axis=0) > 1e-6
    out["states_where_defaults_and_shared_rule_differ"] = {
        game.state_names[s]: {
            "defaults": [round(float(v), 4) for v in first.values[:, s]],
            "shared_rule": [round(float(v), 4) for v in shared.values[:, s]],
        }
        for s in np.flatnonzero(differ)
    }
    return out, shared


def _margins(game, ref) -> dict[str, object]:
    from robust_marl.games.robust_game import robust_nash_gap
    from robust_marl.games.stage_games import StageGames

    stages = StageGames(game, True, "first", 0.0, 0.0)
    smallest, rel = np.inf, np.inf
    for s in (int(k) for k in np.flatnonzero(~game.terminal)):
        cont = ref.q[:, s] - ref.nature[:, s]
        rg, scale = stages.robust_game(s, cont), stages.scale(s, cont)
        for a, b in np.ndindex(*game.n_actions):
            prof = (np.eye(game.n_actions[0])[a], np.eye(game.n_actions[1])[b])
            gap = robust_nash_gap(rg, prof)
            if gap > 1e-7:
                smallest, rel = min(smallest, gap), min(rel, gap / scale)
    mean = np.einsum("sabt,it->isab", game.transitions, ref.values)
    second = np.einsum("sabt,it->isab", game.transitions, ref.values**2)
    sd = game.gamma * np.sqrt(np.maximum(second - mean**2, 0.0))
    return {
        "smallest_nonzero_pure_gap": smallest,
        "smallest_nonzero_pure_gap_relative_to_scale": rel,
        "largest_target_standard_deviation": float(sd.max()),
    }


def learn_robust_nash_q(game, samples: int):  # -> GameSolution
    """Robust Nash-Q on the racing arenas as this experiment runs it: step sizes
    ``n^-0.51``, ties within 1e-3 (the default reference's), episodes of at most 5 steps,
    seed 0, ten logged points."""
    from robust_marl.games import robust_nash_q

    return robust_nash_q(
        game,
        samples,
        np.random.default_rng(0),
        alpha_exponent=0.51,
        tie_tol=1e-3,
        max_episode_steps=5,
        log_every=max(1, samples // 10),
    )


def _trajectory(game, ref, default_ref, samples: int) -> dict[str, object]:
    t0 = time.process_time()
    res = learn_robust_nash_q(game, samples)
    return {
        "samples": samples,
        "cpu_seconds": round(time.process_time() - t0, 2),
        "load_average_1min": os.getloadavg()[0],
        "max_value_difference_to_defaults_vi": float(np.max(np.abs(res.values - default_ref))),
        "max_value_difference_to_shared_rule_vi": float(np.max(np.abs(res.values - ref.values))),
        "largest_learned_value": float(res.values.max()),
    }


def _phased(game, ref, sizes: list[int], seeds: int, phases: int, tie: float) -> list[dict]:
    from robust_marl.games import markov_perfect_gap, phased_robust_nash_q, policy_values

    rows = []
    for size in sizes:
        finals, exact, gaps, cpu = [], [], [], []
        curve: list[float] = []
        for seed in range(seeds):
            t0 = time.process_time()
            res = phased_robust_nash_q(
                game, phases, size, np.random.default_rng(seed), tie_tol=tie, reference=ref.values
            )
            cpu.append(time.process_time() - t0)
            finals.append(float(res.curve["error"][-1]))
            exact.append(float(np.max(np.abs(policy_values(game, res.policy, True) - ref.values))))
            gaps.append(markov_perfect_gap(game, res.policy, robust=True))
            if seed == 0:
                curve = [round(float(e), 4) for e in res.curve["error"]]
        rows.append(
            {
                "samples_per_pair_per_phase": size,
                "phases": phases,
                "total_samples": int(res.iterations),
                "max_value_difference_per_seed": [round(v, 4) for v in finals],
                "seeds_within_1e-2": int(sum(v <= 1e-2 for v in finals)),
                "learned_policy_exact_values_difference_per_seed": [round(v, 4) for v in exact],
                "learned_policy_markov_perfect_gap_per_seed": [round(v, 4) for v in gaps],
                "seed0_difference_after_each_phase": curve,
                "cpu_seconds_per_run": round(float(np.mean(cpu)), 2),
                "load_average_1min": os.getloadavg()[0],
            }
        )
    return rows


def _sensitivity(game, ref, size: int, phases: int) -> dict[str, object]:
    from robust_marl.games import phased_robust_nash_q, robust_value_iteration

    def final(reference, **kw) -> list[float]:
        return [
            round(
                float(
                    phased_robust_nash_q(
                        game, phases, size, np.random.default_rng(seed), reference=reference, **kw
                    ).curve["error"][-1]
                ),
                4,
            )
            for seed in range(3)
        ]

    pure = {
        str(tol): final(ref.values, tie_tol=SHARED_TIE, pure_tol=tol)
        for tol in (None, 1e-4, 1e-3, 2e-3, 5e-3, 8e-3)
    }
    ties = {}
    for tie in (0.05, 0.1):
        with_pe = robust_value_iteration(game, tie_tol=tie, refresh_tol=np.inf)
        plain = robust_value_iteration(
            game, tie_tol=tie, refresh_tol=np.inf, policy_evaluation=False
        )
        ties[str(tie)] = {
            "vi_policy_evaluation_vs_plain_sweeps": float(
                np.max(np.abs(with_pe.values - plain.values))
            ),
            "learner_vs_plain_sweep_vi_per_seed": final(plain.values, tie_tol=tie),
        }
    return {
        "samples_per_pair_per_phase": size,
        "max_value_difference_per_seed_by_pure_tol": pure,
        "by_tie_tol": ties,
        "load_average_1min": os.getloadavg()[0],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--phases", type=int, default=20)
    parser.add_argument("--trajectory-samples", type=int, default=20_000)
    parser.add_argument(
        "--sizes", default="1000,10000,100000,300000,1000000", help="samples per pair per phase"
    )
    args = parser.parse_args()
    from robust_marl.games import robust_value_iteration

    game = racing_arenas()
    sizes = [int(v) for v in args.sizes.split(",")]
    equilibria, ref = _equilibria(game)
    default_ref = robust_value_iteration(game, tie_tol=1e-3).values
    out = {
        "game": {
            "states": game.n_states,
            "joint_actions": int(np.prod(game.n_actions)),
            "non_terminal_pairs": int((~game.terminal).sum() * np.prod(game.n_actions)),
        },
        "equilibria": equilibria,
        "margins": _margins(game, ref),
        "trajectory_nash_q": _trajectory(game, ref, default_ref, args.trajectory_samples),
        "phased": _phased(game, ref, sizes, args.seeds, args.phases, SHARED_TIE),
        "phased_tie_below_noise": _phased(game, ref, sizes[-1:], args.seeds, args.phases, 1e-3),
        "sensitivity": _sensitivity(game, ref, sizes[-1], args.phases),
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
