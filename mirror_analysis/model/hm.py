"""The HM area: a Helmholtz machine trained by wake-sleep (paper section 2.2).

The public one-step methods (:meth:`HMArea.transfer`, :meth:`HMArea.infer`,
:meth:`HMArea.reconstruct`, :meth:`HMArea.wake_step`, :meth:`HMArea.sleep_code`,
:meth:`HMArea.sleep_step`) are the definition of the algorithm; :meth:`HMArea.fit` runs
them sample by sample (``engine='numpy'``) or runs a compiled loop of the same equations
(``engine='numba'``, :mod:`mirror_analysis.model.kernels`), tested equal to them.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from mirror_analysis._validation import as_float_array, check_choice, check_int, check_positive
from mirror_analysis.model.config import ENGINES, HMConfig
from mirror_analysis.model.kernels import hm_train_chunk
from mirror_analysis.progress import run_chunks


def _seed_sequence(seed: int | np.random.SeedSequence) -> np.random.SeedSequence:
    if isinstance(seed, np.random.SeedSequence):
        return seed
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer or SeedSequence, got {seed!r}")
    return np.random.SeedSequence(int(seed))


#: The chance that each of the N units of the sheet draws a point of the sleep code's blob:
#: the number of draws is Binomial(N, 1/11) per code (docs/authors_simulator.md).
SLEEP_DRAW_P = 1.0 / 11.0


def sleep_draw_counts(
    rng: np.random.Generator, n: int, n_units: int, n_draws: int | None = None
) -> np.ndarray:
    """The number of draws of each of ``n`` sleep codes: ``n_draws`` each, or (None, the
    authors') Binomial(``n_units``, :data:`SLEEP_DRAW_P`) each, drawn from ``rng``."""
    if n_draws is not None:
        return np.full(n, int(n_draws), dtype=np.int64)
    return rng.binomial(int(n_units), SLEEP_DRAW_P, size=n).astype(np.int64)


def sleep_blob_points(
    rng: np.random.Generator,
    n: int,
    n_rows: int,
    n_cols: int,
    n_draws: int | None,
    sigma: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Draw the points of ``n`` sleep-code blobs, before truncation (docs/authors_simulator.md).

    Each blob, as in the authors' simulator: a number of draws (:func:`sleep_draw_counts`:
    ``n_draws``, or Binomial(N, 1/11) when None), a centre ``c`` uniform on the sheet
    ``[0, n_rows) x [0, n_cols)``, an angle ``a`` uniform in ``[0, 2 pi)``, then its points
    ``c + sigma * M g`` with ``g ~ N(0, I)`` and ``M = [[cos a, sin a], [sin a, cos a]]``.
    ``M`` is not a rotation (``det M = cos 2a``): the offsets have covariance
    ``sigma^2 [[1, sin 2a], [sin 2a, 1]]``, eigenvectors along the two diagonals, eigenvalues
    ``sigma^2 (1 +- sin 2a)``, so every blob is stretched along a diagonal. A point off the
    sheet (``p < 0`` or ``p >= n`` in either coordinate) is redrawn for the same blob until
    it lands on the sheet.

    Draw order (fixed, so the codes are a deterministic function of ``rng``): the counts (when
    drawn), all centres, all angles, all ``g`` (as many per blob as the largest count; a
    blob's points beyond its count are not used), then the redraws, round by round, in point
    order.

    Returns
    -------
    (centres, angles, points)
        ``(n, 2)`` (row, column), ``(n,)`` and ``(n, k, 2)`` float64 positions, all on the
        sheet, ``k`` the largest count; a blob's points beyond its count are NaN.
    """
    counts = sleep_draw_counts(rng, n, n_rows * n_cols, n_draws)
    centres, angles, rows, cols = _blob_points(rng, n, n_rows, n_cols, counts, sigma)
    unused = np.arange(rows.shape[1]) >= counts[:, None]
    rows[unused] = cols[unused] = np.nan
    return centres, angles, np.stack([rows, cols], axis=-1)


def _blob_points(
    rng: np.random.Generator,
    n: int,
    n_rows: int,
    n_cols: int,
    counts: np.ndarray,
    sigma: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    centres = rng.uniform(0.0, np.array([n_rows, n_cols], dtype=np.float64), size=(n, 2))
    angles = rng.uniform(0.0, 2.0 * np.pi, size=n)
    cos, sin = np.cos(angles), np.sin(angles)
    width = int(counts.max(initial=0))

    def draw(blob: np.ndarray, shape: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
        g = sigma * rng.standard_normal((*shape, 2))
        c, s = cos[blob], sin[blob]
        rows = centres[blob, 0] + c * g[..., 0] + s * g[..., 1]
        cols = centres[blob, 1] + s * g[..., 0] + c * g[..., 1]
        return rows, cols

    def off_sheet(rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        return (rows < 0.0) | (rows >= n_rows) | (cols < 0.0) | (cols >= n_cols)

    rows, cols = draw(np.arange(n)[:, None], (n, width))
    flat_rows, flat_cols = rows.reshape(-1), cols.reshape(-1)  # views: C-contiguous
    used = (np.arange(width) < counts[:, None]).reshape(-1)
    todo = np.flatnonzero(off_sheet(rows, cols).reshape(-1) & used)
    while todo.size:  # redraw off-sheet points, in point order, until all are on the sheet
        r, c = draw(todo // width, (todo.size,))
        flat_rows[todo], flat_cols[todo] = r, c
        todo = todo[off_sheet(r, c)]
    return centres, angles, rows, cols


def sleep_code_indices(
    rng: np.random.Generator,
    n: int,
    n_rows: int,
    n_cols: int,
    n_draws: int | None,
    sigma: float,
) -> np.ndarray:
    """Draw ``n`` binary topographic random codes as padded unit-index arrays.

    Each code: the points of one elongated blob (:func:`sleep_blob_points`; ``n_draws`` of
    them, or Binomial(N, 1/11) when None), each truncated to the unit it lies in, as the
    authors' C code casts the absolute position ``centre + offset`` to int. Positions are on
    the sheet (``>= 0``), so the cast (toward zero) is the floor. Repeated units count once.

    Returns
    -------
    numpy.ndarray
        ``int32`` array of shape ``(n, k)``, ``k`` the largest number of draws: the distinct
        ON units of each code in ascending order, padded with -1.
    """
    counts = sleep_draw_counts(rng, n, n_rows * n_cols, n_draws)
    _, _, rows, cols = _blob_points(rng, n, n_rows, n_cols, counts, sigma)
    # the authors' cast to int: toward zero, i.e. the floor, of non-negative positions
    none = n_rows * n_cols  # sorts after every unit
    units = np.where(
        np.arange(rows.shape[1]) < counts[:, None],
        rows.astype(np.int64) * n_cols + cols.astype(np.int64),
        none,
    )
    units.sort(axis=1)
    repeated = np.zeros(units.shape, dtype=bool)
    repeated[:, 1:] = units[:, 1:] == units[:, :-1]
    units[repeated] = none
    units.sort(axis=1)
    return np.where(units == none, -1, units).astype(np.int32)


def _check_scale(scale: np.ndarray) -> np.ndarray:
    """Refuse negative wake-rate multipliers."""
    if np.any(scale < 0):
        raise ValueError(f"lr_scale must be >= 0, got minimum {scale.min()!r}")
    return scale


class HMArea:
    """The HM area ("F5"): ``n_rows x n_cols`` hidden units over ``n_inputs`` inputs.

    Parameters
    ----------
    n_inputs
        Size of the input ``z`` (vision + motor: 100 in the paper).
    config
        Sizes and rates (paper defaults).
    seed
        Seed of the area's random generators: the initial weights and, separately, the
        sleep codes of :meth:`fit`.
    dtype
        Precision of the weights and of every computation on them.

    Attributes
    ----------
    W_bu : numpy.ndarray
        Bottom-up (recognition) weights, ``(n_hidden, n_inputs)``.
    W_td : numpy.ndarray
        Top-down (generative) weights, ``(n_inputs, n_hidden)``.
    n_samples_seen_ : int
        Wake-sleep steps done by :meth:`fit` so far.
    reconstruction_error_ : numpy.ndarray
        Mean squared reconstruction error ``|z - W_td r|^2`` per chunk of the last fit.
    """

    def __init__(
        self,
        n_inputs: int = 100,
        config: HMConfig | None = None,
        *,
        seed: int | np.random.SeedSequence = 0,
        dtype: str = "float32",
    ) -> None:
        self.n_inputs = check_int(n_inputs, "n_inputs")
        self.config = config if config is not None else HMConfig()
        self.dtype = np.dtype(check_choice(dtype, "dtype", ("float32", "float64")))
        init_seq, sleep_seq = _seed_sequence(seed).spawn(2)
        self._sleep_seed = sleep_seq
        init = np.random.default_rng(init_seq)
        c = self.config
        shape_bu = (c.n_units, self.n_inputs)
        self.W_bu = np.maximum(init.uniform(-c.init_scale, c.init_scale, shape_bu), 0.0).astype(
            self.dtype
        )
        self.W_td = np.maximum(
            init.uniform(-c.init_scale, c.init_scale, shape_bu[::-1]), 0.0
        ).astype(self.dtype)
        self.n_samples_seen_ = 0
        self.reconstruction_error_ = np.zeros(0)

    # -- sizes ---------------------------------------------------------------------------
    @property
    def n_hidden(self) -> int:
        return self.config.n_units

    @property
    def grid_shape(self) -> tuple[int, int]:
        return (self.config.n_rows, self.config.n_cols)

    def check_weights(self) -> None:
        """Refuse weights whose shapes do not match the sheet and the input size."""
        want = {"W_bu": (self.n_hidden, self.n_inputs), "W_td": (self.n_inputs, self.n_hidden)}
        for name, shape in want.items():
            got = getattr(self, name).shape
            if got != shape:
                raise ValueError(
                    f"HM weights {name} have shape {got}, but a {self.config.n_rows} x "
                    f"{self.config.n_cols} sheet over {self.n_inputs} inputs needs {shape}"
                )

    # -- the equations, one sample at a time ---------------------------------------------
    def transfer(self, x: np.ndarray) -> np.ndarray:
        """f(x) = exp(beta x) / (exp(beta x) + n), computed as 1 / (1 + n exp(-beta x))."""
        x = np.asarray(x, dtype=self.dtype)
        c = self.config
        with np.errstate(over="ignore"):
            return (1.0 / (1.0 + self.dtype.type(c.n_sparse) * np.exp(-c.beta * x))).astype(
                self.dtype
            )

    def _z(self, z: object, name: str = "z") -> np.ndarray:
        return as_float_array(z, name, shape=(self.n_inputs,)).astype(self.dtype)

    def inverse_transfer(self, r: np.ndarray) -> np.ndarray:
        """The net input that ``f`` maps to ``r``: ``f^-1(r) = log(n r / (1 - r)) / beta``.

        ``r`` outside ``f``'s open range ``(0, 1)`` is first clipped to ``[1e-6, 1 - 1e-6]``
        (``f`` reaches neither 0 nor 1 at a finite net input). Used to inject current into
        the step-2 activation, which the paper sets to the SOM winner's HM weights rather
        than computing it from a net input (:mod:`mirror_analysis.model.perturb`).
        """
        c = self.config
        r = np.clip(np.asarray(r, dtype=np.float64), 1e-6, 1.0 - 1e-6)
        return (np.log(c.n_sparse * r / (1.0 - r)) / c.beta).astype(self.dtype)

    def net_input(self, z: np.ndarray) -> np.ndarray:
        """The bottom-up net input ``W_bu z`` for ``(n_inputs,)`` or ``(n, n_inputs)``."""
        self.check_weights()
        z = as_float_array(z, "z")
        if z.shape[-1] != self.n_inputs or z.ndim > 2:
            raise ValueError(
                f"z must have shape ({self.n_inputs},) or (n, {self.n_inputs}), got {z.shape}"
            )
        return z.astype(self.dtype) @ self.W_bu.T

    def infer(self, z: np.ndarray) -> np.ndarray:
        """Recognition: r = f(W_bu z) for one input ``(n_inputs,)`` or a batch ``(n, n_inputs)``."""
        return self.transfer(self.net_input(z))

    def reconstruct(self, r: np.ndarray) -> np.ndarray:
        """Generation: z~ = W_td r (linear), for ``(n_hidden,)`` or ``(n, n_hidden)``."""
        r = as_float_array(r, "r")
        if r.shape[-1] != self.n_hidden or r.ndim > 2:
            raise ValueError(
                f"r must have shape ({self.n_hidden},) or (n, {self.n_hidden}), got {r.shape}"
            )
        return r.astype(self.dtype) @ self.W_td.T

    def wake_step(self, z: np.ndarray, eta: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """One wake phase (Eq. 1): train ``W_td`` to reconstruct ``z`` from r = f(W_bu z).

        ``dW_td[i, j] = eta * (r_j (z_i - z~_i) - decay * W_td[i, j])``, then rectification
        to non-negative weights. ``eta`` defaults to the configured rate (5x that on a
        direction change is the caller's choice: see :meth:`fit`).

        Returns
        -------
        (r, z_tilde)
            The hidden code and the reconstruction before the update.
        """
        z = self._z(z)
        eta = self.config.eta if eta is None else check_positive(eta, "eta", allow_zero=True)
        r = self.transfer(self.W_bu @ z)
        z_tilde = self.W_td @ r
        t = self.dtype.type
        delta = t(eta) * (np.outer(z - z_tilde, r) - t(self.config.decay) * self.W_td)
        np.maximum(self.W_td + delta, 0, out=self.W_td)
        return r, z_tilde

    def sleep_code(self, rng: np.random.Generator) -> np.ndarray:
        """A binary topographic random code r^s (docs/paper_to_code.md, item 3), ``(n_hidden,)``."""
        c = self.config
        idx = sleep_code_indices(rng, 1, c.n_rows, c.n_cols, c.sleep_draws, c.sleep_sigma)[0]
        return self._dense_sleep_code(idx)

    def _dense_sleep_code(self, idx: np.ndarray) -> np.ndarray:
        r_s = np.zeros(self.n_hidden, dtype=self.dtype)
        r_s[idx[idx >= 0]] = self.config.sleep_value
        return r_s

    def sleep_step(self, r_s: np.ndarray, epsilon: float | None = None) -> np.ndarray:
        """One sleep phase (Eq. 2): train ``W_bu`` to recognise the dream ``z^s = W_td r^s``.

        ``dW_bu[j, i] = eps * ((r^s_j - r~^s_j) z^s_i - decay * W_bu[j, i])`` with
        r~^s = f(W_bu z^s), then rectification. Returns r~^s (before the update).
        """
        r_s = as_float_array(r_s, "r_s", shape=(self.n_hidden,)).astype(self.dtype)
        eps = (
            self.config.epsilon
            if epsilon is None
            else check_positive(epsilon, "epsilon", allow_zero=True)
        )
        z_s = self.W_td @ r_s
        r_tilde = self.transfer(self.W_bu @ z_s)
        t = self.dtype.type
        delta = t(eps) * (np.outer(r_s - r_tilde, z_s) - t(self.config.decay) * self.W_bu)
        np.maximum(self.W_bu + delta, 0, out=self.W_bu)
        return r_tilde

    # -- training ------------------------------------------------------------------------
    def fit(
        self,
        Z: np.ndarray,
        lr_scale: np.ndarray | None = None,
        *,
        n_samples: int | None = None,
        engine: str = "numba",
        chunk_size: int = 4096,
        progress: bool = True,
    ) -> HMArea:
        """Train by wake-sleep: per sample a wake phase on ``z`` then a sleep phase.

        Parameters
        ----------
        Z
            Training inputs ``(n, n_inputs)``, taken in order (cycling if ``n_samples > n``).
        lr_scale
            Per-sample multiplier of the wake rate eta, ``(n,)``, e.g. 5 where the teacher
            changes its motor command (``HMConfig.direction_change_boost``). Default 1.
        n_samples
            Number of wake-sleep steps; default ``len(Z)``.
        engine
            ``'numba'`` (compiled loop) or ``'numpy'`` (the one-step methods).
        chunk_size
            Samples per chunk: sleep codes are drawn per chunk, so both engines consume
            the generator identically.
        progress
            Show a progress bar.
        """
        Z = as_float_array(Z, "Z", shape=(None, self.n_inputs)).astype(self.dtype)
        n = len(Z)
        if n == 0:
            raise ValueError("Z has no samples")
        if lr_scale is None:
            scale = np.ones(n, dtype=self.dtype)
        else:
            scale = _check_scale(as_float_array(lr_scale, "lr_scale", shape=(n,)))
            scale = scale.astype(self.dtype)
        return self.fit_stream(
            lambda steps: (Z[steps % n], scale[steps % n]),
            n_samples=n if n_samples is None else n_samples,
            engine=engine,
            chunk_size=chunk_size,
            progress=progress,
        )

    def fit_stream(
        self,
        get_inputs: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
        *,
        n_samples: int,
        engine: str = "numba",
        chunk_size: int = 4096,
        progress: bool = True,
    ) -> HMArea:
        """Wake-sleep on inputs produced chunk by chunk: ``get_inputs(steps) -> (z, lr_scale)``.

        ``z`` is ``(len(steps), n_inputs)`` and ``lr_scale`` ``(len(steps),)`` (see
        :meth:`fit`). This is how the hierarchy trains on a long demonstration stream
        without holding all of its codes in memory; the arithmetic is that of :meth:`fit`.
        """
        if isinstance(n_samples, bool) or not isinstance(n_samples, (int, np.integer)):
            raise ValueError(f"n_samples must be a positive integer, got {n_samples!r}")
        total = int(n_samples)
        if total < 1:
            raise ValueError(f"n_samples must be >= 1, got {n_samples!r}")
        check_choice(engine, "engine", ENGINES)
        self.check_weights()
        # sleep codes of this fit: keyed by the samples already seen, so a saved and
        # reloaded area continues exactly as the original would have
        seq = self._sleep_seed
        rng = np.random.default_rng(
            np.random.SeedSequence(seq.entropy, spawn_key=(*seq.spawn_key, self.n_samples_seen_))
        )

        def train_chunk(start: int, stop: int) -> float:
            z, scale = get_inputs(np.arange(start, stop))
            what = f"HM inputs for steps {start}..{stop}"
            z = as_float_array(z, what, shape=(stop - start, self.n_inputs)).astype(self.dtype)
            scale = _check_scale(
                as_float_array(scale, f"lr_scale of the {what}", shape=(stop - start,))
            )
            return self._train_chunk(z, scale.astype(self.dtype), rng, engine)

        errors = run_chunks(total, chunk_size, progress, "HM area (wake-sleep)", train_chunk)
        self.n_samples_seen_ += total
        self.reconstruction_error_ = errors
        return self

    def _train_chunk(
        self, Z: np.ndarray, scale: np.ndarray, rng: np.random.Generator, engine: str
    ) -> float:
        """Wake-sleep over the rows of ``Z`` (one chunk) in order; their mean error."""
        c = self.config
        idx = np.arange(len(Z))
        codes = sleep_code_indices(rng, len(Z), c.n_rows, c.n_cols, c.sleep_draws, c.sleep_sigma)
        if engine == "numba":
            err = np.empty(len(Z), dtype=np.float64)
            hm_train_chunk(
                self.W_bu,
                self.W_td,
                Z,
                idx,
                scale,
                codes,
                c.sleep_value,
                c.beta,
                c.n_sparse,
                c.eta,
                c.epsilon,
                c.decay,
                err,
            )
            return float(err.mean())
        total = 0.0
        for k, t in enumerate(idx):
            z = Z[t]
            _, z_tilde = self.wake_step(z, eta=c.eta * float(scale[t]))
            total += float(np.sum((z - z_tilde).astype(np.float64) ** 2))
            self.sleep_step(self._dense_sleep_code(codes[k]))
        return total / len(idx)
