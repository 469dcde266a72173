"""The simulator's own error type: bad input a user can fix, said in one line.

``race`` prints a :class:`RacingError` as one line and exits 2; anything else
(a bug, in this project or a library) keeps its traceback. It subclasses
``ValueError`` so callers that catch the built-in type keep working.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any


class RacingError(ValueError):
    """A bad track, option, preset, reward file or checkpoint; the message is one line."""


def dataclass_options(cls: type, options: Mapping[str, Any], what: str) -> dict[str, Any]:
    """A copy of ``options`` (a preset's table of ``cls``'s fields), checked key by key.

    An unknown key raises one line naming it and the valid ones, rather than the
    dataclass's TypeError; callers convert values (arrays to tuples) before ``cls(**...)``.
    """
    valid = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(options) - valid)
    if unknown:
        raise RacingError(f"unknown {what} option(s) {unknown}; valid: {sorted(valid)}")
    return dict(options)


class StopRequested(BaseException):
    """A stop signal (SIGINT / SIGTERM) arrived inside a step: the step is dropped.

    A ``BaseException`` so that no ``except Exception`` on the way (a user's reward
    code, a library) swallows it; the training loop catches it, saves and stops.
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum
