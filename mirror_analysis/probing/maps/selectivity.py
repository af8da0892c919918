"""Selectivity maps of the HM area (F5) and the SOM area (F6): each unit's preferred label.

:func:`unit_selectivity`, per unit and condition of a
:class:`~mirror_analysis.probing.probes.Recording`: the preferred behaviour (word) and
preferred motor unit (action), a preference index on baseline-subtracted mean responses
(:func:`preference`), and the eta-squared of a one-way ANOVA by label with its F test and
Benjamini-Hochberg q-value (:func:`anova_by_label`). The ANOVA runs on trial means, as a
single-unit tuning analysis does: one value per episode for the behaviour, one value per
(episode, action) for the action, never on the autocorrelated steps. Responses, baselines
and labels are those of :mod:`mirror_analysis.probing.responses`. The SOM's labelling by
winner hits and its binding statements are in :mod:`mirror_analysis.probing.maps.bindings`,
its map quality and winner stability in :mod:`mirror_analysis.probing.maps.quality`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd
from scipy import stats

from mirror_analysis._threads import single_blas_thread
from mirror_analysis._validation import as_float_array, check_choice
from mirror_analysis.probing.probes import Recording
from mirror_analysis.probing.responses import (
    AREAS,
    LABELS,
    RESPONSE_SIGNALS,
    _check_recording,
    _codes,
    baseline,
    episode_index,
    label_levels,
    responses,
    sheet_position,
    step_labels,
)

#: The conditions of the maps (the brief's defaults).
DEFAULT_CONDITIONS: dict[str, tuple[str, ...]] = {
    "HM": ("observation", "vision_only", "execution"),
    "SOM": ("observation", "execution"),
}


# -- one-way ANOVA, vectorised over units ---------------------------------------------------
def anova_by_label(X: np.ndarray, codes: np.ndarray, n_levels: int) -> dict[str, np.ndarray | int]:
    """One-way ANOVA of every column of ``X`` by the groups ``codes`` (0 .. n_levels-1).

    Returns the per-level means ``(n_levels, n_units)`` (NaN for absent levels), counts,
    ``eta_squared`` = SS_between / SS_total, ``F``, ``p_value`` and the degrees of freedom.
    Columns without variance, or fewer than two levels present, give NaN statistics.
    """
    X = as_float_array(X, "X", shape=(None, None))
    codes = np.asarray(codes, dtype=np.int64)
    if codes.shape != (len(X),):
        raise ValueError(f"codes must have shape ({len(X)},), got {codes.shape}")
    onehot = np.zeros((len(X), n_levels))
    onehot[np.arange(len(X)), codes] = 1.0
    counts = onehot.sum(axis=0)
    present = counts > 0
    with np.errstate(invalid="ignore", divide="ignore"):
        means = (onehot.T @ X) / counts[:, None]
    means[~present] = np.nan
    grand = X.mean(axis=0)
    ss_total = ((X - grand) ** 2).sum(axis=0)
    ss_between = (counts[present, None] * (means[present] - grand) ** 2).sum(axis=0)
    k, n = int(present.sum()), len(X)
    df_b, df_w = k - 1, n - k
    nan = np.full(X.shape[1], np.nan)
    if df_b < 1 or df_w < 1:
        return {
            "means": means,
            "counts": counts,
            "eta_squared": nan,
            "F": nan,
            "p_value": nan,
            "df_between": df_b,
            "df_within": df_w,
        }
    ss_within = np.maximum(ss_total - ss_between, 0.0)
    scale = np.maximum(np.abs(X).max(axis=0), 1e-300)
    flat = ss_total <= (1e-12 * scale) ** 2 * n
    with np.errstate(invalid="ignore", divide="ignore"):
        eta = np.where(flat, np.nan, ss_between / np.where(flat, 1.0, ss_total))
        F = (ss_between / df_b) / (ss_within / df_w)
    F = np.where(flat, np.nan, F)
    p = np.where(np.isnan(F), np.nan, stats.f.sf(np.where(np.isnan(F), 0.0, F), df_b, df_w))
    return {
        "means": means,
        "counts": counts,
        "eta_squared": np.clip(eta, 0.0, 1.0),
        "F": F,
        "p_value": p,
        "df_between": df_b,
        "df_within": df_w,
    }


def preference(
    means: np.ndarray, base: np.ndarray, counts: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Preferred level, preference index and preferred response of every unit.

    ``means`` are the per-level means ``(n_levels, n_units)``, ``counts`` the observations
    per level (levels with none are left out). ``R_l = max(mean_l - baseline, 0)``; the
    preferred level is the one of the largest mean (first on ties);
    ``PI = (R_pref - mean_{l != pref} R_l) / (R_pref + mean_{l != pref} R_l)`` lies in [0, 1]
    (1: a response to one label only; 0: equal responses, or none above baseline; NaN with
    fewer than two levels present).
    """
    present = np.asarray(counts) > 0
    R = np.maximum(means - base[None, :], 0.0)
    filled = np.where(present[:, None], means, -np.inf)
    pref = np.argmax(filled, axis=0)
    r_pref = R[pref, np.arange(R.shape[1])]
    n_other = present.sum() - 1
    if n_other < 1:
        return pref, np.full(R.shape[1], np.nan), r_pref
    others = (np.where(present[:, None], R, 0.0).sum(axis=0) - r_pref) / n_other
    total = r_pref + others
    with np.errstate(invalid="ignore", divide="ignore"):
        index = np.where(total > 0, (r_pref - others) / np.where(total > 0, total, 1.0), 0.0)
    return pref, index, r_pref


