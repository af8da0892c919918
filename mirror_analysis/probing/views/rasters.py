"""Unit x step heatmaps of a recording ("the raster of a rate model").

:func:`unit_raster`: chosen units, sorted by their preferred behaviour or action in a stated
condition (grouped by class when classes are given); :func:`class_raster`: the class
populations' mean activity; :func:`typical_episodes`: the episodes of typical length to show.
Every value is an activation (or a distance), never a count.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from mirror_analysis._validation import as_units, check_int
from mirror_analysis.model.encoding import WORDS
from mirror_analysis.probing.probes import Recording
from mirror_analysis.probing.responses import label_levels, responses, step_labels
from mirror_analysis.probing.units.classes import CLASSES
from mirror_analysis.probing.units.modulation import label_tuning
from mirror_analysis.probing.views.frames import (
    _frame,
    _groups,
    _head,
    _labels,
    _structure,
    unit_class_labels,
)


def _chosen_rows(
    order: np.ndarray, e: np.ndarray, episodes: Sequence[Any] | None, max_steps: int | None
) -> np.ndarray:
    """Trial rows of a raster, sorted by episode and step: those of ``episodes`` (all if
    None), at most the first ``max_steps`` of each episode."""
    first = np.r_[0, 1 + np.flatnonzero(e[1:] != e[:-1])]
    rank = np.arange(len(e)) - np.repeat(first, np.diff(np.r_[first, len(e)]))
    keep = np.ones(len(e), dtype=bool)
    if episodes is not None:
        wanted = np.asarray(list(episodes))
        unknown = sorted(set(wanted.tolist()) - set(e.tolist()))
        if wanted.size == 0 or unknown:
            raise ValueError(
                f"episodes {unknown or '[]'} are not in the recording; expected some of "
                f"{sorted(set(e.tolist()))[:10]}..."
            )
        keep &= np.isin(e, wanted)
    if max_steps is not None:
        keep &= rank < check_int(max_steps, "max_steps")
    return order[keep]


def _raster(
    recording: Recording,
    area: str,
    condition: str,
    per_row: dict[str, Any],
    rows: np.ndarray,
    values: np.ndarray,
) -> pd.DataFrame:
    """The long form of a heatmap ``values`` ``(steps, raster rows)`` over the trial
    ``rows``: ``per_row`` columns (one value per raster row, or a scalar), then ``order``
    (the raster row), ``t`` (the column), the step's ``episode, step, behaviour`` and
    ``value``."""
    n_t, n_r = values.shape
    trials = recording.trials
    head = {
        k: v
        if isinstance(v, str)
        else (_labels(v, repeat=n_t) if v.dtype == object else np.repeat(v, n_t))
        for k, v in per_row.items()
    }
    return _frame(
        {
            **_head(recording, area, condition),
            **head,
            "order": np.repeat(np.arange(n_r), n_t),
            "t": np.tile(np.arange(n_t), n_r),
            "episode": np.tile(trials["episode"].to_numpy()[rows], n_r),
            "step": np.tile(trials["step"].to_numpy()[rows], n_r),
            "behaviour": _labels(trials["behaviour"].astype(str).to_numpy()[rows], tile=n_r),
            "value": values.T.ravel(),
        },
        n_t * n_r,
    )


def typical_episodes(recording: Recording, per_behaviour: int = 1) -> np.ndarray:
    """Per behaviour, the ``per_behaviour`` episodes whose length is nearest that
    behaviour's median episode length (ties: the lower episode id), for rasters of
    typical trials. Returns the episode ids, behaviours in :data:`WORDS` order."""
    k = check_int(per_behaviour, "per_behaviour")
    _structure(recording)
    trials = recording.trials
    sizes = trials.groupby("episode", sort=True).size()
    first = trials.groupby("episode", sort=True)["behaviour"].first().astype(str)
    chosen = []
    for b in WORDS:
        lengths = sizes[first == b]
        if lengths.empty:
            continue
        gap = (lengths - lengths.median()).abs()
        ranked = sorted(zip(gap.to_numpy(), lengths.index.tolist(), strict=True))
        chosen.extend(ep for _, ep in ranked[:k])
    return np.asarray(chosen)


def unit_raster(
    recording: Recording,
    condition: str = "execution",
    *,
    units: Sequence[int] | np.ndarray | None = None,
    classes: pd.DataFrame | None = None,
    episodes: Sequence[Any] | None = None,
    max_steps: int | None = None,
    area: str = "HM",
    sort_by: str = "behaviour",
    preference: str = "execution",
) -> pd.DataFrame:
    """A unit x step heatmap of one condition: chosen units, sorted by preference.

    Parameters
    ----------
    recording
        A recording holding the area's response in ``condition`` and in ``preference``.
    condition
        The condition shown.
    units
        Flat unit indices (default: every unit, or every unit ``classes`` names).
    classes
        A :func:`~mirror_analysis.probing.units.classes.classify_units` frame (HM only): rows are
        grouped by class first (in :data:`~mirror_analysis.probing.units.classes.CLASSES` order).
    episodes
        Episode ids shown (default: all), in episode order.
    max_steps
        At most this many steps of each episode (its first ones).
    sort_by
        ``'behaviour'`` or ``'action'``: the label a unit's preference is taken over.
    preference
        The condition that defines the preference (default execution): the label of the
        largest mean response over all steps of the recording in that condition (actions:
        the teacher's in a recognition condition, the produced ones in a performance
        condition, as :func:`mirror_analysis.probing.responses.step_labels`).

    Returns
    -------
    pandas.DataFrame
        ``seed, area, signal, condition, unit, cls, preferred, sort_by, preference, order``
        (the unit's row, 0 at the top: class, then preferred label in canonical order, then
        the larger preferred response first), ``t`` (the step's column), ``episode, step,
        behaviour, value``.
    """
    order, e, _ = _structure(recording)
    X = responses(recording, area, condition)
    P = responses(recording, area, preference)
    n_units = X.shape[1]
    labels = None
    if classes is not None:
        if area != "HM":
            raise ValueError(f"unit classes are classes of HM units; got area {area!r}")
        labels = unit_class_labels(classes, n_units, recording.seed)
    if units is None:
        chosen = np.arange(n_units) if labels is None else np.flatnonzero(pd.notna(labels))
    else:
        chosen = as_units(units, n_units, allow_empty=False)
    levels = label_levels(sort_by)
    tuning = label_tuning(P[:, chosen], step_labels(recording, preference, sort_by), levels)
    filled = np.where(np.isnan(tuning), -np.inf, tuning)
    preferred = np.argmax(filled, axis=0)
    peak = filled[preferred, np.arange(chosen.size)]
    cls = np.full(chosen.size, None, dtype=object) if labels is None else labels[chosen]
    rank = np.array([CLASSES.index(c) if c in CLASSES else len(CLASSES) for c in cls])
    sort = np.lexsort((-peak, preferred, rank))
    rows = _chosen_rows(order, e, episodes, max_steps)
    shown = chosen[sort]
    per_unit = {
        "unit": shown,
        "cls": cls[sort],
        "preferred": np.asarray(levels, dtype=object)[preferred[sort]],
        "sort_by": sort_by,
        "preference": preference,
    }
    return _raster(recording, area, condition, per_unit, rows, X[np.ix_(rows, shown)])


def class_raster(
    recording: Recording,
    classes: pd.DataFrame,
    condition: str = "execution",
    *,
    episodes: Sequence[Any] | None = None,
    max_steps: int | None = None,
) -> pd.DataFrame:
    """A class x step heatmap: each HM class population's mean activity at every step.

    Rows are :data:`~mirror_analysis.probing.views.frames.ALL` (every unit) and each class
    present, in :data:`~mirror_analysis.probing.units.classes.CLASSES` order (``order``);
    ``episodes`` and ``max_steps`` as :func:`unit_raster`.

    Returns
    -------
    pandas.DataFrame
        ``seed, area, signal, condition, cls, n_units, order, t, episode, step, behaviour,
        value``.
    """
    order, e, _ = _structure(recording)
    X = responses(recording, "HM", condition)
    names, average, sizes = _groups(recording, classes, X.shape[1], "HM")
    rows = _chosen_rows(order, e, episodes, max_steps)
    per_class = {"cls": np.asarray(names, dtype=object), "n_units": sizes}
    return _raster(recording, "HM", condition, per_class, rows, X[rows] @ average)
