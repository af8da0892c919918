"""Representational similarity of the conditions: RDMs of (behaviour, action) cells compared.

:func:`condition_rdms`: condition-mean patterns per (behaviour, action) cell, RDM = 1 -
Pearson r (Kriegeskorte, Mur & Bandettini 2008), and the RDM of the vision code of the same
cells (:func:`vision_codes`: the model RDM of the visual states both conditions share).
:func:`rdm_similarity`: the RDMs of two conditions compared by Spearman's rho of their upper
triangles, with a Mantel-like null (cell labels permuted), and by the partial Spearman
correlation with the vision RDMs partialled out (:func:`partial_spearman`).
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import combinations

import numpy as np
import pandas as pd
from scipy import stats

from mirror_analysis._threads import single_blas_thread
from mirror_analysis._validation import check_int, check_rng
from mirror_analysis.model.config import CodeConfig
from mirror_analysis.model.encoding import ACTIONS, WORDS, encode_vision
from mirror_analysis.probing.population.common import (
    POPULATION_CONDITIONS,
    _conditions,
    _permutation_p,
)
from mirror_analysis.probing.probes import Recording
from mirror_analysis.probing.responses import _check_recording, responses, step_labels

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


# -- comparing RDMs ---------------------------------------------------------------------------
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