def trial_means(X: np.ndarray, index: np.ndarray, n_groups: int) -> np.ndarray:
    """Mean of the rows of ``X`` per group ``index`` (0 .. n_groups-1), ``(n_groups, n_units)``.

    Every group must hold at least one row.
    """
    X = np.asarray(X, dtype=np.float64)
    index = np.asarray(index, dtype=np.int64)
    counts = np.bincount(index, minlength=n_groups)
    if counts.size != n_groups or np.any(counts == 0):
        raise ValueError(
            f"every one of the {n_groups} groups needs at least one step; group indices must "
            f"lie in 0..{n_groups - 1}"
        )
    order = np.argsort(index, kind="stable")
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    return np.add.reduceat(X[order], starts, axis=0) / counts[:, None]


def episode_label_means(
    X: np.ndarray, episode: np.ndarray, codes: np.ndarray, n_levels: int
) -> tuple[np.ndarray, np.ndarray]:
    """Each episode's mean response per label, the unit of the action ANOVA.

    Parameters
    ----------
    X
        Responses ``(n_steps, n_units)``.
    episode
        Each step's episode index (:func:`~mirror_analysis.probing.responses.episode_index`).
    codes
        Each step's label code (0 .. n_levels-1).
    n_levels
        Number of possible labels.

    Returns
    -------
    (means, cell_codes)
        ``(n_cells, n_units)``: one row per (episode, label) pair that occurs, the mean over
        its steps; and each row's label code. A label that an episode shows for 30 steps and
        one it shows for 2 weigh alike, as trials do in a tuning analysis.
    """
    episode = np.asarray(episode, dtype=np.int64)
    codes = np.asarray(codes, dtype=np.int64)
    if episode.shape != codes.shape or episode.shape != (len(X),):
        raise ValueError(
            f"episode and codes must have one entry per step ({len(X)}), got shapes "
            f"{episode.shape} and {codes.shape}"
        )
    cells, inverse = np.unique(episode * n_levels + codes, return_inverse=True)
    return trial_means(X, inverse.ravel(), cells.size), cells % n_levels


