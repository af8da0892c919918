"""Wall clock and peak memory of ``mirror-analysis reproduce`` from an empty cache, as a new user.

Runs README's first command (``mirror-analysis reproduce``, built-in default configuration:
preset ``paper``, one seed, every usable core) in a subprocess with an empty cache folder,
and, in the same run, the serial reference (``--workers 1``: one process, one thing at a
time). For each it prints the wall clock, the CPU time of the whole process tree, the peak
resident memory summed over the process tree (sampled every 0.1 s with psutil) and the stage
times of the report's ``summary.json``; then it checks that both runs wrote byte-identical
result tables (``tables/*.csv``).

numba's compilation cache is warmed first (a fresh install compiles the training loops once,
in the first run, whichever command it is), so both runs see the same installation.

    python benchmarks/bench_reproduce.py [--preset paper] [--seeds 1] [--with-probing]
        [--workers N] [--no-serial] [--repeats 1]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import psutil

from sim_bullet.workers import usable_cpus

#: The project's time budgets on its 2-core machine (paper preset, cold cache; docs/speed.md).
BUDGETS = {(1, False): 150.0, (10, True): 900.0}


def warm_numba() -> float:
    """Compile (or load) the training loops once; returns the seconds it took."""
    code = (
        "import numpy as np\n"
        "from mirror_analysis import MirrorNetwork, preset\n"
        "from mirror_analysis.synthetic import toy_demonstrations\n"
        "c = preset('quick')\n"
        "c = c.replace(training=c.training.__class__(hm_samples=64, som_samples=64))\n"
        "MirrorNetwork(c).fit(toy_demonstrations(64, np.random.default_rng(0)), progress=False)\n"
    )
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], check=True)
    return time.perf_counter() - t0


def run_measured(argv: list[str], interval: float = 0.1) -> dict[str, float]:
    """Run ``argv``; wall seconds, CPU seconds and peak RSS (MiB) of its process tree."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL)
    root = psutil.Process(proc.pid)
    peak = 0
    cpu: dict[int, float] = {}
    while proc.poll() is None:
        rss = 0
        try:
            members = [root, *root.children(recursive=True)]
        except psutil.Error:
            members = []
        for member in members:
            try:
                with member.oneshot():
                    rss += member.memory_info().rss
                    times = member.cpu_times()
                    cpu[member.pid] = times.user + times.system
            except psutil.Error:
                pass
        peak = max(peak, rss)
        time.sleep(interval)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed with exit status {proc.returncode}")
    return {"wall": wall, "cpu": sum(cpu.values()), "peak_mib": peak / 2**20}


def reproduce(folder: Path, options: list[str]) -> dict[str, Any]:
    """One cold run of ``mirror-analysis reproduce`` into ``folder``."""
    cache, out = folder / "cache", folder / "report"
    argv = [
        sys.executable,
        "-m",
        "mirror_analysis",
        "reproduce",
        *options,
        "--cache-dir",
        str(cache),
        "--out",
        str(out),
        "--quiet",
    ]
    measured = run_measured(argv)
    summary = json.loads((out / "summary.json").read_text())
    tables = {p.name: p.read_bytes() for p in sorted((out / "tables").glob("*.csv"))}
    return {**measured, "run": summary["runs"][-1], "tables": tables}


def median_wall(runs: list[dict[str, Any]]) -> float:
    return statistics.median(r["wall"] for r in runs)


def describe(name: str, runs: list[dict[str, Any]]) -> None:
    walls = [r["wall"] for r in runs]
    last = runs[-1]
    each = ", ".join(f"{w:.1f}" for w in walls)
    print(
        f"{name:<34}wall {statistics.median(walls):7.1f} s (runs {each})"
        f"  CPU {last['cpu']:7.1f} s  peak memory {last['peak_mib']:6.0f} MiB"
        f"  engine {last['run']['engine']}, workers {last['run']['workers']}"
    )
    for stage, seconds in last["run"]["stage_seconds_summed_over_seeds"].items():
        print(f"    {stage:<30}{seconds:8.1f} s")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="paper")
    parser.add_argument("--seeds", type=int, default=1)
    parser.add_argument("--with-probing", action="store_true")
    parser.add_argument("--workers", type=int, help="default: the command's own default")
    parser.add_argument("--no-serial", action="store_true", help="skip the serial reference")
    parser.add_argument("--repeats", type=int, default=1)
    args = parser.parse_args()
    options = ["--preset", args.preset, "--seeds", str(args.seeds)]
    if args.with_probing:
        options.append("--with-probing")
    parallel = options + (["--workers", str(args.workers)] if args.workers else [])
    print(
        f"machine: {platform.processor() or platform.machine()}, {usable_cpus()} usable CPUs, "
        f"{psutil.virtual_memory().total / 2**30:.0f} GiB; load average "
        f"{os.getloadavg()[0]:.2f}; python {platform.python_version()}"
    )
    print(f"numba cache warm-up: {warm_numba():.1f} s")
    runs: dict[str, list[dict[str, Any]]] = {"default": [], "serial": []}
    with tempfile.TemporaryDirectory(prefix="bench-reproduce-") as tmp:
        for k in range(args.repeats):
            for name, opts in (("default", parallel), ("serial", [*options, "--workers", "1"])):
                if name == "serial" and args.no_serial:
                    continue
                folder = Path(tmp) / f"{name}-{k}"
                runs[name].append(reproduce(folder, opts))
                shutil.rmtree(folder)
    print(f"mirror-analysis reproduce {' '.join(options)} from an empty cache:")
    describe("default (every usable core)", runs["default"])
    if runs["serial"]:
        describe("serial reference (--workers 1)", runs["serial"])
        fast, slow = runs["default"][-1], runs["serial"][-1]
        same = fast["tables"] == slow["tables"]
        differ = sorted(k for k in fast["tables"] if fast["tables"][k] != slow["tables"].get(k))
        ratio = median_wall(runs["serial"]) / median_wall(runs["default"])
        print(
            f"speed-up x{ratio:.2f}; "
            f"result tables byte-identical: {same} ({len(fast['tables'])} tables"
            + (f"; differ: {differ}" if differ else "")
            + ")"
        )
    budget = BUDGETS.get((args.seeds, args.with_probing))
    if budget is not None and args.preset == "paper":
        wall = median_wall(runs["default"])
        print(f"budget {budget:.0f} s: {'within' if wall <= budget else 'OVER'}")


if __name__ == "__main__":
    main()
