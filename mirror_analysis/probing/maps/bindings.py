"""The SOM's (F6) behaviour-specific bindings, read from its winners.

- :func:`som_preferences`: the usual SOM labelling by winner hits (a unit's wins per label),
  with the purity of each unit's wins.
- :func:`behaviour_purity_test` and :func:`action_topography`: the quantities of the paper's
  statements that SOM units establish different behaviour-specific bindings and that their
  motor fields change gradually along the sheet (Fig. 4b), each against a permutation null
  (one seed; the test over seeds is the claims registry's, :mod:`mirror_analysis.stats.claims`).

Labels are those of :mod:`mirror_analysis.probing.responses` (actions: the teacher's in the
recognition conditions, the produced ones in the performance conditions).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from mirror_analysis._validation import check_choice, check_int, check_rng, check_table
from mirror_analysis.model.encoding import WORDS
from mirror_analysis.probing.probes import CONDITIONS, Recording
from mirror_analysis.probing.responses import (
    _array,
    _check_recording,
    _codes,
    episode_index,
    label_levels,
    sheet_position,
    step_labels,
)


# -- winner hits ---------------------------------------------------------------------------
def _winners(recording: Recording, condition: str) -> np.ndarray:
    return _array(recording, condition, "SOM.winner")[:, 0].astype(np.int64)


def _n_som_units(recording: Recording) -> int:
    for (_, signal), arr in recording.arrays.items():
        if signal == "SOM.distance":
            return arr.shape[1]
    rows, cols = recording.shapes.get("SOM.distance", (0, 0))
    if rows * cols == 0:
        raise ValueError("the recording holds no SOM.distance, so the SOM's size is unknown")
    return rows * cols


def win_counts(winners: np.ndarray, codes: np.ndarray, n_units: int, n_levels: int) -> np.ndarray:
    """Wins of every unit per label ``(n_units, n_levels)``."""
    flat = np.bincount(winners * n_levels + codes, minlength=n_units * n_levels)
    return flat.reshape(n_units, n_levels)


def _hit_labelling(counts: np.ndarray, levels: Sequence[str]) -> dict[str, np.ndarray]:
    total = counts.sum(axis=1)
    used = total > 0
    pref = np.argmax(counts, axis=1)
    n_pref = counts[np.arange(len(counts)), pref]
    others = (total - n_pref) / max(len(levels) - 1, 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        purity = np.where(used, n_pref / np.where(used, total, 1), np.nan)
        index = np.where(used, (n_pref - others) / np.where(used, n_pref + others, 1), np.nan)
    preferred = np.where(used, np.asarray(levels, dtype=object)[pref], None)
    return {"preferred": preferred, "purity": purity, "index": index}


def som_preferences(recording: Recording, condition: str = "execution") -> pd.DataFrame:
    """The usual SOM labelling: each unit's wins per behaviour and per action.

    Parameters
    ----------
    recording
        A recording holding ``SOM.winner`` in ``condition`` (and ``motor.output`` if it is a
        performance condition).
    condition
        Any recorded condition (default ``'execution'``).

    Returns
    -------
    pandas.DataFrame
        One row per SOM unit: ``seed, unit, row, col, condition, n_wins, wins_<word>...,
        preferred_behaviour, behaviour_purity, behaviour_index, wins_<action>...,
        preferred_action, action_purity, action_index``. The preferred label is the one with
        the most wins (first in WORDS/ACTIONS order on ties); purity is the fraction of the
        unit's wins from it; the index is ``(n_pref - mean n_others) / (n_pref + mean
        n_others)``. Units that never win have no preferred label and NaN purity.
    """
    _check_recording(recording)
    check_choice(condition, "condition", CONDITIONS)
    winners = _winners(recording, condition)
    n_units = _n_som_units(recording)
    unit, row, col = sheet_position(recording, "SOM", n_units)
    out = pd.DataFrame(
        {
            "seed": np.int32(recording.seed),
            "unit": unit.astype(np.int32),
            "row": row.astype(np.int16),
            "col": col.astype(np.int16),
            "condition": condition,
            "n_wins": np.bincount(winners, minlength=n_units).astype(np.int32),
        }
    )
    for label, name in (("behaviour", "behaviour"), ("action", "action")):
        levels = label_levels(label)
        counts = win_counts(
            winners, _codes(step_labels(recording, condition, label), levels), n_units, len(levels)
        )
        for i, level in enumerate(levels):
            out[f"wins_{level}"] = counts[:, i].astype(np.int32)
        lab = _hit_labelling(counts, levels)
        out[f"preferred_{name}"] = lab["preferred"]
        out[f"{name}_purity"] = lab["purity"]
        out[f"{name}_index"] = lab["index"]
    return out


# -- the SOM statements, one seed against a permutation null ---------------------------
def _permutation_summary(observed: float, null: np.ndarray) -> dict[str, float]:
    sd = float(null.std(ddof=1)) if null.size > 1 else float("nan")
    return {
        "observed": float(observed),
        "null_mean": float(null.mean()),
        "null_sd": sd,
        "null_q95": float(np.quantile(null, 0.95)),
        "p_value": float((1 + np.sum(null >= observed - 1e-12)) / (1 + null.size)),
        "z": float((observed - null.mean()) / sd) if sd > 0 else float("nan"),
        "n_permutations": int(null.size),
    }


def behaviour_purity_test(
    recording: Recording,
    condition: str = "execution",
    *,
    n_permutations: int = 1000,
    rng: np.random.Generator,
) -> pd.DataFrame:
    """Are SOM units behaviour-selective? Mean behaviour purity of the used units vs a null.

    The null permutes the behaviour labels between episodes (trials), keeping every episode's
    steps together: a unit that wins only within one episode is pure under the null too, so
    only pooling wins across the episodes of one behaviour counts as selectivity.

    Returns
    -------
    pandas.DataFrame
        One row: ``seed, condition, n_used_units, observed, null_mean, null_sd, null_q95,
        p_value, z, n_permutations``; ``p = (1 + #{null >= observed}) / (1 + n_permutations)``.
    """
    _check_recording(recording)
    check_int(n_permutations, "n_permutations")
    check_rng(rng)
    winners = _winners(recording, condition)
    n_units, L = _n_som_units(recording), len(WORDS)
    ep_index, _, ep_behaviour = episode_index(recording)
    ep_codes = _codes(ep_behaviour, WORDS)
    counts = win_counts(winners, ep_codes[ep_index], n_units, L)
    used = counts.sum(axis=1) > 0
    observed = float(np.mean(counts[used].max(axis=1) / counts[used].sum(axis=1)))
    null = np.empty(n_permutations)
    block = max(1, 2_000_000 // max(len(winners), 1))
    for start in range(0, n_permutations, block):
        m = min(block, n_permutations - start)
        perm = rng.permuted(np.tile(ep_codes, (m, 1)), axis=1)[:, ep_index]
        flat = (np.arange(m)[:, None] * n_units + winners[None, :]) * L + perm
        c = np.bincount(flat.ravel(), minlength=m * n_units * L).reshape(m, n_units, L)
        c = c[:, used]
        null[start : start + m] = (c.max(axis=2) / c.sum(axis=2)).mean(axis=1)
    row = {"seed": recording.seed, "condition": condition, "n_used_units": int(used.sum())}
    row.update(_permutation_summary(observed, null))
    return pd.DataFrame([row])


def neighbour_pairs(row: np.ndarray, col: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs ``(i, j)``, ``i < j``, of units that are grid neighbours (8-neighbourhood)."""
    row, col = np.asarray(row), np.asarray(col)
    cheb = np.maximum(np.abs(row[:, None] - row[None, :]), np.abs(col[:, None] - col[None, :]))
    i, j = np.nonzero(np.triu(cheb == 1, k=1))
    return i, j


def action_topography(
    preferences: pd.DataFrame,
    *,
    label: str = "preferred_action",
    stratify: str | None = "preferred_behaviour",
    n_permutations: int = 1000,
    rng: np.random.Generator,
) -> pd.DataFrame:
    """Do neighbouring SOM units share their preferred action more often than chance?

    Neighbour agreement (a join-count statistic): among pairs of labelled grid neighbours
    (8-neighbourhood), the fraction with the same ``label``. The null permutes the labels
    among the labelled units, within strata of ``stratify`` (default: units of the same
    preferred behaviour, so the behaviour partition of the map alone cannot create
    agreement); ``stratify=None`` permutes over the whole map.

    Parameters
    ----------
    preferences
        :func:`som_preferences` of one seed and condition.

    Returns
    -------
    pandas.DataFrame
        One row for all labelled units and one per preferred behaviour (pairs within it):
        ``seed, condition, units, n_units, n_pairs, observed, null_mean, null_sd, null_q95,
        p_value, z, n_permutations``. With fewer than two labelled units, one row ``'all'``
        whose statistics are NaN.
    """
    need = ["seed", "condition", "row", "col", label] + ([stratify] if stratify else [])
    check_table(preferences, need, "preferences")
    if preferences["seed"].nunique() != 1 or preferences["condition"].nunique() != 1:
        raise ValueError("preferences must hold one seed and one condition")
    check_int(n_permutations, "n_permutations")
    check_rng(rng)
    rows = preferences[preferences[label].notna()].reset_index(drop=True)
    seed, condition = int(preferences["seed"].iloc[0]), str(preferences["condition"].iloc[0])
    if len(rows) < 2:  # a map that uses one unit has no topography to measure
        nan = float("nan")
        return pd.DataFrame(
            [
                {
                    "seed": seed,
                    "condition": condition,
                    "units": "all",
                    "n_units": len(rows),
                    "n_pairs": 0,
                    **dict.fromkeys(("observed", "null_mean", "null_sd", "null_q95"), nan),
                    "p_value": nan,
                    "z": nan,
                    "n_permutations": n_permutations,
                }
            ]
        )
    values = rows[label].astype(str).to_numpy()
    strata = rows[stratify].astype(str).to_numpy() if stratify else np.zeros(len(rows), dtype=str)
    i, j = neighbour_pairs(rows["row"].to_numpy(), rows["col"].to_numpy())
    perms = np.tile(np.arange(len(rows)), (n_permutations, 1))
    for s in np.unique(strata):
        idx = np.flatnonzero(strata == s)
        perms[:, idx] = idx[rng.permuted(np.tile(np.arange(idx.size), (n_permutations, 1)), axis=1)]
    permuted = values[perms]
    behaviour = (
        rows["preferred_behaviour"].astype(str).to_numpy()
        if ("preferred_behaviour" in rows)
        else np.full(len(rows), "all")
    )
    out = []
    for subset in ("all", *WORDS):
        keep = (
            np.ones(i.size, bool)
            if subset == "all"
            else ((behaviour[i] == subset) & (behaviour[j] == subset))
        )
        n_units = len(rows) if subset == "all" else int(np.sum(behaviour == subset))
        if not keep.any():
            continue
        ii, jj = i[keep], j[keep]
        observed = float(np.mean(values[ii] == values[jj]))
        null = np.mean(permuted[:, ii] == permuted[:, jj], axis=1)
        row = {
            "seed": seed,
            "condition": condition,
            "units": subset,
            "n_units": n_units,
            "n_pairs": int(keep.sum()),
        }
        row.update(_permutation_summary(observed, null))
        out.append(row)
    return pd.DataFrame(out)
