"""Compiled (numba) training loops: the same equations as the public one-step methods.

:class:`~mirror_analysis.hm.HMArea` and :class:`~mirror_analysis.som.SOMArea` define the
algorithm one sample at a time in numpy; the loops here run exactly those equations, in the
weights' precision, over a chunk of samples without returning to Python. They are tested
equal to the one-step methods (``tests/test_kernels.py``). The loops are single-threaded on
purpose: one update per sample leaves too little work per parallel region (numba's thread
launch per sample cost up to 50x the update itself on a busy 2-core machine), and parallel
seeds run as separate processes instead. Results therefore never depend on a thread count.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(fastmath=True, boundscheck=False, nogil=True, cache=True)
def _hm_kernel(W_bu, W_td, Z, idx, scale, codes, sv, beta, n_sparse, eta, eps, decay, err):
    # Two passes over the weights per sample instead of five: a row of W_td is updated
    # as soon as its reconstruction error is known, and a row of W_bu, once its sleep
    # update is done, already gives the next sample's wake input. Each row's arithmetic
    # is exactly that of HMArea.wake_step / sleep_step.
    ZERO = W_bu.dtype.type(0.0)
    ONE = W_bu.dtype.type(1.0)
    n_h, n_in = W_bu.shape
    n_t = idx.shape[0]
    a = np.empty(n_h, W_bu.dtype)
    r = np.empty(n_h, W_bu.dtype)
    r_s = np.zeros(n_h, W_bu.dtype)
    z_s = np.empty(n_in, W_bu.dtype)
    if n_t > 0:
        z0 = Z[idx[0]]
        for j in range(n_h):
            s = ZERO
            for i in range(n_in):
                s += W_bu[j, i] * z0[i]
            a[j] = s
    for t in range(n_t):
        z = Z[idx[t]]
        # wake: r = f(W_bu z); z~ = W_td r; Eq. 1 with decay, then rectification
        for j in range(n_h):
            r[j] = ONE / (ONE + n_sparse * np.exp(-beta * a[j]))
        rate = eta * scale[idx[t]]
        total = 0.0
        for i in range(n_in):
            s = ZERO
            for j in range(n_h):
                s += W_td[i, j] * r[j]
            ei = z[i] - s
            total += float(ei) * float(ei)
            for j in range(n_h):
                w = W_td[i, j]
                w = w + rate * (ei * r[j] - decay * w)
                W_td[i, j] = w if w > ZERO else ZERO
        err[t] = total
        # sleep: z^s = W_td r^s; r~^s = f(W_bu z^s); Eq. 2 with decay, then rectification
        for i in range(n_in):
            z_s[i] = ZERO
        for k in range(codes.shape[1]):
            u = codes[t, k]
            if u >= 0:
                r_s[u] = sv
                for i in range(n_in):
                    z_s[i] += W_td[i, u] * sv
        has_next = t + 1 < n_t
        z_next = Z[idx[t + 1]] if has_next else z
        for j in range(n_h):
            s = ZERO
            for i in range(n_in):
                s += W_bu[j, i] * z_s[i]
            d = r_s[j] - ONE / (ONE + n_sparse * np.exp(-beta * s))
            s_next = ZERO
            for i in range(n_in):
                w = W_bu[j, i]
                w = w + eps * (d * z_s[i] - decay * w)
                w = w if w > ZERO else ZERO
                W_bu[j, i] = w
                s_next += w * z_next[i]
            a[j] = s_next
        for k in range(codes.shape[1]):
            u = codes[t, k]
            if u >= 0:
                r_s[u] = ZERO


def hm_train_chunk(
    W_bu: np.ndarray,
    W_td: np.ndarray,
    Z: np.ndarray,
    idx: np.ndarray,
    scale: np.ndarray,
    codes: np.ndarray,
    sleep_value: float,
    beta: float,
    n_sparse: float,
    eta: float,
    epsilon: float,
    decay: float,
    err: np.ndarray,
) -> None:
    """Wake-sleep over ``Z[idx]`` in place on ``W_bu`` and ``W_td``; ``err[t] = |z - z~|^2``.

    ``scale`` is indexed like ``Z`` (per-sample wake-rate multiplier); ``codes`` holds the
    sleep codes as padded unit indices (:func:`mirror_analysis.hm.sleep_code_indices`).
    """
    t = W_bu.dtype.type
    _hm_kernel(
        W_bu,
        W_td,
        Z,
        idx.astype(np.int64),
        scale,
        codes,
        t(sleep_value),
        t(beta),
        t(n_sparse),
        t(eta),
        t(epsilon),
        t(decay),
        err,
    )


@numba.njit(fastmath=True, boundscheck=False, nogil=True, cache=True)
def _distances(W, x, out):
    n, m = W.shape
    for k in range(n):
        s = out[k] - out[k]
        for j in range(m):
            d = W[k, j] - x[j]
            s += d * d
        out[k] = s


@numba.njit(fastmath=True, boundscheck=False, nogil=True, cache=True)
def _som_kernel(W, I, idx, sigmas, alpha, n_cols, log_cutoff, winners):
    n, m = W.shape
    zero = W.dtype.type(0.0)
    tiny = W.dtype.type(np.finfo(W.dtype).tiny)
    n_rows = n // n_cols
    d = np.empty(n, W.dtype)
    for t in range(idx.shape[0]):
        x = I[idx[t]]
        _distances(W, x, d)
        best = 0
        for k in range(1, n):
            if d[k] < d[best]:
                best = k
        winners[t] = best
        br = best // n_cols
        bc = best % n_cols
        two_s2 = 2.0 * sigmas[t] * sigmas[t]
        # T >= cutoff  <=>  squared grid distance <= 2 sigma^2 ln(1 / cutoff)
        if log_cutoff > 0.0:
            reach = int(np.sqrt(two_s2 * log_cutoff))
        else:
            reach = n_rows + n_cols
        r0 = max(0, br - reach)
        r1 = min(n_rows - 1, br + reach)
        c0 = max(0, bc - reach)
        c1 = min(n_cols - 1, bc + reach)
        for row in range(r0, r1 + 1):
            for col in range(c0, c1 + 1):
                dist2 = (row - br) ** 2 + (col - bc) ** 2
                if log_cutoff > 0.0 and dist2 > two_s2 * log_cutoff:
                    continue
                k = row * n_cols + col
                h = W.dtype.type(alpha * np.exp(-dist2 / two_s2))
                for j in range(m):
                    v = W[k, j] + h * (x[j] - W[k, j])
                    W[k, j] = v if abs(v) >= tiny else zero


def som_train_chunk(
    W: np.ndarray,
    I: np.ndarray,
    idx: np.ndarray,
    sigmas: np.ndarray,
    alpha: float,
    n_cols: int,
    cutoff: float,
    winners: np.ndarray,
) -> None:
    """Kohonen updates over ``I[idx]`` in place on ``W``, one sigma per sample.

    Units whose neighbourhood value falls below ``cutoff`` are not updated (0: all units).
    ``winners[t]`` receives each sample's winning unit.
    """
    log_cutoff = float(-np.log(cutoff)) if cutoff > 0 else 0.0
    _som_kernel(
        W,
        I,
        idx.astype(np.int64),
        sigmas.astype(np.float64),
        float(alpha),
        int(n_cols),
        log_cutoff,
        winners,
    )
