"""Population analyses of the recorded areas: decoding, representational similarity, subspaces.

Do observation and execution share one population code, as mirror neurons would have it?

- :func:`cross_decoding`: behaviour or action decoded from the population (PCA then
  shrinkage LDA, scikit-learn), cross-validated over episodes; trained on one condition and
  tested on every condition in the same held-out episodes, so the diagonal is the
  within-condition accuracy and the off-diagonal the transfer. Chance from label
  permutations of the held-out predictions.
- :func:`condition_rdms` and :func:`rdm_similarity`: condition-mean patterns per
  (behaviour, action) cell, RDM = 1 - Pearson r (Kriegeskorte, Mur & Bandettini 2008), and
  the RDM of the vision code of the same cells (the model RDM of the visual states both
  conditions share); RDMs of two conditions compared by Spearman's rho of their upper
  triangles, with a Mantel-like null (cell labels permuted), and by the partial Spearman
  correlation with the vision RDMs partialled out (:func:`partial_spearman`).
- :func:`subspace_alignment`: the alignment index of Elsayed et al. (2016): how much of one
  condition's variance lies in another condition's top-k principal subspace, normalised by
  the variance of its own top-k subspace; null from random subspaces drawn from the data
  covariance, ceiling from split halves of the condition itself.

Responses and labels are those of :mod:`mirror_analysis.probing.selectivity` (HM activations, SOM
``-distance``; actions are the teacher's in recognition, the produced ones in performance).
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import combinations, permutations

import numpy as np
import pandas as pd
from scipy import stats

from mirror_analysis._threads import single_blas_thread
from mirror_analysis._validation import check_choice, check_int, check_rng
from mirror_analysis.model.config import CodeConfig
from mirror_analysis.model.encoding import ACTIONS, WORDS, encode_vision
from mirror_analysis.probing.probes import Recording
from mirror_analysis.probing.selectivity import (
    AREAS,
    LABELS,
    RESPONSE_SIGNALS,
    _check_recording,
    episode_index,
    responses,
    step_labels,
)

#: The compared conditions: execution (HM.r2) and the two observations (HM.r).
POPULATION_CONDITIONS = ("execution", "observation", "vision_only")


def _conditions(area: str, conditions: Sequence[str], minimum: int) -> list[str]:
    check_choice(area, "area", AREAS)
    conditions = list(conditions)
    if len(conditions) < minimum:
        raise ValueError(
            f"need at least {minimum} condition(s), got {conditions}; expected some of "
            f"{tuple(RESPONSE_SIGNALS[area])}"
        )
    if len(set(conditions)) != len(conditions):
        raise ValueError(f"conditions must be distinct, got {conditions}")
    for c in conditions:
        check_choice(c, f"condition for area {area}", tuple(RESPONSE_SIGNALS[area]))
    return conditions


def _permutation_p(observed: float, null: np.ndarray) -> float:
    return float((1 + np.sum(null >= observed - 1e-12)) / (1 + null.size))


# -- cross-condition decoding ---------------------------------------------------------------
def _pca(n_components: int, n_train: int, n_units: int, seed: int):
    from sklearn.decomposition import PCA

    k = max(1, min(n_components, n_train - 1, n_units))
    return PCA(n_components=k, svd_solver="randomized", random_state=seed)


def _lda():
    from sklearn.discriminant_analysis import LinearDiscriminantAnalysis

    return LinearDiscriminantAnalysis(solver="lsqr", shrinkage="auto")


def episode_folds(
    recording: Recording, n_splits: int, rng: np.random.Generator
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Cross-validation folds of whole episodes, stratified by behaviour.

    Each fold holds out about ``1/n_splits`` of every behaviour's episodes (scikit-learn's
    ``StratifiedGroupKFold`` with groups = episodes); refuses fewer than ``n_splits``
    episodes of any behaviour.
    """
    from sklearn.model_selection import StratifiedGroupKFold

    check_int(n_splits, "n_splits", minimum=2)
    index, _, behaviour = episode_index(recording)
    for b in np.unique(behaviour):
        n = int(np.sum(behaviour == b))
        if n < n_splits:
            raise ValueError(
                f"too few trials for {n_splits}-fold cross-validation: {n} '{b}' episode(s); "
                f"need >= {n_splits} of every behaviour (lower n_splits or record more)"
            )
    if len(np.unique(behaviour)) < 2:
        raise ValueError("cross-validation needs episodes of at least two behaviours")
    split = StratifiedGroupKFold(
        n_splits=n_splits, shuffle=True, random_state=int(rng.integers(2**31 - 1))
    )
    steps = recording.trials["behaviour"].astype(str).to_numpy()
    return [(tr, te) for tr, te in split.split(np.zeros(len(steps)), steps, groups=index)]


