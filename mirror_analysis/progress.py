"""Progress display for long work (tqdm), silenced with ``progress=False``."""

from __future__ import annotations

import sys
from collections.abc import Callable

import numpy as np
from tqdm.auto import tqdm


def progress_bar(total: int, desc: str, enabled: bool = True, unit: str = "sample") -> tqdm:
    """A tqdm bar on stderr counting ``total`` items (``unit``s: samples are counted in
    thousands, ``k``); a no-op bar when not ``enabled``."""
    return tqdm(
        total=total,
        desc=desc,
        disable=not enabled,
        unit=unit,
        unit_scale=unit == "sample",
        file=sys.stderr,
        leave=False,
        dynamic_ncols=True,
    )


def run_chunks(
    total: int,
    chunk_size: int,
    progress: bool,
    desc: str,
    train_chunk: Callable[[int, int], float],
) -> np.ndarray:
    """Call ``train_chunk(start, stop)`` over ``range(total)`` in chunks, with a progress bar.

    Returns the value each chunk returned (e.g. its mean error) as an array.
    """
    if (
        isinstance(chunk_size, bool)
        or not isinstance(chunk_size, (int, np.integer))
        or chunk_size < 1
    ):
        raise ValueError(f"chunk_size must be a positive integer, got {chunk_size!r}")
    out = []
    with progress_bar(total, desc, progress) as bar:
        for start in range(0, total, chunk_size):
            stop = min(start + chunk_size, total)
            out.append(train_chunk(start, stop))
            bar.update(stop - start)
    return np.asarray(out)
