"""Silence native (C-level) chatter on stdout/stderr for a block of code.

PyBullet's C extension prints "pybullet build time: ..." on stderr when it is
imported and "argv[0]=" on stdout for every new physics client. In the
``race`` command that noise lands between the progress bar and the one-line
errors; :func:`quiet_native_output` points file descriptors 1 and 2 at
``/dev/null`` around such calls (flushing C's stdio buffers before restoring,
so nothing buffered leaks out afterwards). Python-level exceptions are not
affected: they propagate as objects and are printed later.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager


def _flush_c_stdio() -> None:
    with contextlib.suppress(OSError, AttributeError):  # no C runtime handle here
        ctypes.CDLL(None).fflush(None)


@contextmanager
def quiet_native_output() -> Iterator[None]:
    """Discard what native code writes to fds 1 and 2 inside the block."""
    try:
        saved = [os.dup(1), os.dup(2)]
    except OSError:  # no real file descriptors (embedded interpreters): do nothing
        yield
        return
    sys.stdout.flush()
    sys.stderr.flush()
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        yield
    finally:
        _flush_c_stdio()
        sys.stdout.flush()
        sys.stderr.flush()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, devnull):
            os.close(fd)
