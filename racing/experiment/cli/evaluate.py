"""``race eval``: evaluate a run or checkpoint; a table, eval.json and optionally a video.

DeepRacer's evaluation is a few flags away: ``--laps 3 --offtrack-penalty`` (off-track
puts the car back with DeepRacer's default 5 s penalty, the ``DR_EVAL_OFF_TRACK_PENALTY``
default of deepracer-for-cloud's evaluation config), ``--track`` for a track the run
never saw, ``--reverse`` for the other direction, ``--trace`` for the sim-trace CSV
DeepRacer's log-analysis notebooks read. ``--set KEY=VALUE`` changes any other env
option for the evaluation only (``--set env.camera.renderer=tiny``: PyBullet's
TinyRenderer instead of the fast camera a policy trained on).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from racing.experiment.cli.command import SubParsers, add_command

HELP = "evaluate a run or checkpoint; optional MP4 video"
DESCRIPTION = """\
Evaluate a trained policy: prints a table of DeepRacer's evaluation
metrics and writes them as JSON; --video renders the first episode as an MP4."""


def add_parser(sub: SubParsers, examples: str) -> None:
    """The sub-command's arguments."""
    e = add_command(sub, "eval", HELP, DESCRIPTION, epilog=examples)
    e.add_argument("run", metavar="RUN|CKPT", help="run directory or checkpoint file")
    e.add_argument(
        "--best",
        action="store_true",
        help="evaluate the run's best evaluated checkpoint (checkpoints/best.pt), not the last",
    )
    e.add_argument(
        "--random-start",
        action="store_true",
        help="start each episode at a seeded random pose (default: the preset's "
        "eval.random_start, usually the start line, as DeepRacer evaluates)",
    )
    e.add_argument("--episodes", type=int, help="episodes (default: the preset's eval.episodes)")
    e.add_argument("--seed", type=int, help="seed of the first episode (default: eval.seed)")
    e.add_argument(
        "--opponent",
        action="append",
        metavar="SPEC",
        help="replace the bots (stage 2): bot:SPEED, bot:SPEED:steady (no lane changes), "
        "or a run directory / checkpoint whose policy drives the bot (repeatable)",
    )
    e.add_argument("--video", type=Path, metavar="OUT.mp4", help="write the first episode as MP4")
    e.add_argument("--json", type=Path, help="where to write the JSON (default RUN/eval/eval.json)")
    e.add_argument(
        "--nature-episodes",
        type=int,
        help="robust runs: episodes (seeds SEED + 10000 + k) a nature is trained on against the "
        "frozen policy before it scores the evaluation episodes (default: --episodes; 0: none)",
    )
    e.add_argument("--threads", type=int, default=1, help="torch and OpenCV threads (default 1)")
    e.add_argument("--laps", type=int, metavar="N", help="laps per episode (DeepRacer: 3)")
    e.add_argument(
        "--track",
        metavar="NAME|FILE",
        help="evaluate on this track (a shipped name or a route .npy), not the run's",
    )
    e.add_argument(
        "--offtrack-penalty",
        type=float,
        nargs="?",
        const=DEEPRACER_OFFTRACK_PENALTY_S,
        metavar="S",
        help="DeepRacer's off-track rule: put the car back on the track and hold it S "
        f"seconds (default S {DEEPRACER_OFFTRACK_PENALTY_S:g}); without the flag an "
        "episode ends at the first off-track, as in training",
    )
    e.add_argument("--reverse", action="store_true", help="drive the track the other way round")
    e.add_argument(
        "--trace",
        type=Path,
        metavar="OUT.csv",
        help="write DeepRacer's sim-trace CSV: one row per car per step",
    )
    e.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="change an env or eval option for this evaluation, e.g. "
        "env.camera.renderer=tiny or eval.max_steps=4000 "
        "(repeatable; applied after the flags above)",
    )


