"""``race train``: train a preset into a run directory, or resume one."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from racing.experiment.cli.command import SubParsers, add_command

HELP = "train a preset into a run directory"
DESCRIPTION = """\
Train the learner of a preset. The run directory gets the resolved
config, metrics.csv, periodic checkpoints and evaluations, and a learning curve.
Ctrl-C or SIGTERM saves a checkpoint and stops; --resume continues."""


def reuse_teacher(teacher: str, overrides: list[str]) -> list[str]:
    """The ``--set`` lines of ``--teacher RUN``: the run as the preset's teacher, and the
    preset's settings for training one (``teacher.total_steps``, ``teacher.set``)
    dropped, since a run is used as it is; the same settings given on the command line
    beside ``--teacher`` are one line, as they would train nothing."""
    from racing.experiment.config.presets import PresetError

    for line in overrides:
        key = line.split("=", 1)[0].strip()
        if key in ("teacher.preset", "teacher.total_steps", "teacher.set"):
            raise PresetError(
                f"--set {key} trains a teacher, and --teacher {teacher} reuses a trained one: "
                "give one of them"
            )
    return [f"teacher.run={json.dumps(teacher)}", 'teacher.preset=""', "teacher.total_steps=0",
            "teacher.set=[]"]  # fmt: skip


def add_parser(sub: SubParsers, examples: str) -> None:
    """The sub-command's arguments."""
    t = add_command(sub, "train", HELP, DESCRIPTION, epilog=examples)
    t.add_argument("--preset", help="preset name (see `race presets`) or path to a .toml file")
    t.add_argument(
        "--deepracer-model",
        type=Path,
        metavar="DIR",
        help="train the preset of a DeepRacer model folder (model_metadata.json + "
        "hyperparameters.json; see `race import-deepracer`)",
    )
    t.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a preset value, e.g. env.track=oval or learner.lr=1e-4 (repeatable)",
    )
    t.add_argument("--seed", type=int, help="seed (overrides the preset's)")
    t.add_argument("--out", type=Path, help="run directory (default runs/<preset name>)")
    t.add_argument("--resume", action="store_true", help="continue the run in --out")
    t.add_argument(
        "--teacher",
        metavar="RUN",
        help="a camera preset: distil this trained state-teacher run (the policy its "
        "validations chose, else its best evaluated checkpoint) instead of training the "
        "preset's [teacher]",
    )
    t.add_argument(
        "--init-from",
        metavar="RUN|CKPT",
        help="warm-start the model from another run (its best evaluated checkpoint if it "
        "has one, else its last) or a checkpoint file",
    )
    t.add_argument("--overwrite", action="store_true", help="replace an existing run in --out")
    t.add_argument("--no-progress", action="store_true", help="no progress bar")
    t.add_argument(
        "--device",
        choices=("cpu", "cuda", "auto"),
        help="where the learner's networks run (sets learner.device; default: the preset's, "
        "else cpu; auto: cuda when torch sees a GPU)",
    )
    t.add_argument(
        "--threads",
        type=int,
        default=1,
        help="torch and OpenCV threads (default 1: small nets, 2 cores)",
    )
    t.add_argument(
        "--ray",
        nargs="?",
        const="local",
        metavar="ADDRESS",
        help="run the env steps in Ray actors; --ray alone starts a local cluster sized to "
        "this machine, --ray ADDRESS joins a running one ('auto', or the HOST:PORT of "
        "`ray start --head`)",
    )
    t.add_argument(
        "--workers",
        type=int,
        help="Ray rollout workers (default: one per CPU of the cluster; PPO: <= num_envs); "
        "forked workers without Ray: --set train.rollout_workers=N",
    )
    t.add_argument(
        "--push-every",
        type=int,
        default=1,
        metavar="K",
        help="MADDPG on Ray: updates between weight pushes to the workers (default 1)",
    )
    t.add_argument(
        "--chunk",
        type=int,
        default=64,
        help="MADDPG on Ray: joint env steps per worker call (default 64)",
    )


