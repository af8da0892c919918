"""Subspace alignment: how much of one condition's variance lies in another's top-k PCs.

:func:`subspace_alignment`: the alignment index of Elsayed et al. (2016)
(:func:`alignment_index`), one condition's variance in another condition's top-k principal
subspace normalised by the variance of its own top-k subspace; null from random subspaces
drawn from the data covariance (:func:`random_alignment`), ceiling from split halves of the
condition itself.
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import combinations, permutations

import numpy as np
import pandas as pd

from mirror_analysis._threads import single_blas_thread
from mirror_analysis._validation import check_int, check_rng
from mirror_analysis.probing.population.common import (
    POPULATION_CONDITIONS,
    _conditions,
    _permutation_p,
)
from mirror_analysis.probing.probes import Recording
from mirror_analysis.probing.responses import _check_recording, episode_index, responses


def _covariance(X: np.ndarray) -> np.ndarray:
    Xc = X - X.mean(axis=0)
    return (Xc.T @ Xc) / max(len(X) - 1, 1)


def _top(C: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray, float]:
    """The top-k eigenvalues (descending), their eigenvectors and the total variance.

    Lanczos (``scipy.sparse.linalg.eigsh``) for the top-k pairs, started from the units'
    standard deviations (deterministic); a full ``eigh`` if it does not converge. The total
    variance is the trace.
    """
    from scipy.sparse.linalg import ArpackNoConvergence, eigsh

    n = C.shape[0]
    try:
        if k >= n - 1:
            raise ArpackNoConvergence("k too large for Lanczos", np.empty(0), np.empty((n, 0)))
        v0 = np.sqrt(np.maximum(np.diag(C), 0.0)) + 1.0 / n
        values, vectors = eigsh(C, k=k, which="LA", v0=v0)
    except ArpackNoConvergence:
        values, vectors = np.linalg.eigh(C)
    order = np.argsort(values)[::-1][:k]
    return np.maximum(values[order], 0.0), vectors[:, order], float(np.trace(C))


def alignment_index(C_data: np.ndarray, basis: np.ndarray, top_variance: float) -> float:
    """``tr(D^T C D) / sum of the top-k eigenvalues of C`` (Elsayed et al. 2016).

    ``basis`` D is an orthonormal ``(n_units, k)`` basis; 1 when it spans the data's own
    top-k principal subspace, near 0 when orthogonal to the data's variance.
    """
    if top_variance <= 0:
        return float("nan")
    return float(np.trace(basis.T @ C_data @ basis) / top_variance)


def _split_halves(recording: Recording) -> tuple[np.ndarray, np.ndarray]:
    """Two halves of the steps, alternate episodes within each behaviour (deterministic)."""
    index, _, behaviour = episode_index(recording)
    half = np.zeros(behaviour.size, dtype=bool)
    for b in np.unique(behaviour):
        ids = np.flatnonzero(behaviour == b)
        half[ids[1::2]] = True
    return ~half[index], half[index]


def random_alignment(
    C_draw: np.ndarray,
    C_data: Sequence[np.ndarray],
    top_variance: Sequence[float],
    k: int,
    n: int,
    rng: np.random.Generator,
    *,
    tol: float = 1e-9,
    block: int = 250,
) -> np.ndarray:
    """Alignment indices of each ``C_data`` in ``n`` random k-dimensional subspaces.

    The subspaces are drawn from the covariance ``C_draw`` (Elsayed et al. 2016):
    ``v = U S^(1/2) w`` with ``w ~ N(0, I)``, ``U, S`` the eigenvectors and eigenvalues of
    ``C_draw``; the k vectors are orthonormalised. The draw works in ``C_draw``'s eigenbasis
    and drops the directions that together carry less than ``tol`` of its variance (their
    share of any drawn vector is of that order). Returns ``(len(C_data), n)``.
    """
    values, vectors = np.linalg.eigh(C_draw)
    order = np.argsort(values)[::-1]
    values = np.maximum(values[order], 0.0)
    total = values.sum()
    if total <= 0:
        return np.full((len(C_data), n), np.nan)
    m = int(np.searchsorted(np.cumsum(values) / total, 1.0 - tol) + 1)
    m = min(max(m, k), values.size)
    basis = vectors[:, order[:m]]
    scale = np.sqrt(values[:m])
    reduced = [basis.T @ C @ basis for C in C_data]
    out = np.empty((len(C_data), n))
    for start in range(0, n, block):
        p = min(block, n - start)
        w = (rng.standard_normal((p, m, k)) * scale[None, :, None]).astype(np.float64)
        q = np.linalg.qr(w)[0]
        flat = q.transpose(1, 0, 2).reshape(m, p * k)
        for i, (C, s) in enumerate(zip(reduced, top_variance, strict=True)):
            proj = (flat * (C @ flat)).sum(axis=0).reshape(p, k).sum(axis=1)
            out[i, start : start + p] = proj / s if s > 0 else np.nan
    return out


@single_blas_thread
def subspace_alignment(
    recording: Recording,
    area: str = "HM",
    conditions: Sequence[str] = POPULATION_CONDITIONS,
    *,
    n_components: int = 10,
    n_permutations: int = 1000,
    rng: np.random.Generator,
) -> pd.DataFrame:
    """Alignment index of each condition's activity in each other condition's top-k PCs.

    For every ordered pair (data condition a, subspace condition b): ``A = tr(D_b^T C_a D_b)
    / sum_{i<=k} s_i(C_a)`` with ``D_b`` the top-``n_components`` principal axes of
    condition b and ``s_i(C_a)`` the eigenvalues of a's covariance (Elsayed et al. 2016).

    Null: ``n_permutations`` random k-dimensional subspaces drawn from the covariance of the
    two conditions together (mean of their covariances), so the null keeps the data's
    anisotropy: A above the null's 95th percentile means more alignment than the shared
    covariance structure alone gives. Ceiling: ``within``, the alignment between two halves
    of condition a (alternate episodes of each behaviour; the mean of both directions),
    i.e. what a perfectly shared code would reach with this much data.

    Returns
    -------
    pandas.DataFrame
        One row per ordered pair: ``seed, area, condition, subspace, alignment, null_mean,
        null_q05, null_q95, p_value, within, variance_explained (share of b's variance in
        its top k), n_components``.
    """
    _check_recording(recording)
    conditions = _conditions(area, conditions, 2)
    check_int(n_components, "n_components")
    check_int(n_permutations, "n_permutations")
    check_rng(rng)
    X = {c: responses(recording, area, c) for c in conditions}
    n_units = next(iter(X.values())).shape[1]
    if n_components >= n_units:
        raise ValueError(f"n_components must be < the {n_units} units, got {n_components}")
    k = n_components
    C = {c: _covariance(X[c]) for c in conditions}
    top = {c: _top(C[c], k) for c in conditions}
    first, second = _split_halves(recording)
    within = {}
    for c in conditions:
        C1, C2 = _covariance(X[c][first]), _covariance(X[c][second])
        (s1, D1, _), (s2, D2, _) = _top(C1, k), _top(C2, k)
        within[c] = 0.5 * (
            alignment_index(C1, D2, s1[:k].sum()) + alignment_index(C2, D1, s2[:k].sum())
        )
    null = {}
    for a, b in combinations(conditions, 2):
        pair = (a, b)
        values = random_alignment(
            0.5 * (C[a] + C[b]),
            [C[c] for c in pair],
            [top[c][0][:k].sum() for c in pair],
            k,
            n_permutations,
            rng,
        )
        for c, v in zip(pair, values, strict=True):
            null[(c, frozenset(pair))] = v
    rows = []
    for a, b in permutations(conditions, 2):
        s_a, D_b = top[a][0], top[b][1]
        value = alignment_index(C[a], D_b, s_a[:k].sum())
        nl = null[(a, frozenset((a, b)))]
        s_b, total_b = top[b][0], top[b][2]
        rows.append(
            {
                "seed": recording.seed,
                "area": area,
                "condition": a,
                "subspace": b,
                "alignment": value,
                "null_mean": float(np.mean(nl)),
                "null_q05": float(np.quantile(nl, 0.05)),
                "null_q95": float(np.quantile(nl, 0.95)),
                "p_value": _permutation_p(value, nl),
                "within": within[a],
                "variance_explained": float(s_b.sum() / total_b) if total_b > 0 else 0.0,
                "n_components": k,
            }
        )
    return pd.DataFrame(rows)
