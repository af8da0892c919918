"""Wall clock of the whole probing (every ``probe_*`` section and the claims) from cached networks.

The budget: probing 10 paper-preset seeds in at most 10 minutes on this 2-core
machine. The cache given with ``--cache-dir`` must hold the trained networks of those seeds
(``mirror-analysis reproduce --preset paper --seeds 10``); it is copied to a temporary
folder without its probing results, so every probing result is computed again from the
cached demonstrations and networks while the cache itself is left untouched. The plain
reference, in the same run, is the time of one fixed numpy workload (a 1,500 x 1,024 by
1,024 x 1,024 product, 50 times) measured before and after: it shows how loaded the machine
was, since these machines are noisy.

    python benchmarks/bench_probe_seeds.py --cache-dir DIR [--seeds 10] [--workers 2]
"""

from __future__ import annotations

import argparse
import platform
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from analyses import pipeline
from analyses.common import reproduce_config

BUDGET_SECONDS = 600.0


def calibration() -> float:
    """Seconds of a fixed dense workload (the plain reference for the machine's load)."""
    rng = np.random.default_rng(0)
    a, b = rng.random((1500, 1024)), rng.random((1024, 1024))
    t0 = time.perf_counter()
    for _ in range(50):
        a @ b
    return time.perf_counter() - t0


def copy_without_probing(cache: Path, into: Path) -> int:
    """Copy ``cache`` to ``into`` leaving out probing results; returns how many were left out."""
    left_out = 0

    def ignore(folder: str, names: list[str]) -> list[str]:
        nonlocal left_out
        if Path(folder).name != "results":
            return []
        dropped = [n for n in names if n.startswith("probe")]
        left_out += len(dropped)
        return dropped

    shutil.copytree(cache, into, ignore=ignore)
    return left_out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cache-dir", type=Path, required=True)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--preset", default="paper")
    args = parser.parse_args()
    config = reproduce_config(args.preset, seeds=args.seeds)
    before = calibration()
    with tempfile.TemporaryDirectory() as tmp:
        cache = Path(tmp) / "cache"
        dropped = copy_without_probing(args.cache_dir, cache)
        t0 = time.perf_counter()
        summary = pipeline.run(
            config,
            out=Path(tmp) / "report",
            only=[*pipeline.PROBING, pipeline.CLAIMS],
            workers=args.workers,
            cache_dir=cache,
            progress=False,
        )
        wall = time.perf_counter() - t0
    after = calibration()
    print(f"machine: {platform.processor() or platform.machine()}, workers {args.workers}")
    print(f"probing results left out of the copied cache: {dropped} files")
    print(f"reference workload: {before:.2f} s before, {after:.2f} s after")
    print(
        f"probing {args.seeds} {args.preset}-preset seeds from cached networks: {wall:.0f} s "
        f"(budget {BUDGET_SECONDS:.0f} s: {'within' if wall <= BUDGET_SECONDS else 'OVER'})"
    )
    stages = summary["runs"][-1]["stage_seconds_summed_over_seeds"]
    for name, seconds in sorted(stages.items(), key=lambda kv: -kv[1]):
        print(f"  {name:24s} {seconds:7.1f} s (summed over seeds)")


if __name__ == "__main__":
    main()
