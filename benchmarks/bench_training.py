"""Training speed: microseconds per sample for the HM and SOM areas.

Prints, from one run on the same machine: the compiled (numba) loop; a plain numpy
reference of the same equations (the public one-step methods, sample by sample); MiniSom
on the same 24 x 24 x 1104 map; and, for each compiled loop, the bytes it has to move per
sample (every weight read once, every updated weight written once) against a numpy copy of
an array the size of the weights, timed in the same run. Times are medians of ``--repeats``
interleaved rounds, as wall clock and as process CPU time (the CPU time is less disturbed
by other work on the machine). With ``--full`` it also trains the whole hierarchy at paper
scale (500,000 examples per layer) and reports the wall time.

    python benchmarks/bench_training.py [--samples 40000] [--repeats 3] [--full]
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numba
import numpy as np

from mirror_analysis import MirrorNetwork, preset
from mirror_analysis.model.config import HMConfig, SOMConfig
from mirror_analysis.model.hm import HMArea
from mirror_analysis.model.som import SigmaSchedule, SOMArea
from mirror_analysis.reproduction.onestep import OneStepHM
from mirror_analysis.synthetic import toy_demonstrations


def timed(fn: Callable[[], object]) -> tuple[float, float]:
    """Wall-clock and process CPU seconds of one call of ``fn``."""
    w0, c0 = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - w0, time.process_time() - c0


@dataclass
class Timing:
    """Per-sample seconds of one measurement over the rounds: (wall, cpu) pairs."""

    per_sample: list[tuple[float, float]] = field(default_factory=list)

    def add(self, fn: Callable[[], object], n: int) -> None:
        wall, cpu = timed(fn)
        self.per_sample.append((wall / n, cpu / n))

    @property
    def wall_us(self) -> float:
        return float(np.median([w for w, _ in self.per_sample])) * 1e6

    @property
    def cpu_us(self) -> float:
        return float(np.median([c for _, c in self.per_sample])) * 1e6


def hierarchy_hm_inputs(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """The hierarchy's HM inputs (vision + motor, 100) and lr scales of ``n`` toy steps."""
    net = MirrorNetwork(preset("paper"))
    codes = net.encode_demonstrations(toy_demonstrations(n, rng))
    return np.concatenate([codes.vision, codes.motor], axis=1), codes.lr_scale