def _label_null(
    labels: np.ndarray,
    predicted: np.ndarray,
    target: str,
    ep_index: np.ndarray,
    n_permutations: int,
    rng: np.random.Generator,
) -> np.ndarray:
    """Accuracies of fixed predictions against permuted labels (trial structure kept)."""
    codes = np.unique(np.concatenate([labels, predicted]), return_inverse=True)[1]
    truth, pred = codes[: labels.size], codes[labels.size :]
    n = truth.size
    if target == "behaviour":
        ep_labels = np.empty(ep_index.max() + 1, dtype=np.int64)
        ep_labels[ep_index] = truth
        perm = rng.permuted(np.tile(np.arange(ep_labels.size), (n_permutations, 1)), axis=1)
        shuffled = ep_labels[perm][:, ep_index]
    else:
        shifts = rng.integers(1, n, size=n_permutations) if n > 1 else np.zeros(1, int)
        shuffled = truth[(np.arange(n)[None, :] + shifts[:, None]) % n]
    return np.mean(shuffled == pred[None, :], axis=1)


@single_blas_thread
def cross_decoding(
    recording: Recording,
    area: str = "HM",
    targets: Sequence[str] = LABELS,
    conditions: Sequence[str] = POPULATION_CONDITIONS,
    *,
    n_splits: int = 5,
    n_components: int = 50,
    n_permutations: int = 1000,
    rng: np.random.Generator,
) -> pd.DataFrame:
    """Decode each target from one condition's population and test it on every condition.

    For each fold of whole episodes (:func:`episode_folds`), a decoder (PCA to
    ``n_components`` dimensions fitted on the training steps, then LDA with Ledoit-Wolf
    shrinkage) is trained on each condition's training steps and predicts the held-out steps
    of every condition. Identical conditions therefore give identical within and transfer
    accuracies. The PCA of a training set is shared by the targets.

    Chance: the held-out predictions scored against permuted labels, ``n_permutations``
    times; behaviour labels are permuted between episodes (trials), action labels circularly
    shifted along the step sequence (actions are autocorrelated within an episode).

    Returns
    -------
    pandas.DataFrame
        One row per (target, train, test): ``seed, area, target, train_condition,
        test_condition, kind ('within'/'transfer'), accuracy, balanced_accuracy,
        chance_mean, chance_q95, p_value, n_steps, n_folds, n_components``.
    """
    from sklearn.metrics import balanced_accuracy_score

    _check_recording(recording)
    conditions = _conditions(area, conditions, 1)
    targets = list(targets)
    if not targets:
        raise ValueError(f"no target given; expected some of {LABELS}")
    for t in targets:
        check_choice(t, "target", LABELS)
    check_int(n_components, "n_components")
    check_int(n_permutations, "n_permutations")
    check_rng(rng)
    X = {c: responses(recording, area, c) for c in conditions}
    y = {(t, c): step_labels(recording, c, t) for t in targets for c in conditions}
    folds = episode_folds(recording, n_splits, rng)
    model_seed = int(rng.integers(2**31 - 1))
    ep_index = episode_index(recording)[0]
    n = len(recording.trials)
    pred = {
        (t, a, b): np.empty(n, dtype=object)
        for t in targets
        for a in conditions
        for b in conditions
    }
    for train, test in folds:
        for a in conditions:
            pca = _pca(n_components, train.size, X[a].shape[1], model_seed)
            Z_train = pca.fit_transform(X[a][train])
            Z_test = {b: pca.transform(X[b][test]) for b in conditions}
            for t in targets:
                labels = y[(t, a)][train]
                classes = np.unique(labels)
                model = _lda().fit(Z_train, labels) if classes.size > 1 else None
                for b in conditions:
                    pred[(t, a, b)][test] = (
                        model.predict(Z_test[b]) if model is not None else classes[0]
                    )
    rows = []
    for (t, a, b), p in pred.items():
        p = p.astype(str)
        truth = y[(t, b)]
        accuracy = float(np.mean(p == truth))
        null = _label_null(truth, p, t, ep_index, n_permutations, rng)
        rows.append(
            {
                "seed": recording.seed,
                "area": area,
                "target": t,
                "train_condition": a,
                "test_condition": b,
                "kind": "within" if a == b else "transfer",
                "accuracy": accuracy,
                "balanced_accuracy": float(balanced_accuracy_score(truth, p)),
                "chance_mean": float(null.mean()),
                "chance_q95": float(np.quantile(null, 0.95)),
                "p_value": _permutation_p(accuracy, null),
                "n_steps": n,
                "n_folds": len(folds),
                "n_components": int(min(n_components, X[a].shape[1])),
            }
        )
    return pd.DataFrame(rows)


