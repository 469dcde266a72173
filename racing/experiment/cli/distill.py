"""``race distill``: a camera student (or one per car) from a state-trained run."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from racing.experiment.cli.command import SubParsers, add_command

HELP = "train a camera student from a state-trained run (DAgger)"
DESCRIPTION = """\
Teacher-student distillation by DAgger: the camera student drives the
teacher's race, the teacher (a state-vector PPO run) labels every state it visits,
the student regresses onto all labels so far. A multi-car teacher (MADDPG, MATD3,
MAPPO, robust MADDPG on the state vector) gives one camera student per car, each
labelled by its own car's actor. The student is a normal run directory: race eval,
--video and race train --init-from work on it."""


def add_parser(sub: SubParsers, examples: str) -> None:
    """The sub-command's arguments."""
    d = add_command(sub, "distill", HELP, DESCRIPTION, epilog=examples)
    d.add_argument("--teacher", required=True, metavar="RUN|CKPT",
                   help="the teacher run (its best checkpoint if evaluated) or checkpoint")  # fmt: skip
    d.add_argument(
        "--preset",
        help="the student's preset (default: the teacher's config seen through a 64x48 "
        "camera, 2 frames, with a value function on the state; for a multi-car teacher "
        "a MAPPO student, one actor per car unless the teacher shares one)",
    )
    d.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a value of the student's config (repeatable)")  # fmt: skip
    d.add_argument("--seed", type=int, help="seed (overrides the student preset's)")
    d.add_argument("--out", type=Path, help="student run directory (default runs/<student name>)")
    d.add_argument(
        "--steps",
        type=int,
        default=32_768,
        help="env steps in all, all cars' together (default 32768)",
    )
    d.add_argument("--iterations", type=int, default=4, help="DAgger rounds (default 4)")
    d.add_argument("--beta0", type=float, default=1.0,
                   help="teacher-action probability in round 0 (default 1: behaviour cloning)")  # fmt: skip
    d.add_argument("--beta-decay", type=float, default=0.5,
                   help="beta of round i = beta0 * decay**i (default 0.5)")  # fmt: skip
    d.add_argument("--updates-per-sample", type=float, default=4.0,
                   help="gradient passes per new sample in each round (default 4)")  # fmt: skip
    d.add_argument("--batch-size", type=int, default=256, help="regression minibatch (default 256)")
    d.add_argument("--lr", type=float, default=1e-3, help="regression learning rate (default 1e-3)")
    d.add_argument("--init-from", metavar="RUN|CKPT",
                   help="continue from this student's network (a run: its best evaluated "
                   "checkpoint if it has one, else its last)")  # fmt: skip
    d.add_argument("--overwrite", action="store_true", help="replace an existing run in --out")
    d.add_argument("--threads", type=int, default=1, help="torch and OpenCV threads (default 1)")


def run(args: argparse.Namespace) -> int:
    from racing.experiment.config.presets import PresetError, load_preset
    from racing.experiment.config.schema import check_seed
    from racing.experiment.distill.student_run import (
        distill_run,
        student_config,
        teacher_checkpoint,
    )
    from racing.experiment.runs.run_dir import RunLock
    from robust_marl.algos.distill import DAggerConfig

    check_distill_numbers(args)
    check_seed(args.seed, "--seed")
    t_cfg, _ = teacher_checkpoint(args.teacher)
    config = student_config(load_preset(t_cfg), args.preset, args.overrides, args.seed)
    out: Path = args.out or Path("runs") / config["name"]
    check_out_apart_from_teacher(out, t_cfg.parent)
    if args.steps < args.iterations:
        raise PresetError(
            f"--steps ({args.steps}) must be at least --iterations ({args.iterations})"
        )
    dcfg = DAggerConfig(
        iterations=args.iterations,
        steps_per_iteration=args.steps // args.iterations,
        beta0=args.beta0,
        beta_decay=args.beta_decay,
        updates_per_sample=args.updates_per_sample,
        batch_size=args.batch_size,
        lr=args.lr,
        seed=int(config["seed"]),
    )
    print(f"run directory: {out}")
    with RunLock(out):
        summary = distill_run(
            args.teacher, config, out, dcfg, init_from=args.init_from, overwrite=args.overwrite
        )
    rate = summary.env_steps / max(summary.seconds, 1e-9)
    print(
        f"finished: {summary.env_steps:,} env steps, {summary.seconds:.0f} s ({rate:.0f} steps/s), "
        f"dataset {summary.dataset_size:,} observations in {summary.dataset_bytes / 2**20:.1f} MB"
    )
    if summary.best_eval:
        ev = summary.best_eval
        print(
            f"the student's last evaluation: completion {ev['completion_pct']:.1f}%, "
            f"laps completed {ev['laps_completed_pct']:.0f}%, crashes {ev['crashes']:.0f}"
        )
    print(f"next: race eval {out} --episodes 20 --random-start")
    print(
        f"      race train --preset {out / 'config.toml'} --init-from {out / 'checkpoints' / 'best.pt'}"
    )
    return 0


def check_distill_numbers(args: argparse.Namespace) -> None:
    """The DAgger numbers, each in one line naming the option and what is allowed
    (before any work: ``--iterations 0`` would divide by zero, NaN passes ``<= 0``)."""
    from racing.experiment.config.presets import PresetError

    for flag, value in (("--steps", args.steps), ("--iterations", args.iterations),
                        ("--batch-size", args.batch_size)):  # fmt: skip
        if value < 1:
            raise PresetError(f"{flag} must be >= 1, got {value}")
    for flag, value in (("--updates-per-sample", args.updates_per_sample), ("--lr", args.lr)):
        if not (math.isfinite(value) and value > 0):
            raise PresetError(f"{flag} must be a finite number > 0, got {value}")
    for flag, value in (("--beta0", args.beta0), ("--beta-decay", args.beta_decay)):
        if not 0.0 <= value <= 1.0:
            raise PresetError(f"{flag} must lie in [0, 1], got {value}")


def check_out_apart_from_teacher(out: Path, teacher_root: Path) -> None:
    """Refuse an ``--out`` that is, contains or lies inside the teacher's run directory:
    preparing it (``--overwrite`` above all) would delete the teacher."""
    from racing.experiment.config.presets import PresetError

    o, t = out.resolve(), teacher_root.resolve()
    if o == t or t.is_relative_to(o) or o.is_relative_to(t):
        raise PresetError(
            f"--out {out}: is, contains or lies inside the teacher's run {teacher_root}; "
            "the student needs a directory of its own"
        )