def onestep_hm_inputs(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """The one-step HM's inputs (language + vision + motor, 180) and lr scales."""
    z, scale = OneStepHM().training_inputs(toy_demonstrations(n, rng))
    return z[:n], scale[:n]


def array_copies(nbytes: int, copies: int) -> Callable[[], object]:
    """``copies`` numpy copies of an ``nbytes`` float32 array, which stays in cache."""
    src = np.ones(nbytes // 4, dtype=np.float32)
    dst = np.empty_like(src)
    np.copyto(dst, src)
    return lambda: [np.copyto(dst, src) for _ in range(copies)]


def som_units_updated(winners: np.ndarray, sigmas: np.ndarray, config: SOMConfig) -> float:
    """Mean number of units per sample whose neighbourhood value reaches the cutoff."""
    area = SOMArea(1, config)
    d2 = ((area.grid_[:, None, :] - area.grid_[None, :, :]) ** 2).sum(axis=-1)
    limit = 2.0 * sigmas**2 * -np.log(config.neighbourhood_cutoff)
    return float(np.mean([(d2[w] <= lim).sum() for w, lim in zip(winners, limit, strict=True)]))


def hm_training(Z: np.ndarray, scale: np.ndarray, engine: str) -> Callable[[], object]:
    """Training a fresh HM area on ``Z`` with one engine."""
    area = HMArea(Z.shape[1], HMConfig())
    return lambda: area.fit(Z, scale, engine=engine, progress=False)


def som_training(I: np.ndarray, config: SOMConfig) -> Callable[[], object]:
    """Training a fresh SOM area on ``I`` (compiled loop) with the paper's schedule."""
    area = SOMArea(I.shape[1], config)
    return lambda: area.fit(I, SigmaSchedule(), progress=False)


def som_reference(I: np.ndarray) -> Callable[[], object]:
    """The plain reference: :meth:`SOMArea.update_step` sample by sample, paper schedule."""
    area = SOMArea(I.shape[1], SOMConfig())
    sigmas = SigmaSchedule()(len(I))  # the same mix of phases as the compiled run
    return lambda: [area.update_step(i, sigma) for i, sigma in zip(I, sigmas, strict=True)]


def bench_minisom(I: np.ndarray) -> Callable[[], object]:
    """MiniSom training the same 24 x 24 map on ``I`` (float64, whole-map Gaussian)."""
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
    return lambda: som.train(data, len(data), random_order=False)


@dataclass
class Layer:
    """One benchmarked layer: its timings, bytes moved per sample and the copy it is held to."""

    name: str
    bytes_per_sample: float
    copy_nbytes: int
    numba: Timing = field(default_factory=Timing)
    numpy: Timing = field(default_factory=Timing)
    minisom: Timing | None = None
    copy: Timing = field(default_factory=Timing)

    def copy_gbps(self, us: float) -> float:
        """GB/s moved by a copy (read + written) that takes ``us`` microseconds."""
        return 2 * self.copy_nbytes / us / 1e3

    def bound_us(self, copy_us: float) -> float:
        """Microseconds to move ``bytes_per_sample`` at the copy's rate."""
        return self.bytes_per_sample / self.copy_gbps(copy_us) / 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=40_000)
    parser.add_argument("--reference-samples", type=int, default=400)
    parser.add_argument("--repeats", type=int, default=3, help="interleaved rounds")
    parser.add_argument("--full", action="store_true", help="also train at paper scale")
    args = parser.parse_args()
    n, n_ref = args.samples, args.reference_samples
    rng = np.random.default_rng(0)
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"numba {numba.__version__} ({numba.get_num_threads()} threads), numpy {np.__version__}"
    )
    hm_inputs = {
        100: hierarchy_hm_inputs(max(n, n_ref), rng),
        180: onestep_hm_inputs(max(n, n_ref), rng),
    }
    I = rng.uniform(0, 1, (max(n, n_ref), 1104)).astype(np.float32)
    som_cfg = SOMConfig()
    layers = {}
    for n_in, name in (
        (100, "HM 32x32 on 100 inputs, wake+sleep"),
        (180, "one-step HM 32x32 on 180 inputs"),
    ):
        hm_training(*(a[:64] for a in hm_inputs[n_in]), "numba")()  # compile
        area = HMArea(n_in, HMConfig())
        nbytes = area.W_bu.nbytes + area.W_td.nbytes
        layers[n_in] = Layer(name, 2.0 * nbytes, nbytes)
    # the paper's schedule compressed to n samples mixes the wide (sigma 12 -> 1) and narrow
    # phases as a full run does; its winners give the units updated per sample
    som = SOMArea(1104, som_cfg).fit(I[:n], SigmaSchedule(), progress=False)  # compiles too
    updated = som_units_updated(som.winners_, SigmaSchedule()(n), som_cfg)
    layers["som"] = Layer(
        "SOM 24x24 on 1104 inputs, paper schedule",
        som.W.nbytes + updated * som.W.itemsize * som.n_inputs,
        som.W.nbytes,
        minisom=Timing(),
    )
    untruncated = Timing()
    exact = SOMConfig(neighbourhood_cutoff=0.0)
    for _ in range(args.repeats):
        for n_in, (Z, scale) in hm_inputs.items():
            layer = layers[n_in]
            layer.numba.add(hm_training(Z[:n], scale[:n], "numba"), n)
            layer.numpy.add(hm_training(Z[:n_ref], scale[:n_ref], "numpy"), n_ref)
            layer.copy.add(array_copies(layer.copy_nbytes, 50), 50)
        layer = layers["som"]
        layer.numba.add(som_training(I[:n], som_cfg), n)
        layer.numpy.add(som_reference(I[:n_ref]), n_ref)
        layer.minisom.add(bench_minisom(I[:n_ref]), n_ref)
        layer.copy.add(array_copies(layer.copy_nbytes, 20), 20)
        untruncated.add(som_training(I[: n // 4], exact), n // 4)

    print(f"\nmedians of {args.repeats} interleaved rounds; us per sample, wall (process CPU)")
    print(
        f"{'layer':<42}{'numba us':>16}{'numpy us':>10}{'ratio':>7}{'MiniSom us':>12}{'ratio':>7}"
    )
    for layer in layers.values():
        fast, slow, mini = layer.numba, layer.numpy, layer.minisom
        mini_txt = (
            f"{mini.wall_us:>12.1f}{mini.wall_us / fast.wall_us:>6.1f}x"
            if mini
            else f"{'-':>12}{'-':>7}"
        )
        print(
            f"{layer.name:<42}{fast.wall_us:>9.1f} ({fast.cpu_us:>5.1f}){slow.wall_us:>10.1f}"
            f"{slow.wall_us / fast.wall_us:>6.1f}x{mini_txt}"
        )
    print(
        f"SOM without neighbourhood truncation (cutoff 0, {n // 4} samples): "
        f"{untruncated.wall_us:.1f} us/sample ({untruncated.cpu_us:.1f} CPU)"
    )
    print(
        "\nmemory traffic: every weight read once and every updated weight written once per "
        "sample,\nagainst a numpy copy of an array the size of the weights (same rounds);\n"
        "bound = the bytes at the copy's rate; wall (process CPU)"
    )
    print(f"{'layer':<42}{'bytes/sample':>13}{'GB/s':>14}{'copy GB/s':>14}{'x bound':>14}")
    for layer in layers.values():
        fast, copy = layer.numba, layer.copy
        rates = [layer.bytes_per_sample / us / 1e3 for us in (fast.wall_us, fast.cpu_us)]
        copies = [layer.copy_gbps(us) for us in (copy.wall_us, copy.cpu_us)]
        ratios = [
            us / layer.bound_us(c)
            for us, c in ((fast.wall_us, copy.wall_us), (fast.cpu_us, copy.cpu_us))
        ]
        print(
            f"{layer.name:<42}{layer.bytes_per_sample:>13,.0f}"
            + "".join(f"{a:>7.1f} ({b:>4.1f})" for a, b in (rates, copies))
            + f"{ratios[0]:>7.2f} ({ratios[1]:.2f})"
        )
    print(f"(SOM: {updated:.1f} of 576 units updated per sample on average)")
    total = 500_000 * (layers[100].numba.wall_us + layers["som"].numba.wall_us) / 1e6
    print(f"\nprojected paper scale (500,000 samples per layer): {total:.0f} s")
    if args.full:
        net = MirrorNetwork(preset("paper"))
        data = toy_demonstrations(100_000, rng)
        wall, _ = timed(lambda: net.fit(data, progress=False))
        print(
            f"measured paper scale, both layers (MirrorNetwork.fit, preset 'paper'): {wall:.0f} s"
        )


if __name__ == "__main__":
    main()