# -- representational similarity ------------------------------------------------------------
#: The patterns whose RDMs :func:`condition_rdms` gives: the area's responses, and the vision
#: code (the model RDM of the visual states, the same cells).
PATTERNS = ("response", "vision")


def _rdm(patterns: np.ndarray) -> np.ndarray:
    """1 - Pearson r between the rows of ``patterns`` (a constant row correlates 0).

    Dissimilarities within 1e-12 of 0 or 2 are rounding (identical or opposite patterns)
    and are set to it, so that identical patterns tie in the ranks of a comparison.
    """
    with np.errstate(invalid="ignore", divide="ignore"):
        r = np.corrcoef(patterns)
    rdm = 1.0 - np.nan_to_num(np.atleast_2d(r), nan=0.0)
    rdm[np.abs(rdm) < 1e-12] = 0.0
    rdm[np.abs(rdm - 2.0) < 1e-12] = 2.0
    np.fill_diagonal(rdm, 0.0)
    return rdm


def vision_codes(recording: Recording, codes: CodeConfig | None = None) -> np.ndarray:
    """The encoded vision input of every step, ``(n_steps, 96)`` (``[x, y, phi]`` codes).

    The states are the trials' ``vision_x, vision_y, vision_phi``; ``codes`` is the
    network's :class:`~mirror_analysis.model.config.CodeConfig` (default: the default codes).
    """
    trials = _check_recording(recording).trials
    missing = [c for c in ("vision_x", "vision_y", "vision_phi") if c not in trials.columns]
    if missing:
        raise ValueError(f"the recording's trials lack the vision state columns {missing}")
    return encode_vision(
        trials["vision_x"].to_numpy(np.float64),
        trials["vision_y"].to_numpy(np.float64),
        trials["vision_phi"].to_numpy(np.float64),
        CodeConfig() if codes is None else codes,
    )


@single_blas_thread
def condition_rdms(
    recording: Recording,
    area: str = "HM",
    conditions: Sequence[str] = POPULATION_CONDITIONS,
    *,
    min_steps: int = 5,
    codes: CodeConfig | None = None,
) -> pd.DataFrame:
    """Representational dissimilarity matrices of (behaviour, action) cells per condition.

    A cell's pattern is the condition-mean response over its steps; only cells with at
    least ``min_steps`` steps in *every* condition are kept, so the RDMs of all conditions
    share their cells. Dissimilarity = 1 - Pearson r between two cells' patterns. Beside
    each condition's response RDM, the RDM of the vision code (:func:`vision_codes`, with
    the network's ``codes``) of the same cells, each cell's mean code over the same steps:
    the geometry that the visual states alone give both conditions.

    Returns
    -------
    pandas.DataFrame
        Long form, every ordered cell pair: ``seed, area, condition, pattern ('response' or
        'vision'), cell_a, cell_b, dissimilarity, n_cells`` (cells named
        ``'behaviour/action'``, in WORDS x ACTIONS order).
    """
    _check_recording(recording)
    conditions = _conditions(area, conditions, 1)
    check_int(min_steps, "min_steps")
    behaviour = recording.trials["behaviour"].astype(str).to_numpy()
    cells = [f"{b}/{a}" for b in WORDS for a in ACTIONS]
    per_condition = {
        c: np.array(
            [
                f"{b}/{a}"
                for b, a in zip(behaviour, step_labels(recording, c, "action"), strict=True)
            ]
        )
        for c in conditions
    }
    keep = [
        cell
        for cell in cells
        if all(np.sum(v == cell) >= min_steps for v in per_condition.values())
    ]
    if len(keep) < 3:
        raise ValueError(
            f"only {len(keep)} (behaviour, action) cell(s) have >= {min_steps} steps in every "
            f"condition of {conditions}; an RDM comparison needs at least 3"
        )
    vision = vision_codes(recording, codes)
    ia, ib = np.meshgrid(np.arange(len(keep)), np.arange(len(keep)), indexing="ij")
    names_a = np.asarray(keep, dtype=object)[ia.ravel()]
    names_b = np.asarray(keep, dtype=object)[ib.ravel()]
    rows = []
    for c in conditions:
        names = per_condition[c]
        members = [names == cell for cell in keep]
        for pattern, X in (("response", responses(recording, area, c)), ("vision", vision)):
            rdm = _rdm(np.stack([X[m].mean(axis=0) for m in members]))
            rows.append(
                pd.DataFrame(
                    {
                        "seed": recording.seed,
                        "area": area,
                        "condition": c,
                        "pattern": pattern,
                        "cell_a": names_a,
                        "cell_b": names_b,
                        "dissimilarity": rdm.ravel(),
                        "n_cells": len(keep),
                    }
                )
            )
    return pd.concat(rows, ignore_index=True)


