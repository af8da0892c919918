"""The engines that run the seeds of an experiment (in process, joblib processes, or Dask),
and the threads that run the independent trainings of one seed (:class:`Concurrent`).

Each seed's work is deterministic, so the engine never changes a result. Whatever ends the
parent (Ctrl-C, SIGTERM, SIGKILL), its joblib workers end with it
(:func:`sim_bullet.workers.watch_parent`); SIGTERM is handled as Ctrl-C by
:func:`sigterm_as_interrupt`. An unreachable Dask scheduler fails within a bounded wait,
before any work when :func:`connect_scheduler` is called first.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable, Iterable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from mirror_analysis._signals import sigterm_as_interrupt
from mirror_analysis.progress import progress_bar, stop_on
from sim_bullet.workers import cap_workers, watch_parent

__all__ = ["Concurrent", "WatchedJob", "connect_scheduler", "run_seeds", "sigterm_as_interrupt"]

T = TypeVar("T")

#: Seconds to wait for a Dask scheduler before giving up.
CONNECT_TIMEOUT = 10.0


@dataclass(frozen=True)
class WatchedJob(Generic[T]):
    """``job(seed)`` run in a worker process that ends as soon as ``parent_pid`` dies.

    Picklable (a module-level class) as long as ``job`` is. In the parent itself (a
    backend that fell back to running in process) there is no parent to watch.

    Parameters
    ----------
    job : callable
        The work for one seed.
    parent_pid : int
        ``os.getpid()`` of the process that hands out the jobs, read there.
    """

    job: Callable[[int], T]
    parent_pid: int

    def __call__(self, seed: int) -> T:
        if os.getpid() != self.parent_pid:
            watch_parent(self.parent_pid)
        return self.job(seed)


def connect_scheduler(scheduler: str | Any, *, timeout: float = CONNECT_TIMEOUT) -> Any:
    """A ``distributed.Client`` connected to ``scheduler``, within ``timeout`` seconds.

    Call it before any work starts, so that a wrong address fails at once, and pass the
    client to :func:`run_seeds` (the caller then closes it).

    Parameters
    ----------
    scheduler : str or distributed.Client
        A scheduler address such as ``'tcp://host:8786'``; a client is returned as it is.
    timeout : float
        Seconds to wait for the scheduler.

    Returns
    -------
    distributed.Client

    Raises
    ------
    RuntimeError
        If the 'dask' extra is missing, or the scheduler cannot be reached in time (a
        one-line message naming the address).
    ValueError
        If ``scheduler`` is neither a string nor a client.
    """
    try:
        from distributed import Client
    except ImportError as exc:  # pragma: no cover - depends on the extra
        raise RuntimeError(
            "--scheduler needs the 'dask' extra: pip install 'mirror-analysis[dask]'"
        ) from exc
    if isinstance(scheduler, Client):
        return scheduler
    if not isinstance(scheduler, str):
        raise ValueError(
            f"scheduler={scheduler!r}; expected a Dask scheduler address such as "
            "'tcp://host:8786' or a distributed.Client"
        )
    try:
        return Client(scheduler, timeout=f"{timeout}s")
    except Exception as exc:
        reason = (str(exc).splitlines() or [type(exc).__name__])[0]
        raise RuntimeError(
            f"cannot reach a Dask scheduler at {scheduler!r} within {timeout:g} s ({reason}); "
            "expected the address of a running scheduler, such as 'tcp://host:8786'"
        ) from exc


def run_seeds(
    job: Callable[[int], T],
    seeds: Iterable[int],
    *,
    workers: int = 1,
    scheduler: str | Any | None = None,
    progress: bool = False,
) -> list[T]:
    """Run ``job(seed)`` for every seed: in process, through joblib, or on a Dask cluster.

    Parameters
    ----------
    job : callable
        The work for one seed; picklable for joblib and Dask.
    seeds : iterable of int
        The seeds.
    workers : int
        Joblib (loky) worker processes when there is no scheduler, capped at the seeds and
        the usable CPUs (:func:`sim_bullet.workers.cap_workers`); 1 runs in process. The
        workers end with this process, whatever ends it.
    scheduler : str or distributed.Client, optional
        Run the seeds on this Dask cluster (see :func:`connect_scheduler`); a client passed
        in stays open, one made here is closed.
    progress : bool
        With joblib or Dask, a bar counting the seeds done (the seeds' own bars are not
        shown from other processes).

    Returns
    -------
    list
        The results, in seed order.
    """
    seeds = list(seeds)
    if scheduler is not None:
        from distributed import as_completed

        client = connect_scheduler(scheduler)
        try:
            futures = client.map(job, seeds, pure=False)
            with progress_bar(len(seeds), "seeds done (Dask)", progress, unit="seed") as bar:
                for _ in as_completed(futures):
                    bar.update(1)
            return client.gather(futures)
        finally:
            if client is not scheduler:
                client.close()
    n_jobs = cap_workers(workers, "workers", tasks=len(seeds))
    if n_jobs > 1:
        from joblib import Parallel, delayed

        watched = WatchedJob(job, os.getpid())
        parallel = Parallel(n_jobs=n_jobs, backend="loky", return_as="generator")
        out = []
        desc = f"seeds done ({n_jobs} processes)"
        with progress_bar(len(seeds), desc, progress, unit="seed") as bar:
            for result in parallel(delayed(watched)(s) for s in seeds):
                out.append(result)
                bar.update(1)
        return out
    return [job(s) for s in seeds]


class Concurrent:
    """Named tasks run on ``threads`` threads, each once the tasks it comes ``after`` are done.

    The trainings of one seed are independent computations whose compiled loops release
    the GIL, so threads run them side by side in one process (sharing its memory, with no
    process to start); each one's arithmetic is the same as in a serial run, so the results
    are bit-identical whatever ``threads``. With ``threads=1`` every task runs at once, in
    the calling thread, when it is submitted: the serial reference.

    Use as a context manager. If anything raises inside the block (``KeyboardInterrupt``
    included) or in a task, the tasks still running stop at their next chunk
    (:func:`mirror_analysis.progress.stop_on`), queued ones never start, and the exception
    propagates once every thread has ended.

    Parameters
    ----------
    threads : int
        Threads (an integer >= 1).

    Examples
    --------
    >>> with Concurrent(2) as tasks:
    ...     tasks.submit("a", lambda: 1)
    ...     tasks.submit("b", lambda: tasks.result("a") + 1, after=("a",))
    ...     tasks.result("b")
    2
    """

    def __init__(self, threads: int) -> None:
        if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
            raise ValueError(f"threads={threads!r}; expected an integer >= 1")
        self._pool = ThreadPoolExecutor(threads, "train") if threads > 1 else None
        self._stop = threading.Event()
        self._futures: dict[str, Future] = {}

    def submit(self, name: str, fn: Callable[[], Any], *, after: Iterable[str] = ()) -> None:
        """Run ``fn()`` as task ``name`` once the tasks named in ``after`` are done.

        Raises
        ------
        ValueError
            ``name`` was submitted before, or ``after`` names a task not submitted yet
            (tasks are submitted in an order that respects their dependencies, so a task
            waiting for another never holds the thread that one needs).
        """
        after = tuple(after)
        if name in self._futures:
            raise ValueError(f"task {name!r} was submitted already")
        unknown = [a for a in after if a not in self._futures]
        if unknown:
            raise ValueError(f"task {name!r} comes after {unknown}, which are not submitted yet")
        if self._pool is None:
            future: Future = Future()
            try:
                future.set_result(fn())
            except Exception as exc:
                future.set_exception(exc)
            self._futures[name] = future
            return

        def task() -> Any:
            for a in after:
                self._futures[a].result()
            with stop_on(self._stop):
                return fn()

        self._futures[name] = self._pool.submit(task)

    def result(self, name: str) -> Any:
        """The result of task ``name`` (waiting for it); its exception if it raised."""
        if name not in self._futures:
            raise ValueError(f"no task {name!r}; submitted: {sorted(self._futures)}")
        return self._futures[name].result()

    def __enter__(self) -> Concurrent:
        return self

    def __exit__(self, kind: type | None, *exc: object) -> None:
        if kind is not None:
            self._stop.set()
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=kind is not None)
        if kind is None:
            for future in self._futures.values():
                future.result()  # a task nobody asked for still reports its failure
