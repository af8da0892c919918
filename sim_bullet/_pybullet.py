"""PyBullet without its banners: imported, and its clients connected, with C output silenced.

The PyBullet C library prints ``pybullet build time: ...`` to file descriptor 2 (standard
error) when it is imported, and ``argv[0]=`` to file descriptor 1 (standard output) when a
client connects: from C, past ``sys.stdout`` and ``sys.stderr`` (so
``contextlib.redirect_stdout`` does not catch it), into a command's output, a pipe or a
notebook's cell. :func:`quiet_c_output` sends such file descriptors to ``/dev/null`` for
the duration of a block; this module imports PyBullet inside it (standard output and
error), and every client is connected inside it (standard output only,
:class:`sim_bullet.arena.Arena`). Import ``pybullet`` and ``BulletClient`` from here.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from collections.abc import Iterator

#: The file descriptors of standard output and standard error.
STDOUT_FD, STDERR_FD = 1, 2


def _flush_c_stdio() -> None:
    """Flush C's stdio buffers (a pipe's output is fully buffered: without this, the text
    would be written after fd 1 is restored)."""
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError, TypeError):  # pragma: no cover - no C library by name
        pass


@contextlib.contextmanager
def quiet_c_output(fds: tuple[int, ...] = (STDOUT_FD,)) -> Iterator[None]:
    """Within the block, what anything writes to the file descriptors ``fds`` (default:
    standard output) goes to ``/dev/null``; each is restored afterwards (also on an
    exception). ``sys.stdout`` and ``sys.stderr`` are flushed first, so nothing written
    before the block is lost. A descriptor that is not open is left alone."""
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(AttributeError, OSError, ValueError):
            stream.flush()
    saved: dict[int, int] = {}
    for fd in fds:
        with contextlib.suppress(OSError):  # not open: nothing to silence
            saved[fd] = os.dup(fd)
    if not saved:
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        _flush_c_stdio()  # what C wrote before the block goes where it belongs
        for fd in saved:
            os.dup2(devnull, fd)
        yield
    finally:
        _flush_c_stdio()
        for fd, copy in saved.items():
            os.dup2(copy, fd)
            os.close(copy)
        os.close(devnull)


with quiet_c_output((STDOUT_FD, STDERR_FD)):  # "pybullet build time: ..." on fd 2
    import pybullet
    from pybullet_utils.bullet_client import BulletClient

__all__ = ["BulletClient", "pybullet", "quiet_c_output"]