def _bh(p: np.ndarray) -> np.ndarray:
    """Benjamini-Hochberg q-values of the finite entries of ``p`` (NaN stays NaN)."""
    q = np.full(p.shape, np.nan)
    ok = np.isfinite(p)
    if ok.any():
        q[ok] = stats.false_discovery_control(p[ok], method="bh")
    return q


# -- the maps --------------------------------------------------------------------------------
@single_blas_thread
def unit_selectivity(
    recording: Recording,
    area: str = "HM",
    conditions: Sequence[str] | None = None,
    labels: Sequence[str] = LABELS,
) -> pd.DataFrame:
    """Preferred label, preference index and eta-squared of every unit, per condition.

    Parameters
    ----------
    recording
        A recording holding the area's responses in ``conditions`` and the ``null``
        condition (the baseline); performance conditions also need ``motor.output``.
    area
        ``'HM'`` (activations) or ``'SOM'`` (graded activation ``-distance``).
    conditions
        Default: HM observation, vision only and execution; SOM observation and execution.
    labels
        ``'behaviour'`` and/or ``'action'``.

    Returns
    -------
    pandas.DataFrame
        One row per (unit, condition, label): ``seed, area, unit, row, col, condition, label,
        preferred, preference_index, response, eta_squared, F, p_value, q_value, df_between,
        df_within, n``. The ANOVA runs on trial means, not on steps (the steps of one
        episode are autocorrelated, so a step-level F test would count them as independent
        replicates): behaviour over the episodes (each episode's mean response; an episode
        is one behaviour), action over the (episode, action) cells (each episode's mean
        response while it shows or produces that action; :func:`episode_label_means`).
        ``n`` is the number of those means. ``response`` is the preferred label's
        baseline-subtracted mean (of those means); ``q_value`` the Benjamini-Hochberg q over
        the area's units within (condition, label).
    """
    _check_recording(recording)
    check_choice(area, "area", AREAS)
    conditions = list(DEFAULT_CONDITIONS[area] if conditions is None else conditions)
    if not conditions:
        raise ValueError(f"no condition given; expected some of {tuple(RESPONSE_SIGNALS[area])}")
    labels = list(labels)
    if not labels:
        raise ValueError(f"no label given; expected some of {LABELS}")
    for label in labels:
        check_choice(label, "label", LABELS)
    base = baseline(recording, area)
    ep_index, _, ep_behaviour = episode_index(recording)
    n_episodes = ep_behaviour.size
    parts = []
    for condition in conditions:
        X = responses(recording, area, condition)
        if X.shape[1] != base.size:
            raise ValueError(
                f"{area} responses in {condition!r} have {X.shape[1]} units, the baseline "
                f"{base.size}"
            )
        unit, row, col = sheet_position(recording, area, X.shape[1])
        for label in labels:
            levels = label_levels(label)
            if label == "behaviour":
                data = trial_means(X, ep_index, n_episodes)
                codes = _codes(ep_behaviour, levels)
            else:
                step_codes = _codes(step_labels(recording, condition, label), levels)
                data, codes = episode_label_means(X, ep_index, step_codes, len(levels))
            res = anova_by_label(data, codes, len(levels))
            pref, index, r_pref = preference(res["means"], base, res["counts"])
            parts.append(
                pd.DataFrame(
                    {
                        "seed": np.int32(recording.seed),
                        "area": area,
                        "unit": unit.astype(np.int32),
                        "row": row.astype(np.int16),
                        "col": col.astype(np.int16),
                        "condition": condition,
                        "label": label,
                        "preferred": np.asarray(levels, dtype=object)[pref],
                        "preference_index": index,
                        "response": r_pref,
                        "eta_squared": res["eta_squared"],
                        "F": res["F"],
                        "p_value": res["p_value"],
                        "q_value": _bh(res["p_value"]),
                        "df_between": np.int32(res["df_between"]),
                        "df_within": np.int32(res["df_within"]),
                        "n": np.int32(len(data)),
                    }
                )
            )
    return pd.concat(parts, ignore_index=True)