def _rdm_matrix(rdms: pd.DataFrame, condition: str, cells: list[str], pattern: str) -> np.ndarray:
    part = rdms[(rdms["condition"] == condition) & (rdms["pattern"] == pattern)]
    wide = part.pivot(index="cell_a", columns="cell_b", values="dissimilarity")
    return wide.loc[cells, cells].to_numpy(float)


def _pearson(a: np.ndarray, b: np.ndarray) -> float:
    a, b = a - a.mean(), b - b.mean()
    norm = float(np.sqrt((a * a).sum() * (b * b).sum()))
    scale = max(float(np.abs(a).max(initial=0.0)), float(np.abs(b).max(initial=0.0)), 1.0)
    if norm <= 1e-12 * scale * scale * a.size:
        return float("nan")
    return float(np.clip((a * b).sum() / norm, -1.0, 1.0))


def _spearman(a: np.ndarray, b: np.ndarray) -> float:
    """Spearman's rho (Pearson on average ranks); NaN when either vector is constant."""
    return _pearson(stats.rankdata(a), stats.rankdata(b))


def partial_spearman(
    x: Sequence[float] | np.ndarray,
    y: Sequence[float] | np.ndarray,
    covariates: Sequence[float] | np.ndarray,
) -> float:
    """Spearman correlation of ``x`` and ``y`` with ``covariates`` partialled out.

    All vectors are rank-transformed (average ranks for ties); the ranks of ``x`` and ``y``
    are each regressed on an intercept and the ranks of every covariate (least squares), and
    the result is the Pearson correlation of the two residual vectors. With one covariate
    ``z`` this is ``(r_xy - r_xz r_yz) / sqrt((1 - r_xz^2) (1 - r_yz^2))`` on the ranks.

    Parameters
    ----------
    x, y
        ``(n,)`` values, e.g. the upper triangles of two RDMs.
    covariates
        ``(n,)`` or ``(k, n)``: one or more vectors to partial out (e.g. model RDMs).

    Returns
    -------
    float
        In [-1, 1]; NaN when a residual vector is zero (``x`` or ``y`` is explained by the
        covariates, or constant).
    """
    x = np.asarray(x, dtype=np.float64).ravel()
    y = np.asarray(y, dtype=np.float64).ravel()
    Z = np.atleast_2d(np.asarray(covariates, dtype=np.float64))
    n = x.size
    if y.size != n or Z.shape[1] != n:
        raise ValueError(
            f"x, y and every covariate must have the same length, got {n}, {y.size} and "
            f"{Z.shape[1]}"
        )
    if n < 3:
        raise ValueError(f"a partial correlation needs at least 3 values, got {n}")
    for name, v in (("x", x), ("y", y), ("covariates", Z)):
        if not np.all(np.isfinite(v)):
            raise ValueError(f"{name} contains a non-finite value")
    design = np.column_stack([np.ones(n), stats.rankdata(Z, axis=1).T])
    ranks = np.column_stack([stats.rankdata(x), stats.rankdata(y)])
    coef = np.linalg.lstsq(design, ranks, rcond=None)[0]
    resid = ranks - design @ coef
    return _pearson(resid[:, 0], resid[:, 1])


