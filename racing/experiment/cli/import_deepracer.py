"""``race import-deepracer``: a DeepRacer model folder as a preset (TOML on stdout)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from racing.experiment.cli.command import SubParsers, add_command

HELP = "print the preset of a DeepRacer model folder (TOML)"
DESCRIPTION = """\
Turn a DeepRacer model folder (model_metadata.json: action space,
sensors, network; hyperparameters.json: batch size, epochs, learning rate,
entropy, discount, loss type, episodes between training) into a preset:
  race import-deepracer my-model/ > my.toml && race train --preset my.toml"""


def add_parser(sub: SubParsers, examples: str) -> None:
    """The sub-command's arguments."""
    d = add_command(sub, "import-deepracer", HELP, DESCRIPTION)
    d.add_argument("model", type=Path, metavar="DIR", help="the DeepRacer model folder")
    d.add_argument(
        "--track",
        default=None,
        help="track to train on (default: the folder's training_params.yaml WORLD_NAME or "
        "run.env DR_WORLD_NAME, else reInvent2019_track)",
    )


def run(args: argparse.Namespace) -> int:
    """``race import-deepracer DIR``: the model folder's preset, as TOML on stdout."""
    from racing.experiment.io.deepracer_model import imported_config

    notes: list[str] = []
    text, _ = imported_config(args.model, args.track, (), None, notes)  # as `race train` checks
    for note in notes:  # stderr: stdout is the preset, often redirected to a file
        print(f"race: warning: {note}", file=sys.stderr)
    sys.stdout.write(text)
    return 0
