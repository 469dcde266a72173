"""Registering a ``race`` sub-command: its name, one-line help, description and epilog.

Every command's description is written with its line breaks where ``race CMD --help``
shows them, so each parser keeps them (:class:`argparse.RawDescriptionHelpFormatter`).
"""

from __future__ import annotations

import argparse
from typing import TypeAlias

#: What ``add_subparsers`` returns; each command module's ``add_parser`` adds to it (a
#: string: argparse's class takes no type argument at run time).
SubParsers: TypeAlias = "argparse._SubParsersAction[argparse.ArgumentParser]"


def add_command(
    sub: SubParsers,
    name: str,
    help: str,
    description: str | None = None,
    epilog: str | None = None,
) -> argparse.ArgumentParser:
    """The parser of sub-command ``name``, for its module to add its arguments to."""
    return sub.add_parser(
        name,
        help=help,
        description=description,
        epilog=epilog,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