@single_blas_thread
def rdm_similarity(
    rdms: pd.DataFrame, *, n_permutations: int = 1000, rng: np.random.Generator
) -> pd.DataFrame:
    """RDMs of every pair of conditions compared: raw and with the vision code partialled out.

    Parameters
    ----------
    rdms
        :func:`condition_rdms` of one seed and area (response and vision RDMs).

    Returns
    -------
    pandas.DataFrame
        One row per condition pair: ``seed, area, condition_a, condition_b, spearman,
        null_mean, null_sd, null_q95, p_value, z, partial_spearman, vision_a, vision_b,
        n_cells``. ``spearman`` is Spearman's rho of the two response RDMs' upper triangles;
        its null permutes the cells (rows and columns together) of the second RDM, ``p`` is
        one-sided (rho greater than under the null); with few cells the number of distinct
        permutations (n_cells!) bounds the resolution. ``partial_spearman`` is their partial
        Spearman correlation with both conditions' vision-code RDMs partialled out
        (:func:`partial_spearman`): what the conditions share beyond the visual states they
        both present. ``vision_a`` and ``vision_b`` are the Spearman rho of each condition's
        response RDM with its own vision RDM.
    """
    need = ["seed", "area", "condition", "pattern", "cell_a", "cell_b", "dissimilarity"]
    if not isinstance(rdms, pd.DataFrame) or any(c not in rdms.columns for c in need):
        raise ValueError(f"rdms must be a condition_rdms table with columns {need}")
    if rdms["seed"].nunique() != 1 or rdms["area"].nunique() != 1:
        raise ValueError("rdms must hold one seed and one area")
    check_int(n_permutations, "n_permutations")
    check_rng(rng)
    conditions = list(dict.fromkeys(rdms["condition"]))
    if len(conditions) < 2:
        raise ValueError(f"need RDMs of at least two conditions, got {conditions}")
    for c in conditions:
        have = set(rdms.loc[rdms["condition"] == c, "pattern"])
        if have != set(PATTERNS):
            raise ValueError(
                f"condition {c!r} has RDMs of patterns {sorted(have)}; expected {list(PATTERNS)}"
            )
    cells = list(dict.fromkeys(rdms["cell_a"]))
    m = len(cells)
    iu = np.triu_indices(m, k=1)
    upper = {(c, p): _rdm_matrix(rdms, c, cells, p)[iu] for c in conditions for p in PATTERNS}
    perms = rng.permuted(np.tile(np.arange(m), (n_permutations, 1)), axis=1)
    rows = []
    for a, b in combinations(conditions, 2):
        A, B = upper[(a, "response")], _rdm_matrix(rdms, b, cells, "response")
        rho = _spearman(A, B[iu])
        permuted = B[perms[:, :, None], perms[:, None, :]][:, iu[0], iu[1]]
        ra = stats.rankdata(A)
        rb = stats.rankdata(permuted, axis=1)
        ra, rb = ra - ra.mean(), rb - rb.mean(axis=1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            null = (rb @ ra) / (np.sqrt((rb * rb).sum(axis=1)) * np.sqrt((ra * ra).sum()))
        null = np.nan_to_num(null, nan=0.0)
        sd = float(null.std(ddof=1)) if null.size > 1 else float("nan")
        vision = np.stack([upper[(a, "vision")], upper[(b, "vision")]])
        rows.append(
            {
                "seed": int(rdms["seed"].iloc[0]),
                "area": str(rdms["area"].iloc[0]),
                "condition_a": a,
                "condition_b": b,
                "spearman": rho,
                "null_mean": float(null.mean()),
                "null_sd": sd,
                "null_q95": float(np.quantile(null, 0.95)),
                "p_value": _permutation_p(rho, null) if np.isfinite(rho) else float("nan"),
                "z": float((rho - null.mean()) / sd) if sd > 0 else float("nan"),
                "partial_spearman": partial_spearman(A, B[iu], vision),
                "vision_a": _spearman(A, upper[(a, "vision")]),
                "vision_b": _spearman(B[iu], upper[(b, "vision")]),
                "n_cells": m,
            }
        )
    return pd.DataFrame(rows)


# -- subspace alignment ---------------------------------------------------------------------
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
