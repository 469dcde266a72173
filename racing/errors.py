"""The simulator's own error type: bad input a user can fix, said in one line.

``race`` prints a :class:`RacingError` as one line and exits 2; anything else
(a bug, in this project or a library) keeps its traceback. It subclasses
``ValueError`` so callers that catch the built-in type keep working.
"""


class RacingError(ValueError):
    """A bad track, option, preset, reward file or checkpoint; the message is one line."""
