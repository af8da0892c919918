"""The SOM area: a Kohonen self-organising map (paper section 2.3).

The public one-step methods (:meth:`SOMArea.winner`, :meth:`SOMArea.neighbourhood`,
:meth:`SOMArea.update_step`) define the algorithm; :meth:`SOMArea.fit` runs them sample by
sample (``engine='numpy'``) or runs the compiled loop of the same equations
(``engine='numba'``). Unit ``k`` sits at grid position ``(k // n_cols, k % n_cols)``; grid
distances are Euclidean, without wrap-around.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from mirror_analysis._validation import as_float_array, check_choice, check_int, check_positive
from mirror_analysis.model.config import ENGINES, SOMConfig, validate_knots
from mirror_analysis.model.hm import _seed_sequence
from mirror_analysis.model.kernels import som_train_chunk
from mirror_analysis.progress import run_chunks


def flush_subnormals(W: np.ndarray) -> None:
    """Set weights smaller in magnitude than the dtype's smallest normal number to zero.

    Weights onto inputs that are always zero (most language features) decay geometrically
    toward 0 and would otherwise become subnormal floats, which x86 processors handle tens
    of times slower. Flushing them (what a CPU's flush-to-zero mode does) changes no weight
    by more than 1.2e-38 (float32) and keeps training at full speed.
    """
    W[np.abs(W) < np.finfo(W.dtype).tiny] = 0


class SigmaSchedule:
    """A piecewise-linear neighbourhood-width schedule over the course of training.

    ``knots`` are ``(fraction, sigma)`` pairs with fractions rising from 0 to 1. The
    default (docs/paper_to_code.md, item 9) reads the paper's sentence as 12 -> 1 over the first
    10 % of the steps, then 1 -> 0.01.
    """

    def __init__(self, knots: tuple[tuple[float, float], ...] = SOMConfig().sigma_knots) -> None:
        self.knots = validate_knots(knots)

    def __call__(self, n_samples: int) -> np.ndarray:
        """Sigma for each of ``n_samples`` steps (step t at fraction t / (n_samples - 1))."""
        if n_samples < 1:
            raise ValueError(f"n_samples must be >= 1, got {n_samples!r}")
        frac = np.linspace(0.0, 1.0, n_samples) if n_samples > 1 else np.zeros(1)
        xs, ys = zip(*self.knots, strict=True)
        return np.interp(frac, xs, ys)

    def __repr__(self) -> str:
        return f"SigmaSchedule({self.knots!r})"


class SOMArea:
    """The SOM area ("F6"): ``n_rows x n_cols`` units over ``n_inputs`` inputs.

    Parameters
    ----------
    n_inputs
        Size of the input ``i`` (language + HM activation: 80 + 1024 in the paper).
    config
        Grid, rate, schedule and neighbourhood truncation (paper defaults).
    seed
        Seed of the initial weights (uniform in ``[0, init_scale)``).
    dtype
        Precision of the weights and of the updates.

    Attributes
    ----------
    W : numpy.ndarray
        Weights ``(n_units, n_inputs)``; row ``k`` is unit ``k``'s prototype (and, read
        top-down, its reconstruction of the input).
    grid_ : numpy.ndarray
        ``(n_units, 2)`` grid position (row, col) of each unit.
    winners_ : numpy.ndarray
        Winner of every training step of the last fit.
    """

    def __init__(
        self,
        n_inputs: int,
        config: SOMConfig | None = None,
        *,
        seed: int | np.random.SeedSequence = 0,
        dtype: str = "float32",
    ) -> None:
        self.n_inputs = check_int(n_inputs, "n_inputs")
        self.config = config if config is not None else SOMConfig()
        self.dtype = np.dtype(check_choice(dtype, "dtype", ("float32", "float64")))
        rng = np.random.default_rng(_seed_sequence(seed))
        c = self.config
        self.W = rng.uniform(0.0, c.init_scale, (c.n_units, self.n_inputs)).astype(self.dtype)
        k = np.arange(c.n_units)
        self.grid_ = np.stack([k // c.n_cols, k % c.n_cols], axis=1)
        self.grid_.setflags(write=False)
        self.winners_ = np.zeros(0, dtype=np.int64)
        self.n_samples_seen_ = 0

    @property
    def n_units(self) -> int:
        return self.config.n_units

    @property
    def grid_shape(self) -> tuple[int, int]:
        return (self.config.n_rows, self.config.n_cols)

    def check_weights(self) -> None:
        """Refuse weights whose shape does not match the grid and input size."""
        want = (self.n_units, self.n_inputs)
        if self.W.shape != want:
            raise ValueError(
                f"SOM weights have shape {self.W.shape}, but a {self.config.n_rows} x "
                f"{self.config.n_cols} grid over {self.n_inputs} inputs needs {want}"
            )

    # -- the equations, one sample at a time ---------------------------------------------
    def _i(self, i: object) -> np.ndarray:
        return as_float_array(i, "i", shape=(self.n_inputs,)).astype(self.dtype)

    def distances(self, i: np.ndarray) -> np.ndarray:
        """Net input o_k = |w_k - i| of every unit, for ``(n_inputs,)`` or ``(n, n_inputs)``."""
        self.check_weights()
        x = as_float_array(i, "i").astype(self.dtype)
        if x.shape[-1] != self.n_inputs or x.ndim > 2:
            raise ValueError(
                f"i must have shape ({self.n_inputs},) or (n, {self.n_inputs}), got {x.shape}"
            )
        if x.ndim == 1:
            diff = self.W - x
            return np.sqrt((diff * diff).sum(axis=1))
        sq = (
            (self.W * self.W).sum(axis=1)[None, :]
            - 2.0 * (x @ self.W.T)
            + (x * x).sum(axis=1)[:, None]
        )
        return np.sqrt(np.maximum(sq, 0.0))

    def winner(self, i: np.ndarray) -> int | np.ndarray:
        """The unit k' with the smallest distance to ``i`` (first one on ties)."""
        return np.argmin(self.distances(i), axis=-1)[()]

    def neighbourhood(self, k: int, sigma: float) -> np.ndarray:
        """T_{k,k'} = exp(-d^2 / 2 sigma^2) over grid distance d to unit ``k``, ``(n_units,)``."""
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 0 <= k < self.n_units:
            raise ValueError(f"unit {k!r} is not on the {self.n_units}-unit grid")
        sigma = check_positive(sigma, "sigma")
        d2 = ((self.grid_ - self.grid_[k]) ** 2).sum(axis=1).astype(np.float64)
        return np.exp(-d2 / (2.0 * sigma * sigma))

    def update_step(self, i: np.ndarray, sigma: float, alpha: float | None = None) -> int:
        """One Kohonen step: find the winner, then dw_k = alpha T_{k,k'} (i - w_k).

        Units whose T is below ``config.neighbourhood_cutoff`` are left unchanged, and
        subnormal results are flushed to zero (:func:`flush_subnormals`). Returns the winner.
        """
        x = self._i(i)
        alpha = self.config.alpha if alpha is None else check_positive(alpha, "alpha")
        k = int(self.winner(x))
        T = self.neighbourhood(k, sigma)
        T[T < self.config.neighbourhood_cutoff] = 0.0
        h = (alpha * T).astype(self.dtype)
        self.W += h[:, None] * (x - self.W)
        flush_subnormals(self.W)
        return k

    def activation(self, i: np.ndarray, sigma: float | None = None) -> np.ndarray:
        """SOM activation: the Gaussian T around the winner (final training sigma by default)."""
        sigma = self.config.sigma_knots[-1][1] if sigma is None else sigma
        winners = np.atleast_1d(self.winner(i))
        out = np.stack([self.neighbourhood(int(k), sigma) for k in winners])
        return out[0] if np.ndim(i) == 1 else out

    # -- training ------------------------------------------------------------------------
    def fit(
        self,
        I: np.ndarray,
        schedule: SigmaSchedule | None = None,
        *,
        n_samples: int | None = None,
        engine: str = "numba",
        chunk_size: int = 4096,
        progress: bool = True,
    ) -> SOMArea:
        """Train on ``I`` ``(n, n_inputs)`` in order (cycling if ``n_samples > n``).

        ``schedule`` defaults to the configured ``sigma_knots``.
        """
        I = as_float_array(I, "I", shape=(None, self.n_inputs)).astype(self.dtype)
        if len(I) == 0:
            raise ValueError("I has no samples")
        return self.fit_stream(
            lambda idx: I[idx % len(I)],
            n_samples=len(I) if n_samples is None else n_samples,
            schedule=schedule,
            engine=engine,
            chunk_size=chunk_size,
            progress=progress,
        )

    def fit_stream(
        self,
        get_inputs: Callable[[np.ndarray], np.ndarray],
        *,
        n_samples: int,
        schedule: SigmaSchedule | None = None,
        engine: str = "numba",
        chunk_size: int = 4096,
        progress: bool = True,
    ) -> SOMArea:
        """Train on inputs produced chunk by chunk: ``get_inputs(steps) -> (len(steps), n_inputs)``.

        This is how the hierarchy trains the SOM on HM activations without holding all
        of them in memory.
        """
        check_choice(engine, "engine", ENGINES)
        self.check_weights()
        if (
            isinstance(n_samples, bool)
            or not isinstance(n_samples, (int, np.integer))
            or n_samples < 1
        ):
            raise ValueError(f"n_samples must be a positive integer, got {n_samples!r}")
        schedule = schedule if schedule is not None else SigmaSchedule(self.config.sigma_knots)
        sigmas = schedule(int(n_samples))
        winners = np.empty(int(n_samples), dtype=np.int64)

        def train_chunk(start: int, stop: int) -> float:
            steps = np.arange(start, stop)
            x = np.ascontiguousarray(get_inputs(steps), dtype=self.dtype)
            if x.shape != (stop - start, self.n_inputs) or not np.all(np.isfinite(x)):
                raise ValueError(
                    f"SOM inputs for steps {start}..{stop} must be finite with shape "
                    f"({stop - start}, {self.n_inputs}), got {x.shape}"
                )
            if engine == "numba":
                som_train_chunk(
                    self.W,
                    x,
                    np.arange(len(x)),
                    sigmas[start:stop],
                    self.config.alpha,
                    self.config.n_cols,
                    self.config.neighbourhood_cutoff,
                    winners[start:stop],
                )
            else:
                for k in range(len(x)):
                    winners[start + k] = self.update_step(x[k], sigmas[start + k])
            return float(sigmas[stop - 1])

        run_chunks(int(n_samples), chunk_size, progress, "SOM area (Kohonen)", train_chunk)
        self.winners_ = winners
        self.n_samples_seen_ += int(n_samples)
        return self

    # -- map quality ---------------------------------------------------------------------
    def quantisation_error(self, I: np.ndarray) -> float:
        """Mean distance of each input to its winner's weights."""
        d = self.distances(as_float_array(I, "I", shape=(None, self.n_inputs)))
        return float(d.min(axis=1).mean())

    def topographic_error(self, I: np.ndarray) -> float:
        """Fraction of inputs whose best and second-best units are not grid neighbours.

        Neighbours are the 8 surrounding units (Chebyshev distance 1).
        """
        d = self.distances(as_float_array(I, "I", shape=(None, self.n_inputs)))
        if self.n_units < 2:
            raise ValueError("topographic error needs at least two units")
        best2 = np.argsort(d, axis=1)[:, :2]
        gap = np.abs(self.grid_[best2[:, 0]] - self.grid_[best2[:, 1]]).max(axis=1)
        return float(np.mean(gap > 1))