#: DeepRacer's off-track penalty in seconds when none is given: deepracer-for-cloud's
#: evaluation config (scripts/evaluation/prepare-config.py) defaults
#: ``DR_EVAL_OFF_TRACK_PENALTY`` to 5.0.
DEEPRACER_OFFTRACK_PENALTY_S = 5.0


def evaluation_overrides(args: argparse.Namespace) -> list[str]:
    """The ``--set`` overrides the evaluation flags stand for, then the user's own."""
    from racing.experiment.config.presets import PresetError

    out: list[str] = []
    if args.laps is not None:
        if args.laps < 1:
            raise PresetError(f"--laps must be >= 1, got {args.laps}")
        out.append(f"env.laps={args.laps}")
    if args.track is not None:
        from racing.sim.track import get_track

        get_track(args.track)  # an unknown name is one line here, before any work
        out.append(f"env.track={json.dumps(str(args.track))}")
    if args.offtrack_penalty is not None:
        if not args.offtrack_penalty >= 0:
            raise PresetError(f"--offtrack-penalty must be >= 0 s, got {args.offtrack_penalty}")
        out.append(f"env.offtrack_penalty={float(args.offtrack_penalty)}")
    if args.reverse:
        out.append("env.reverse_direction=true")
    for text in args.overrides:
        key = text.split("=", 1)[0].strip()
        if not key.startswith(("env.", "eval.")):
            raise PresetError(
                f"--set {text!r}: race eval changes env and eval options only "
                "(env.KEY=VALUE, eval.KEY=VALUE)"
            )
        out.append(text)
    return out


def _opponents(opponents: Sequence[str]) -> list[Any]:
    from racing.experiment.config.presets import PresetError, load_preset
    from racing.experiment.runs.env_factory import make_eval_env
    from racing.experiment.runs.learner_factory import restore_learner
    from racing.experiment.runs.run_dir import find_run

    bots: list[Any] = []
    for opponent in opponents:
        if opponent.startswith("bot:"):
            parts = opponent.split(":")
            try:
                speed = float(parts[1])
            except (IndexError, ValueError):
                raise PresetError(
                    f"--opponent {opponent!r}: expected bot:SPEED, e.g. bot:1.5"
                ) from None
            if len(parts) > 3 or (len(parts) == 3 and parts[2] != "steady"):
                raise PresetError(
                    f"--opponent {opponent!r}: expected bot:SPEED or bot:SPEED:steady"
                )
            bots.append({"speed": speed, "lane_changes": len(parts) == 2})
            continue
        cfg_path, ckpt = find_run(opponent)
        cfg = load_preset(cfg_path)
        if cfg["env"]["observation"] != "state":
            raise PresetError(
                f"--opponent {opponent}: only state-observation policies can drive a bot"
            )
        env = make_eval_env(cfg)
        try:
            learner = restore_learner(cfg, ckpt, env)
        finally:
            env.close()
        agents = getattr(learner, "agents", None)
        if agents is not None:
            if len(agents) != 1:
                raise PresetError(f"--opponent {opponent}: a bot needs a one-car policy")
            first = agents[0]
            bots.append(
                {
                    "policy": lambda o, lrn=learner, a=first: lrn.act({a: o})[a],
                    "observation": "state",
                }
            )
        else:
            bots.append({"policy": lambda o, lrn=learner: lrn.act(o), "observation": "state"})
    return bots