def run(args: argparse.Namespace) -> int:
    """``race train``: train a preset into a run directory, or resume one."""
    from racing.experiment.config.presets import PresetError, load_preset
    from racing.experiment.io.deepracer_model import imported_config

    if args.device is not None:
        args.overrides = [*args.overrides, f"learner.device={json.dumps(args.device)}"]
    if args.resume:
        if args.out is None:
            if args.preset is None:
                raise PresetError("--resume needs --out RUN_DIR (or --preset NAME for runs/NAME)")
            args.out = Path("runs") / load_preset(args.preset).get("name", args.preset)
        if args.seed is not None or args.init_from or args.teacher:
            raise PresetError(
                "--resume continues a run as it was: drop --seed, --init-from and --teacher"
            )
        pipeline = args.out / "pipeline.toml"  # a camera pipeline's own config
        if pipeline.is_file():
            if args.overrides:
                raise PresetError(
                    "--resume of a camera pipeline continues it as it was: drop --set and --device"
                )
            config = load_preset(pipeline)
        else:
            from racing.experiment.runs.run_dir import RunPaths, resumed_config

            config = resumed_config(RunPaths(args.out), args.overrides)
    else:
        if args.deepracer_model is not None:
            if args.preset is not None:
                raise PresetError("give --preset or --deepracer-model, not both")
            # The folder's own track (training params / run.env), else reInvent 2019.
            _, config = imported_config(args.deepracer_model, None, args.overrides, args.seed)
        elif args.preset is None:
            raise PresetError("race train needs --preset NAME|PATH (see `race presets`)")
        else:
            extra = reuse_teacher(args.teacher, args.overrides) if args.teacher else []
            config = load_preset(args.preset, [*args.overrides, *extra], args.seed)
        if args.out is None:
            args.out = Path("runs") / config["name"]
    out: Path = args.out
    if "teacher" in config:  # a camera preset that trains its teacher and distils it
        from racing.experiment.cli.pipeline_report import run_pipeline
        from racing.experiment.cli.threads import set_threads

        set_threads(args.threads)  # validated by main

        if args.ray is not None or args.init_from:
            raise PresetError(f"{config['name']}: a camera pipeline takes no --ray or --init-from")
        return run_pipeline(config, out, args)
    ray = None
    if args.ray is not None:
        from racing.experiment.runs.ray_launch import RaySettings

        if args.workers is not None and args.workers < 1:
            raise PresetError(f"--workers must be >= 1, got {args.workers}")
        ray = RaySettings(
            address=None if args.ray == "local" else args.ray,
            workers=args.workers,
            chunk=args.chunk,
            push_every=args.push_every,
        )
    elif args.workers is not None:
        raise PresetError("--workers needs --ray (the rollout workers are Ray actors)")
    print(f"run directory: {out}", flush=True)
    from racing.experiment.runs.setup_progress import SETUP_STEPS, SetupProgress

    # On a terminal only: in a log its frames would be lines, and it is cleared anyway.
    shown = not args.no_progress and sys.stderr.isatty()
    with SetupProgress(SETUP_STEPS[0], enabled=shown) as setup:
        from racing.experiment.cli.threads import set_threads

        set_threads(args.threads)  # validated by main
        from racing.experiment.runs.train_loop import train_run

        summary = train_run(
            config,
            out,
            resume=args.resume,
            init_from=args.init_from,
            overwrite=args.overwrite,
            progress=not args.no_progress,
            ray=ray,
            setup=setup,
        )
    from racing.experiment.runs.run_dir import RunPaths  # torch: loaded by now

    run = RunPaths(out)
    rate = summary.global_step / max(summary.seconds, 1e-9) if not args.resume else None
    print(
        f"{summary.status}: {summary.global_step:,} steps, {summary.seconds:.0f} s this session"
        + (f" ({rate:.0f} steps/s)" if rate else "")
    )
    if summary.last_eval:
        ev = summary.last_eval
        print(
            f"last evaluation: completion {ev['completion_pct']:.1f}%, "
            f"laps completed {ev['laps_completed_pct']:.0f}%, crashes {ev['crashes']:.0f}, "
            f"off-track {ev['offtrack']:.0f}"
        )
    for label, path in (
        ("config", run.config),
        ("metrics", run.metrics),
        ("checkpoint", run.checkpoint),
        ("learning curve", run.curve),
        ("status", run.status),
    ):
        if path.exists():  # a stopped run's curve is drawn when it finishes
            print(f"  {label:<15}{path}")
    if summary.signum is not None:
        print(f"stopped by signal; continue with: race train --resume --out {out}")
        return 128 + summary.signum
    print(f"next: race eval {out} --video {run.eval_dir / 'video.mp4'}")
    return 0
