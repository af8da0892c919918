"""Overhead of the cache's integrity checks on a warm ``reproduce --preset quick``.

Every cached entry (demonstrations, docking learner, models, results) is read through
its sidecar: the key, the recorded fields and the SHA-256 of the data file are checked, and
a model is loaded and checked for its configuration hash, seed and fitted state. The plain
reference, in the same run, is the same warm run with those checks switched off (the
sidecar is read, nothing is verified). Runs alternate between the two to share the
machine's noise; the medians are compared.

    python benchmarks/bench_cache.py [--repeats 5] [--cache-dir DIR]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import platform
import statistics
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from unittest import mock

from analyses import common, entries, pipeline
from analyses.common import reproduce_config
from sim_bullet import _cache, demonstrations, docking


def unchecked_read_entry(path: Path, key: str, expected: dict | None = None) -> dict:
    """The sidecar, trusted as it is: no key, field or checksum check."""
    return json.loads(_cache.sidecar_path(path).read_text())


@contextlib.contextmanager
def integrity_checks(on: bool) -> Iterator[None]:
    if on:
        yield
        return
    with contextlib.ExitStack() as stack:
        for module in (entries, demonstrations, docking):
            stack.enter_context(mock.patch.object(module, "read_entry", unchecked_read_entry))
        yield


def warm_run(out: Path, cache: Path) -> float:
    common.teacher_for.cache_clear()
    t0 = time.perf_counter()
    pipeline.run(reproduce_config("quick"), out=out, cache_dir=cache, progress=False)
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--cache-dir", type=Path, help="a cache to reuse (default: a new one)")
    args = parser.parse_args()
    logging.basicConfig(level=logging.ERROR)
    with tempfile.TemporaryDirectory() as tmp:
        cache = args.cache_dir or Path(tmp) / "cache"
        out = Path(tmp) / "report"
        t0 = time.perf_counter()
        warm_run(out, cache)  # fills the cache (cold)
        print(f"cold run (fills the cache): {time.perf_counter() - t0:.1f} s")
        times: dict[bool, list[float]] = {True: [], False: []}
        for _ in range(args.repeats):
            for on in (False, True):
                with integrity_checks(on):
                    times[on].append(warm_run(out, cache))
    checked, plain = statistics.median(times[True]), statistics.median(times[False])
    print(f"machine: {platform.machine()}, {platform.python_version()}")
    print(f"warm run without checks (reference): median {plain:.2f} s  {times[False]}")
    print(f"warm run with checks:                median {checked:.2f} s  {times[True]}")
    print(f"overhead of the integrity checks: {100 * (checked - plain) / plain:+.1f} %")


if __name__ == "__main__":
    main()
