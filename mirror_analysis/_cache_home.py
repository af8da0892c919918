"""Where mirror-analysis keeps what it computes: the cache folder, and its compiled code.

The cache folder is ``$MIRROR_ANALYSIS_CACHE`` when that is set (and not blank), else
``~/.cache/mirror-analysis``; every command also takes ``--cache-dir``. The compiled
training loops (numba's cache of :mod:`mirror_analysis.model.kernels`) are kept in its
``numba/`` subfolder, never beside the installed package: a cache written into
``site-packages/mirror_analysis/`` outlives an uninstall and then shadows the next
(editable) install of the package. ``$NUMBA_CACHE_DIR``, when set, is numba's own setting
and is used as it is.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path

#: The environment variable that moves the cache folder.
CACHE_ENV = "MIRROR_ANALYSIS_CACHE"
#: The cache folder's subfolder of compiled code.
COMPILED_FOLDER = "numba"


def default_cache_dir() -> Path:
    """``$MIRROR_ANALYSIS_CACHE`` if set and not blank, else ``~/.cache/mirror-analysis``."""
    env = os.environ.get(CACHE_ENV, "")
    return Path(env).expanduser() if env.strip() else Path("~/.cache/mirror-analysis").expanduser()


def compiled_code_dir() -> Path | None:
    """The folder of the compiled training loops, created if needed; None if it cannot be.

    ``<cache folder>/numba``. None when the folder cannot be created or written (a
    read-only home): the loops are then compiled in memory in each process, and nothing
    is written anywhere.
    """
    folder = default_cache_dir() / COMPILED_FOLDER
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / f".write-test-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError:
        return None
    return folder


@contextlib.contextmanager
def numba_cache() -> Iterator[bool]:
    """Within the block, numba functions compiled with ``cache=...`` the value yielded are
    cached in :func:`compiled_code_dir` (or in ``$NUMBA_CACHE_DIR`` when the user set it).

    Yields False when no such folder can be written: compile without a cache then, so that
    numba never falls back to the package's own ``__pycache__``. numba chooses a
    function's cache folder when it is decorated, so the setting is restored on leaving and
    other libraries' numba caches are left where they were.
    """
    from numba import config

    if config.CACHE_DIR:  # the user's NUMBA_CACHE_DIR
        yield True
        return
    folder = compiled_code_dir()
    if folder is None:
        yield False
        return
    previous, config.CACHE_DIR = config.CACHE_DIR, str(folder)
    try:
        yield True
    finally:
        config.CACHE_DIR = previous
