"""Compiled (numba) training loops: the same equations as the public one-step methods.

:class:`~mirror_analysis.model.hm.HMArea` and :class:`~mirror_analysis.model.som.SOMArea` define the
algorithm one sample at a time in numpy; the loops here run exactly those equations, in the
weights' precision, over a chunk of samples without returning to Python. They are tested
equal to the one-step methods (``tests/test_kernels.py``). The loops are single-threaded on
purpose: one update per sample leaves too little work per parallel region (numba's thread
launch per sample cost up to 50x the update itself on a busy 2-core machine), and parallel
seeds run as separate processes instead. Results therefore never depend on a thread count.

The loops are ordered for speed but never reassociated: every weight, error and distance
comes from the same per-element expression, summed in the same order, as in the plain loop
over samples. Under ``fastmath`` the compiler vectorises a sum such as ``s += d * d`` into
partial sums whose number it picks from the code around the loop, and it fuses a product
into a following sum only where the two stay together. So the SOM's per-unit loops are
small functions compiled by themselves, the error sum of the HM is written out
(:func:`_add_square`), and the one sum gathered from scattered columns (the sleep input)
is compiled without reassociation, in the code's order. The results were checked bit for
bit against the plain loops on long streams; a change to these loops must be checked the
same way.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from mirror_analysis._cache_home import numba_cache

#: Rows of ``W_bu`` whose sleep-phase net inputs, transfers and updates go block by block:
#: the processor then works on the next row while one row's sum or ``exp`` finishes.
_HM_BLOCK = 16

#: ``fastmath`` without reassociation: floating-point sums keep their written order.
_IN_ORDER = {"nnan", "ninf", "nsz", "arcp", "contract", "afn"}


def _compiled(fastmath: bool | set[str]) -> Callable[[Callable[..., Any]], Any]:
    """``numba.njit`` of a loop, its machine code cached in the cache folder's ``numba/``
    (:func:`mirror_analysis._cache_home.numba_cache`), never inside the installed package."""

    def decorate(fn: Callable[..., Any]) -> Any:
        with numba_cache() as cache:
            return numba.njit(fastmath=fastmath, boundscheck=False, nogil=True, cache=cache)(fn)

    return decorate


@intrinsic
def _add_square(typingctx, total, e):
    """``total + e * e`` in float64, rounded the way the plain loop ``total += e * e`` is.

    Float32 ``e``: the square is rounded to float32, then added. Float64 ``e``: square and
    sum in one rounding where the processor has FMA (``llvm.fmuladd``). Written out, so
    that the code around the sum cannot change how it is compiled.
    """
    sig = types.float64(types.float64, e)

    def codegen(context, builder, signature, args):
        acc, x = args
        f64 = ir.DoubleType()
        if signature.args[1] == types.float32:
            return builder.fadd(acc, builder.fpext(builder.fmul(x, x), f64))
        fn = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(f64, [f64, f64, f64]), "llvm.fmuladd.f64"
        )
        return builder.call(fn, [x, x, acc])

    if e not in (types.float32, types.float64):
        return None
    return sig, codegen


@_compiled(fastmath=_IN_ORDER)
def _sleep_input(W_td, i, units, n_units, sv):
    # z^s_i = sum_k W_td[i, u_k] sv over the sleep code's units, in the code's order
    s = W_td.dtype.type(0.0)
    for k in range(n_units):
        s += W_td[i, units[k]] * sv
    return s


@_compiled(fastmath=True)
def _hm_kernel(W_bu, W_td, Z, idx, scale, codes, sv, beta, n_sparse, eta, eps, decay, err):
    # Two passes over the weights per sample instead of five. Wake: a row of W_td is
    # updated as soon as its reconstruction error is known, and, while it is in cache,
    # gives its element of the sleep input z^s (no strided column reads). Sleep: the rows of
    # W_bu go in blocks (net inputs, then transfers, then updates), and a row, once
    # updated, already gives the next sample's wake input. Each row's arithmetic is exactly
    # that of HMArea.wake_step / sleep_step.
    ZERO = W_bu.dtype.type(0.0)
    ONE = W_bu.dtype.type(1.0)
    n_h, n_in = W_bu.shape
    n_t = idx.shape[0]
    a = np.empty(n_h, W_bu.dtype)
    r = np.empty(n_h, W_bu.dtype)
    r_s = np.zeros(n_h, W_bu.dtype)
    z_s = np.empty(n_in, W_bu.dtype)
    block = np.empty(_HM_BLOCK, W_bu.dtype)
    units = np.empty(codes.shape[1], np.int64)
    if n_t > 0:
        z0 = Z[idx[0]]
        for j in range(n_h):
            s = ZERO
            for i in range(n_in):
                s += W_bu[j, i] * z0[i]
            a[j] = s
    for t in range(n_t):
        z = Z[idx[t]]
        n_units = 0
        for k in range(codes.shape[1]):
            if codes[t, k] >= 0:
                units[n_units] = codes[t, k]
                n_units += 1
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
            total = _add_square(total, ei)
            for j in range(n_h):
                w = W_td[i, j]
                w = w + rate * (ei * r[j] - decay * w)
                W_td[i, j] = w if w > ZERO else ZERO
            # sleep input z^s = W_td r^s, from the updated row
            z_s[i] = _sleep_input(W_td, i, units, n_units, sv)
        err[t] = total
        # sleep: r~^s = f(W_bu z^s); Eq. 2 with decay, then rectification
        for k in range(n_units):
            r_s[units[k]] = sv
        z_next = Z[idx[t + 1]] if t + 1 < n_t else z
        for j0 in range(0, n_h, _HM_BLOCK):
            j1 = min(j0 + _HM_BLOCK, n_h)
            for j in range(j0, j1):
                s = ZERO
                for i in range(n_in):
                    s += W_bu[j, i] * z_s[i]
                block[j - j0] = s
            for j in range(j0, j1):
                block[j - j0] = r_s[j] - ONE / (ONE + n_sparse * np.exp(-beta * block[j - j0]))
            for j in range(j0, j1):
                d = block[j - j0]
                s_next = ZERO
                for i in range(n_in):
                    w = W_bu[j, i]
                    w = w + eps * (d * z_s[i] - decay * w)
                    w = w if w > ZERO else ZERO
                    W_bu[j, i] = w
                    s_next += w * z_next[i]
                a[j] = s_next
        for k in range(n_units):
            r_s[units[k]] = ZERO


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
    sleep codes as padded unit indices (:func:`mirror_analysis.model.hm.sleep_code_indices`).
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


# The SOM's per-unit loops are functions of their own: the compiler vectorises each by
# itself, so each distance gets the same partial sums wherever it is computed.
@_compiled(fastmath=True)
def _distances(W, x, out, fresh, t):
    # out[k] = |w_k - x|^2 for the units whose distance to sample t is not known yet
    n, m = W.shape
    for k in range(n):
        if fresh[k] != t:
            s = W.dtype.type(0.0)
            for j in range(m):
                e = W[k, j] - x[j]
                s += e * e
            out[k] = s


@_compiled(fastmath=True)
def _update(W, k, x, h, tiny):
    # w_k += h (x - w_k), subnormal results flushed to zero
    zero = W.dtype.type(0.0)
    for j in range(W.shape[1]):
        v = W[k, j] + h * (x[j] - W[k, j])
        W[k, j] = v if abs(v) >= tiny else zero


@_compiled(fastmath=True)
def _update_distance(W, k, x, h, tiny, x_next):
    # _update, then the updated unit's squared distance to x_next, in one loop
    zero = W.dtype.type(0.0)
    s = zero
    for j in range(W.shape[1]):
        v = W[k, j] + h * (x[j] - W[k, j])
        v = v if abs(v) >= tiny else zero
        W[k, j] = v
        e = v - x_next[j]
        s += e * e
    return s


@_compiled(fastmath=True)
def _som_kernel(W, I, idx, sigmas, alpha, n_cols, log_cutoff, winners):
    # One pass over the weights per sample: a unit updated for sample t gives its distance
    # to sample t + 1 in the same loop (``fresh``), so the distance pass reads only the
    # other units. The neighbourhood value of each grid distance is computed once a sample.
    n = W.shape[0]
    tiny = W.dtype.type(np.finfo(W.dtype).tiny)
    n_rows = n // n_cols
    n_t = idx.shape[0]
    d = np.empty(n, W.dtype)
    fresh = np.full(n, -1, np.int64)  # fresh[k] == t: d[k] is unit k's distance to sample t
    max_dist2 = (n_rows - 1) ** 2 + (n_cols - 1) ** 2
    h_of = np.empty(max_dist2 + 1, W.dtype)
    h_step = np.full(max_dist2 + 1, -1, np.int64)  # h_of[dist2] holds sample h_step's value
    for t in range(n_t):
        x = I[idx[t]]
        _distances(W, x, d, fresh, t)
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
        has_next = t + 1 < n_t
        x_next = I[idx[t + 1]] if has_next else x
        for row in range(r0, r1 + 1):
            for col in range(c0, c1 + 1):
                dist2 = (row - br) ** 2 + (col - bc) ** 2
                if log_cutoff > 0.0 and dist2 > two_s2 * log_cutoff:
                    continue
                k = row * n_cols + col
                if h_step[dist2] != t:
                    h_of[dist2] = W.dtype.type(alpha * np.exp(-dist2 / two_s2))
                    h_step[dist2] = t
                h = h_of[dist2]
                if has_next:
                    d[k] = _update_distance(W, k, x, h, tiny, x_next)
                    fresh[k] = t + 1
                else:
                    _update(W, k, x, h, tiny)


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
