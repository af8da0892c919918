"""Recording throughput of the probing toolkit: unit-steps per second.

A paper-scale hierarchy (32 x 32 HM, 24 x 24 SOM) is recorded over demonstration steps in
every condition (observation, execution, vision only, language only, null) with
:func:`mirror_analysis.probing.probes.record`, which passes the whole batch of trial steps through
the
network at once; the plain reference, in the same run, records the same steps one at a
time through ``recognise``/``perform`` (what a user would write with a loop). A unit-step is
one unit's value at one trial step in one condition. Also reports the memory of the reference
recording (20 episodes x 25 steps x 1,600 units x 4 conditions x 5 seeds) and the speed of
streaming the long-form table to Parquet.

    python benchmarks/bench_probing.py [--steps 1500] [--reference-steps 150]
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from mirror_analysis import MirrorNetwork, preset
from mirror_analysis.probing.probes import (
    CONDITIONS,
    RECOGNITION_CONDITIONS,
    condition_inputs,
    record,
)
from mirror_analysis.synthetic import toy_demonstrations


def unit_steps(rec) -> int:
    return sum(a.size for a in rec.arrays.values())


def reference(net: MirrorNetwork, trials) -> float:
    """Seconds to record the same signals one step and one condition at a time."""
    t0 = time.perf_counter()
    for condition in CONDITIONS:
        vision, motor, language = condition_inputs(net, trials, condition)
        for k in range(len(trials)):
            if condition in RECOGNITION_CONDITIONS:
                net.recognise(vision[k], motor[k])
            else:
                net.perform(vision[k], language[k])
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1500, help="trial steps recorded")
    parser.add_argument("--reference-steps", type=int, default=150)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    net = MirrorNetwork(preset("paper"))
    net.is_fitted_ = True  # untrained weights: the same arithmetic as a trained network's
    trials = toy_demonstrations(args.steps, rng)
    record(net, trials.iloc[:10])  # warm up
    times = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        rec = record(net, trials)
        times.append(time.perf_counter() - t0)
    fast = float(np.median(times))
    n_fast = unit_steps(rec)
    small = trials.iloc[: args.reference_steps].reset_index(drop=True)
    slow = reference(net, small)
    n_slow = unit_steps(record(net, small))
    fast_rate, slow_rate = n_fast / fast, n_slow / slow

    # the reference recording: 20 episodes x 25 steps x 1,600 units x 4 conditions x 5 seeds
    reference_bytes = 20 * 25 * 1600 * 4 * 5 * np.dtype(np.float32).itemsize
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "recording.parquet"
        t0 = time.perf_counter()
        rec.to_parquet(str(path))
        parquet_s = time.perf_counter() - t0
        size = path.stat().st_size
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores")
    print(
        f"record(): {args.steps} steps x {len(CONDITIONS)} conditions, every probe: "
        f"{fast * 1e3:.0f} ms median of {args.repeats} -> {fast_rate / 1e6:.1f} M unit-steps/s"
    )
    print(
        f"plain reference (one step at a time, {args.reference_steps} steps): "
        f"{slow * 1e3:.0f} ms -> {slow_rate / 1e6:.2f} M unit-steps/s; "
        f"record() is {fast_rate / slow_rate:.1f}x faster"
    )
    print(f"arrays of this recording: {sum(a.nbytes for a in rec.arrays.values()) / 1e6:.0f} MB")
    print(f"the reference recording (5 seeds) as float32 arrays: {reference_bytes / 1e6:.0f} MB")
    print(
        f"long-form Parquet stream: {n_fast / parquet_s / 1e6:.1f} M rows/s, "
        f"{size / 1e6:.0f} MB on disk"
    )


if __name__ == "__main__":
    main()