def run(args: argparse.Namespace) -> int:
    """``race eval``: evaluate a run's checkpoint, print a table, write eval.json (and video)."""
    from racing.experiment.config.presets import PresetError, load_preset
    from racing.experiment.runs.env_factory import make_eval_env
    from racing.experiment.runs.eval_episodes import run_evaluation
    from racing.experiment.runs.learner_factory import restore_learner
    from racing.experiment.runs.run_dir import check_writable_path, find_run
    from racing.experiment.runs.safe_output import refuse_checkpoint_path
    from robust_marl.robust.robust_scores import robust_scores, robust_table, shared_terms

    cfg_path, ckpt = find_run(args.run, best=args.best)
    overrides = evaluation_overrides(args)
    config = load_preset(cfg_path, overrides)
    out = args.json or (cfg_path.parent / "eval" / "eval.json")
    # Output paths first: a bad one should not cost an evaluation (nor a checkpoint).
    for flag, path in (("--json", out), ("--video", args.video), ("--trace", args.trace)):
        if path is not None:
            refuse_checkpoint_path(path, flag)
            check_writable_path(path, flag)
    episodes = args.episodes if args.episodes is not None else int(config["eval"]["episodes"])
    if episodes < 1:
        raise PresetError(f"--episodes must be >= 1, got {episodes}")
    from racing.experiment.config.schema import check_seed

    check_seed(args.seed, "--seed")
    seed = args.seed if args.seed is not None else int(config["eval"]["seed"])
    if args.random_start:
        config["eval"]["random_start"] = True
    bots = None
    if args.opponent:
        if config["stage"] != "fixed_opponent":
            raise PresetError(
                f"--opponent replaces stage 2's bots; this run is stage {config['stage']!r}"
            )
        bots = _opponents(args.opponent)
    if bots is not None:
        # The critics saw the training race's cars; restore against that env's spaces.
        train_like = make_eval_env(config)
        try:
            learner = restore_learner(config, ckpt, train_like)
        finally:
            train_like.close()
    env = make_eval_env(config, video=args.video is not None, bots=bots)
    nature_records: list = []
    try:
        if bots is None:
            learner = restore_learner(config, ckpt, env)
        label = f"{config['name']}  {config['learner']['name']}  step {learner.global_step:,}"
        weight_sets = getattr(learner, "weight_sets", None) or {}
        terms = shared_terms(weight_sets, env.possible_agents) if weight_sets else ()
        obs_kind = str(config["env"]["observation"])
        result = run_evaluation(
            learner, env, episodes, seed, obs_kind, video=args.video, label=label,
            term_names=terms, record_inputs=bool(weight_sets), trace=args.trace,
        )  # fmt: skip
        n_nature = episodes if args.nature_episodes is None else args.nature_episodes
        if n_nature < 0:
            raise PresetError(f"--nature-episodes must be >= 0, got {n_nature}")
        if weight_sets and n_nature > 0:
            nature_records = run_evaluation(
                learner, env, n_nature, seed + 10_000, obs_kind, term_names=terms,
                record_inputs=True,
            ).records  # fmt: skip
    finally:
        env.close()
    robust = (
        robust_scores(result.records, weight_sets, nature_records, torch_seed=seed)
        if weight_sets
        else {}
    )
    result.extra = {
        "robust": robust,
        "checkpoint": str(ckpt),
        "config": str(cfg_path),
        "global_step": int(learner.global_step),
        "seed": seed,
        "random_start": bool(config["eval"]["random_start"]),
        "opponents": args.opponent or [],
        "env_overrides": overrides,
        "track": str(config["env"]["track"]),
        "laps": int(config["env"].get("laps", 1)),
        "offtrack_penalty": config["env"].get("offtrack_penalty"),
        "reverse_direction": bool(config["env"].get("reverse_direction", False)),
        "trace": None if args.trace is None else str(args.trace),
    }
    print(
        f"{config['name']}: {episodes} episode(s), checkpoint {ckpt} (step {learner.global_step:,})"
    )
    if overrides:
        print(f"env: {' '.join(overrides)}")
    print(result.table())
    if robust:
        print(robust_table(robust))
    sys.stdout.flush()
    result.write_json(out)  # after the table: a failed write loses no result
    print(f"json: {out}")
    if result.video:
        print(f"video: {result.video} ({result.video_frames} frames)")
    if args.trace is not None:
        print(f"sim trace: {args.trace}")
    return 0
