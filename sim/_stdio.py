"""Keeping PyBullet's C-level chatter ("argv[0]=", "pybullet build time") off
the standard streams: `ciqr sim bus` promises the pty path as line one of
stdout, and an error must be the only line on stderr."""

from __future__ import annotations

import ctypes
import os
import sys
from contextlib import contextmanager


@contextmanager
def c_output_silenced(fds: tuple[int, ...] = (1,)):
    """Send file descriptors `fds` (default: stdout) to /dev/null while the
    block runs, C printf included. Python exceptions still propagate: only
    what C writes directly is lost."""
    sys.stdout.flush()
    sys.stderr.flush()
    libc = ctypes.CDLL(None)
    saved = [os.dup(fd) for fd in fds]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        for fd in fds:
            os.dup2(devnull, fd)
        yield
    finally:
        libc.fflush(None)  # C's buffered output goes to /dev/null, not later to the real streams
        for fd, copy in zip(fds, saved):
            os.dup2(copy, fd)
            os.close(copy)
        os.close(devnull)


def c_stdout_silenced():
    """c_output_silenced() of stdout alone."""
    return c_output_silenced((1,))
