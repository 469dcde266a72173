"""``race presets``: the shipped presets, each with its description and a summary."""

from __future__ import annotations

import argparse

from racing.experiment.cli.command import SubParsers, add_command


def add_parser(sub: SubParsers, examples: str) -> None:
    """The sub-command's arguments."""
    add_command(sub, "presets", "list the shipped presets")


def run(args: argparse.Namespace) -> int:
    """``race presets``: list the shipped presets with their descriptions and a summary."""
    from racing.experiment.config.presets import PRESETS_DIR, load_preset, preset_names, summarize

    names = preset_names()
    width = max((len(n) for n in names), default=4)
    print(f"presets in {PRESETS_DIR} (race train --preset NAME):")
    for name in names:
        cfg = load_preset(name)
        print(f"  {name:<{width}}  {cfg['description']}")
        print(f"  {'':<{width}}  {summarize(cfg)}")
    return 0
