"""Cross-condition decoding: a decoder trained on one condition's population, tested on all.

:func:`cross_decoding`: behaviour or action decoded from the population (PCA then shrinkage
LDA, scikit-learn), cross-validated over episodes (:func:`episode_folds`); trained on one
condition and tested on every condition in the same held-out episodes, so the diagonal is the
within-condition accuracy and the off-diagonal the transfer. Chance from label permutations
of the held-out predictions.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from mirror_analysis._threads import single_blas_thread
from mirror_analysis._validation import check_choice, check_int, check_rng
from mirror_analysis.probing.population.common import (
    POPULATION_CONDITIONS,
    _conditions,
    _permutation_p,
)
from mirror_analysis.probing.probes import Recording
from mirror_analysis.probing.responses import (
    LABELS,
    _check_recording,
    episode_index,
    responses,
    step_labels,
)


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
