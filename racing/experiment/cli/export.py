"""``race export``: a run's actor as an ONNX graph, or a DeepRacer model folder."""

from __future__ import annotations

import argparse
from pathlib import Path

from racing.experiment.cli.command import SubParsers, add_command

HELP = "export a run's actor as an ONNX graph (for a car)"
DESCRIPTION = """\
Write the run's deterministic actor as ONNX: inputs are the observation
as the env gives it (uint8 camera frames are scaled inside), outputs the env
action and the physical (steering deg, speed m/s) command; the file's metadata
documents the inputs, their preprocessing, the camera / lidar settings and the run."""


def add_parser(sub: SubParsers, examples: str) -> None:
    """The sub-command's arguments."""
    x = add_command(sub, "export", HELP, DESCRIPTION)
    x.add_argument("run", metavar="RUN|CKPT", help="run directory or checkpoint file")
    x.add_argument("--onnx", type=Path, metavar="OUT.onnx", help="the actor as an ONNX file")
    x.add_argument(
        "--deepracer",
        type=Path,
        metavar="DIR",
        help="a DeepRacer model folder: model_metadata.json, hyperparameters.json, "
        "model.onnx, README.md (what a car still needs)",
    )
    x.add_argument("--best", action="store_true", help="the best evaluated checkpoint")
    x.add_argument("--agent", help="which car's actor (multi-agent runs; default the first)")


def run(args: argparse.Namespace) -> int:
    """``race export``: the run's actor as ONNX and / or a DeepRacer model folder."""
    from racing.errors import RacingError
    from racing.experiment.io.deepracer_export import export_deepracer
    from racing.experiment.io.onnx_export import export_onnx
    from racing.experiment.runs.safe_output import refuse_checkpoint_path

    if args.onnx is None and args.deepracer is None:
        raise RacingError("export: give --onnx OUT.onnx and / or --deepracer DIR")
    for flag, path in (("--onnx", args.onnx), ("--deepracer", args.deepracer)):
        if path is not None:
            refuse_checkpoint_path(path, flag)
    if args.onnx is not None:
        meta = export_onnx(args.run, args.onnx, best=args.best, agent=args.agent)
        shapes = ", ".join(f"{i['name']} {i['dtype']} {tuple(i['shape'])}" for i in meta["inputs"])
        who = f"{meta['learner']}, {meta['agent']}, step {meta['global_step']:,}"
        print(f"onnx: {args.onnx} ({who})")
        outs = ", ".join(o["name"] for o in meta["outputs"])
        print(f"  inputs: {shapes}; outputs: {outs}")
    if args.deepracer is not None:
        md = export_deepracer(args.run, args.deepracer, best=args.best, agent=args.agent)
        print(
            f"deepracer: {args.deepracer} ({md['action_space_type']}, {', '.join(md['sensor'])}, "
            f"{md['neural_network']}); no TensorFlow model.pb: see its README.md"
        )
    return 0
