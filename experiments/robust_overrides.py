"""``--robust KEY=VALUE``: the robust learner's config fields set from an experiment's
command line, for trying remedies without a new preset or a new flag per field.

Each experiment names the fields it sets itself (its budget, the uncertainty set it
scores against, the seed); those stay out of reach, so an override can only change
the robust learner, never what every method is compared on. Values are TOML, as in
the presets (``nature_lr=3e-5``, ``nature_target='"replay"'``).
"""

from __future__ import annotations

import argparse
import dataclasses
import tomllib
from collections.abc import Callable, Iterable
from typing import Any

from robust_marl.robust.config import RobustMADDPGConfig


def add_robust_argument(p: argparse.ArgumentParser) -> None:
    """The repeatable ``--robust KEY=VALUE`` option."""
    p.add_argument(
        "--robust",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a RobustMADDPGConfig field for the robust learner, e.g. nature_lr=3e-5 (repeatable)",
    )


def parse_robust_overrides(items: Iterable[str], fixed: Iterable[str]) -> dict[str, Any]:
    """``KEY=VALUE`` pairs (TOML values) for :class:`RobustMADDPGConfig`, none of them a
    field in ``fixed``; one line on error."""
    fields = {f.name for f in dataclasses.fields(RobustMADDPGConfig)} - set(fixed)
    out: dict[str, Any] = {}
    for item in items:
        key, eq, text = item.partition("=")
        if not eq:
            raise SystemExit(f"--robust {item!r}: expected KEY=VALUE, for example nature_lr=3e-5")
        if key not in fields:
            raise SystemExit(f"--robust {key!r}: not a settable field; use one of {sorted(fields)}")
        try:
            out[key] = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            raise SystemExit(
                f"--robust {item!r}: {text!r} is not a TOML value (strings need quotes)"
            ) from None
    return out


def check_robust_config(build: Callable[[], Any]) -> None:
    """Build the robust learner's config once (``build``), so that a value its own checks
    refuse is one line before any job runs or anything is written."""
    try:
        build()
    except (TypeError, ValueError) as exc:
        raise SystemExit(f"--robust: {exc}") from None
