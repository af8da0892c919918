"""Export of one paper-preset seed's recording to NWB: seconds and megabytes.

Loads seed 0 of a reproduction cache (``mirror-analysis reproduce`` fills it; the probing
trials and unit classes come from ``mirror-analysis probe`` or are computed here), builds
the blocks ``mirror-analysis export`` writes (the intact network in all six conditions, a
stimulated and a lesioned one in observation and execution) and times
:func:`mirror_analysis.probing.formats.nwb.write_nwb` without and with the Poisson spike readout.
The plain
reference, in the same run, writes the same arrays with h5py alone (one gzip-4 + shuffle
dataset per block and probe, no NWB structure): the floor of compressing these bytes.

    python benchmarks/bench_export.py --cache-dir CACHE [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np


def plain_hdf5(blocks, path: Path) -> None:
    import h5py

    with h5py.File(path, "w") as fh:
        for b, rec in enumerate(blocks):
            for (condition, probe), arr in rec.arrays.items():
                fh.create_dataset(
                    f"{b}/{condition}/{probe}",
                    data=arr,
                    compression="gzip",
                    compression_opts=4,
                    shuffle=True,
                )


def timed(fn, repeats: int) -> tuple[float, list[float]]:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cache-dir", type=Path, required=True)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()

    from analyses.common import reproduce_config
    from analyses.export import blocks, step_seconds
    from analyses.probing import unit_classes
    from analyses.subjects import Subject
    from mirror_analysis.probing.formats.nwb import write_nwb
    from mirror_analysis.probing.probes import read_nwb

    subject = Subject(reproduce_config("paper"), 0, args.cache_dir, progress=False)
    t0 = time.perf_counter()
    recs = blocks(subject)
    classes = unit_classes(subject)
    units = classes[classes["definition"] == "field"]
    print(f"recording the blocks: {time.perf_counter() - t0:.1f} s")
    raw = sum(a.nbytes for r in recs for a in r.arrays.values())
    steps = sum(len(r.trials) * len(r.conditions) for r in recs)
    print(f"{len(recs)} blocks, {steps} presented steps, {raw / 1e6:.1f} MB of float32 arrays")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        cases = {
            "plain h5py (reference)": lambda: plain_hdf5(recs, folder / "plain.h5"),
            "write_nwb": lambda: write_nwb(
                recs, folder / "rec.nwb", units=units, step_seconds=step_seconds(), overwrite=True
            ),
            "write_nwb --spikes": lambda: write_nwb(
                recs,
                folder / "spikes.nwb",
                units=units,
                step_seconds=step_seconds(),
                spikes=np.random.default_rng(0),
                overwrite=True,
            ),
        }
        files = {"plain h5py (reference)": "plain.h5", "write_nwb": "rec.nwb"}
        files["write_nwb --spikes"] = "spikes.nwb"
        for name, fn in cases.items():
            median, times = timed(fn, args.repeats)
            size = os.path.getsize(folder / files[name]) / 1e6
            runs = ", ".join(f"{t:.1f}" for t in times)
            print(f"{name:<24} median {median:6.1f} s (runs {runs}); file {size:6.1f} MB")
        median, _ = timed(lambda: read_nwb(folder / "rec.nwb"), args.repeats)
        print(f"{'read_nwb':<24} median {median:6.1f} s")
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, {platform.python_version()}")


if __name__ == "__main__":
    main()
