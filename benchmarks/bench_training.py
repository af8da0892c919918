"""Training speed: microseconds per sample for the HM and SOM areas.

Prints, in one run on the same machine, the compiled (numba) loop, a plain numpy
reference of the same equations (the public one-step methods, sample by sample), and
MiniSom on the same 24 x 24 x 1104 map, with the ratios. With ``--full`` it also trains the
whole hierarchy at paper scale (500,000 examples per layer) and reports the wall time.

    python benchmarks/bench_training.py [--samples 40000] [--full]
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numba
import numpy as np

from mirror_analysis import MirrorNetwork, preset
from mirror_analysis.config import HMConfig, SOMConfig
from mirror_analysis.hm import HMArea
from mirror_analysis.som import SigmaSchedule, SOMArea
from mirror_analysis.synthetic import toy_demonstrations


def timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def hm_inputs(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    net = MirrorNetwork(preset("paper"))
    codes = net.encode_demonstrations(toy_demonstrations(n, rng))
    return np.concatenate([codes.vision, codes.motor], axis=1), codes.lr_scale


def bench_hm(n: int, n_ref: int, rng: np.random.Generator) -> tuple[float, float]:
    Z, scale = hm_inputs(max(n, n_ref), rng)
    HMArea(100, HMConfig()).fit(Z[:64], scale[:64], progress=False)  # compile
    fast = timed(lambda: HMArea(100, HMConfig()).fit(Z[:n], scale[:n], progress=False)) / n
    ref = HMArea(100, HMConfig())
    slow = timed(lambda: ref.fit(Z[:n_ref], scale[:n_ref], engine="numpy", progress=False))
    return fast * 1e6, slow / n_ref * 1e6


def bench_som(n: int, n_ref: int, rng: np.random.Generator) -> tuple[float, float, float, float]:
    I = rng.uniform(0, 1, (max(n, n_ref), 1104)).astype(np.float32)
    schedule = SigmaSchedule()  # the paper's schedule, compressed to n steps
    SOMArea(1104, SOMConfig()).fit(I[:64], progress=False)  # compile
    fast = timed(lambda: SOMArea(1104, SOMConfig()).fit(I[:n], schedule, progress=False)) / n
    # the plain reference over the same mix of phases: wide (sigma 12 -> 1) and narrow
    sig = schedule(n_ref)
    ref = SOMArea(1104, SOMConfig())
    slow = timed(lambda: [ref.update_step(I[k], sig[k]) for k in range(n_ref)]) / n_ref
    minisom = bench_minisom(I[:n_ref])
    exact = SOMArea(1104, SOMConfig(neighbourhood_cutoff=0.0))
    untruncated = timed(lambda: exact.fit(I[:n], schedule, progress=False)) / n
    return fast * 1e6, slow * 1e6, minisom * 1e6, untruncated * 1e6


def bench_minisom(I: np.ndarray) -> float:
    from minisom import MiniSom

    som = MiniSom(
        24,
        24,
        I.shape[1],
        sigma=12.0,
        learning_rate=0.01,
        neighborhood_function="gaussian",
        random_seed=0,
    )
    data = I.astype(np.float64)
    return timed(lambda: som.train(data, len(data), random_order=False)) / len(data)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=40_000)
    parser.add_argument("--reference-samples", type=int, default=400)
    parser.add_argument("--full", action="store_true", help="also train at paper scale")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"numba {numba.__version__} ({numba.get_num_threads()} threads), numpy {np.__version__}"
    )
    hm_fast, hm_slow = bench_hm(args.samples, args.reference_samples, rng)
    som_fast, som_slow, som_mini, som_exact = bench_som(args.samples, args.reference_samples, rng)
    rows = [
        ("HM area 32x32 on 100 inputs, wake+sleep", hm_fast, hm_slow, None),
        ("SOM area 24x24 on 1104 inputs, paper schedule", som_fast, som_slow, som_mini),
    ]
    print(
        f"\n{'layer':<48}{'numba us':>10}{'numpy us':>10}{'ratio':>8}{'MiniSom us':>12}{'ratio':>8}"
    )
    for name, fast, slow, mini in rows:
        mini_txt = f"{mini:>12.1f}{mini / fast:>7.1f}x" if mini else f"{'-':>12}{'-':>8}"
        print(f"{name:<48}{fast:>10.1f}{slow:>10.1f}{slow / fast:>7.1f}x{mini_txt}")
    print(f"SOM without neighbourhood truncation (cutoff 0): {som_exact:.1f} us/sample")
    total = 500_000 * (hm_fast + som_fast) / 1e6
    print(f"\nprojected paper scale (500,000 samples per layer): {total:.0f} s")
    if args.full:
        net = MirrorNetwork(preset("paper"))
        data = toy_demonstrations(100_000, rng)
        t = timed(lambda: net.fit(data, progress=False))
        print(f"measured paper scale, both layers (MirrorNetwork.fit, preset 'paper'): {t:.0f} s")


if __name__ == "__main__":
    main()
