"""Progress display for long work (tqdm), silenced with ``progress=False``; and stopping it.

Long loops run chunk by chunk (:func:`run_chunks`). A caller that runs them on a thread can
ask them to stop (:func:`stop_on`): the loop ends at its next chunk boundary by raising
:class:`Stopped`, so a run interrupted in its main thread does not wait for the trainings
still running on other threads. A caller can also say what the work is for
(:func:`labelled`): every bar of the thread then names it, e.g. "seed 0, one-step SOM: SOM
area (Kohonen)", so that bars of networks trained side by side can be told apart.
"""

from __future__ import annotations

import contextlib
import sys
import threading
from collections.abc import Callable, Iterator

import numpy as np
from tqdm.std import tqdm  # text bars on stderr, also in a notebook without ipywidgets


class Stopped(RuntimeError):
    """Long work ended at a chunk boundary because its caller asked it to (:func:`stop_on`)."""


_local = threading.local()


@contextlib.contextmanager
def stop_on(event: threading.Event) -> Iterator[None]:
    """In this thread, make every :func:`run_chunks` loop stop once ``event`` is set.

    The check is made before each chunk, so the loop ends within one chunk's time (well
    under a second for the training loops) by raising :class:`Stopped`.
    """
    previous = getattr(_local, "stop", None)
    _local.stop = event
    try:
        yield
    finally:
        _local.stop = previous


@contextlib.contextmanager
def labelled(label: str) -> Iterator[None]:
    """In this thread, prefix every progress bar's description with ``label`` (an inner
    label replaces an outer one until its block ends)."""
    previous = getattr(_local, "label", "")
    _local.label = str(label)
    try:
        yield
    finally:
        _local.label = previous


def current_label() -> str:
    """The label :func:`labelled` set in this thread ('' when none)."""
    return getattr(_local, "label", "")


def progress_bar(total: int, desc: str, enabled: bool = True, unit: str = "sample") -> tqdm:
    """A tqdm bar on stderr counting ``total`` items (``unit``s: samples are counted in
    thousands, ``k``), named ``desc`` after this thread's :func:`labelled` label; a no-op
    bar when not ``enabled``."""
    label = current_label()
    return tqdm(
        total=total,
        desc=f"{label}: {desc}" if label else desc,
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

    Raises
    ------
    Stopped
        The thread's stop event (:func:`stop_on`) was set before a chunk.
    """
    if (
        isinstance(chunk_size, bool)
        or not isinstance(chunk_size, (int, np.integer))
        or chunk_size < 1
    ):
        raise ValueError(f"chunk_size must be a positive integer, got {chunk_size!r}")
    out = []
    stop_event = getattr(_local, "stop", None)
    with progress_bar(total, desc, progress) as bar:
        for start in range(0, total, chunk_size):
            if stop_event is not None and stop_event.is_set():
                raise Stopped(f"{desc} stopped after {start} of {total}")
            stop = min(start + chunk_size, total)
            out.append(train_chunk(start, stop))
            bar.update(stop - start)
    return np.asarray(out)
