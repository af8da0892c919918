"""Tasks of one seed on threads (``analyses.engines.Concurrent``) and stopping long loops."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from analyses.engines import Concurrent
from mirror_analysis.progress import Stopped, run_chunks, stop_on


def test_tasks_run_after_the_tasks_they_need_and_give_their_results():
    order: list[str] = []
    lock = threading.Lock()

    def task(name: str, seconds: float):
        def run() -> str:
            time.sleep(seconds)
            with lock:
                order.append(name)
            return name.upper()

        return run

    with Concurrent(2) as tasks:
        tasks.submit("slow", task("slow", 0.3))
        tasks.submit("fast", task("fast", 0.0))
        tasks.submit("after slow", task("after slow", 0.0), after=("slow",))
        assert tasks.result("after slow") == "AFTER SLOW"
    assert order.index("slow") < order.index("after slow")
    assert order[0] == "fast"  # ran beside 'slow', not after it


def test_one_thread_runs_each_task_at_once_in_the_calling_thread():
    seen: list[str] = []
    with Concurrent(1) as tasks:
        tasks.submit("a", lambda: seen.append(threading.current_thread().name))
        assert seen == [threading.current_thread().name]  # before anyone asked for it


def test_a_failing_task_reports_its_exception():
    def boom() -> None:
        raise ValueError("bad task")

    for threads in (1, 2):
        with pytest.raises(ValueError, match="bad task"), Concurrent(threads) as tasks:
            tasks.submit("boom", boom)
            tasks.result("boom")
        with pytest.raises(ValueError, match="bad task"), Concurrent(threads) as tasks:
            tasks.submit("boom", boom)  # nobody asks for its result: reported on exit


def test_an_interruption_stops_the_running_loops_at_their_next_chunk():
    chunks: list[int] = []

    def train_chunk(start: int, stop: int) -> float:
        chunks.append(start)
        time.sleep(0.01)
        return 0.0

    def long_training() -> np.ndarray:
        return run_chunks(10_000, 1, False, "long", train_chunk)

    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt), Concurrent(2) as tasks:
        tasks.submit("long", long_training)
        while not chunks:
            time.sleep(0.01)
        raise KeyboardInterrupt
    assert time.perf_counter() - t0 < 5.0  # 10,000 chunks would take 100 s
    assert 0 < len(chunks) < 10_000


def test_stop_on_ends_a_loop_in_its_thread_only():
    event = threading.Event()
    event.set()
    with stop_on(event), pytest.raises(Stopped, match="stopped after 0 of 5"):
        run_chunks(5, 1, False, "stopped", lambda a, b: 0.0)
    assert len(run_chunks(5, 1, False, "free", lambda a, b: 0.0)) == 5  # outside the scope


def test_bad_task_graphs_are_refused():
    with pytest.raises(ValueError, match="threads=0; expected an integer >= 1"):
        Concurrent(0)
    with Concurrent(2) as tasks:
        tasks.submit("a", lambda: 1)
        with pytest.raises(ValueError, match="submitted already"):
            tasks.submit("a", lambda: 2)
        with pytest.raises(ValueError, match=r"comes after \['b'\], which are not submitted"):
            tasks.submit("c", lambda: 3, after=("b",))
        with pytest.raises(ValueError, match="no task 'd'"):
            tasks.result("d")
