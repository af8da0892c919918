"""Failure mode 1 of the one-step architecture: its map needs separate units per word.

In the one-step SOM (:class:`~mirror_analysis.reproduction.onestep.OneStepSOM`) any unit must
"explain" all modalities, so inputs that differ only in the word need separate units:
:func:`units_per_word_situation` counts them, for the hierarchy's SOM too, from the situation of
each step (:func:`situation_labels`) and the unit that represents it (:func:`training_winners`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from mirror_analysis._validation import as_float_array, check_table
from mirror_analysis.model.config import CodeConfig
from mirror_analysis.model.demonstrations import TrainingCodes
from mirror_analysis.model.network import MirrorNetwork
from mirror_analysis.reproduction.onestep import OneStepSOM


def situation_labels(
    data: pd.DataFrame,
    bins: tuple[int, int, int] = (4, 4, 4),
    codes: CodeConfig | None = None,
) -> pd.Series:
    """A label per step: the teacher's vision cell and action, e.g. ``'x1-y3-p0:forward'``.

    The vision frame is cut into ``bins`` equal cells of x over ``CodeConfig.x_range``, y
    over ``y_range`` (of ``codes``, default :class:`CodeConfig`) and phi over ``(-pi, pi]``;
    the situation is the cell plus the teacher's
    action. Two steps with one situation but different words are what a winner-take-all map
    must represent twice.
    """
    check_table(data, ("vision_x", "vision_y", "vision_phi", "action"))
    if len(bins) != 3 or any(
        isinstance(b, bool) or not isinstance(b, (int, np.integer)) or b < 1 for b in bins
    ):
        raise ValueError(f"bins must be three positive integers, got {bins!r}")
    c = codes if codes is not None else CodeConfig()
    ranges = (c.x_range, c.y_range, (-np.pi, np.pi))
    cells = []
    for col, n, (low, high) in zip(
        ("vision_x", "vision_y", "vision_phi"), bins, ranges, strict=True
    ):
        v = as_float_array(data[col].to_numpy(), col)
        if col == "vision_phi":
            v = np.pi - (np.pi - v) % (2 * np.pi)
        cells.append(np.clip(((v - low) / (high - low) * n).astype(int), 0, n - 1))
    labels = [
        f"x{a}-y{b}-p{p}:{act}"
        for a, b, p, act in zip(*cells, data["action"].astype(str), strict=True)
    ]
    return pd.Series(labels, index=data.index, name="situation")


def _hierarchy_winners(net: MirrorNetwork, codes: TrainingCodes) -> np.ndarray:
    r = net.hm.infer(np.concatenate([codes.vision, codes.motor], axis=1))
    i = np.concatenate([codes.language.astype(r.dtype), r], axis=1)
    return np.argmin(net.som.distances(i), axis=1)


def training_winners(
    model: OneStepSOM | MirrorNetwork, data: pd.DataFrame, *, chunk_size: int = 4096
) -> np.ndarray:
    """The SOM unit that represents each fully presented step (word, vision and motor).

    One-step SOM: the winner of ``[word, vision, motor]``. Hierarchy: the SOM winner of
    ``[word, r]`` with ``r`` the HM response to ``[vision, motor]`` (its training input).
    Computed ``chunk_size`` steps at a time, so memory does not grow with the table (50,000
    steps at once took 1.1 GB for the hierarchy's activations and distances).
    """
    if isinstance(model, OneStepSOM):
        inputs = model.input_stream(data)

        def winners(steps: np.ndarray) -> np.ndarray:
            return model.winners(inputs(steps)[0])
    elif isinstance(model, MirrorNetwork):
        stream = model.code_stream(data)

        def winners(steps: np.ndarray) -> np.ndarray:
            return _hierarchy_winners(model, stream(steps))
    else:
        raise ValueError(f"model must be a OneStepSOM or a MirrorNetwork, got {type(model)!r}")
    n = len(data)
    parts = [winners(np.arange(a, min(a + chunk_size, n))) for a in range(0, n, chunk_size)]
    return np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64)


def units_per_word_situation(
    model_som: OneStepSOM,
    data: pd.DataFrame,
    *,
    hierarchy: MirrorNetwork | None = None,
    bins: tuple[int, int, int] = (4, 4, 4),
) -> pd.DataFrame:
    """Count the winning units per (word, situation) and the units shared between words.

    Parameters
    ----------
    model_som
        A trained one-step SOM.
    data
        Demonstration steps (the table of :meth:`MirrorNetwork.fit`).
    hierarchy
        Optionally a trained hierarchy: the same counts for its SOM area, for comparison.
    bins
        Vision-cell grid of :func:`situation_labels`.

    Returns
    -------
    pandas.DataFrame
        One row per model (``model`` = ``'one-step SOM'`` / ``'hierarchy SOM'``):
        ``n_units`` on the map, ``units_used`` (distinct winners), ``pairs`` (distinct
        word-situation pairs), ``units_per_pair`` (mean distinct winners per pair),
        ``shared_units`` (units winning for more than one word), ``shared_fraction``
        (shared / used), ``multiword_situations`` (situations observed with >= 2 words)
        and ``separate_fraction`` (share of those where the words' winner sets are
        disjoint: the situation is represented once per word).
    """
    labels = situation_labels(data, bins, model_som.config.codes)
    models: list[tuple[str, Any, int]] = [("one-step SOM", model_som, model_som.som.n_units)]
    if hierarchy is not None:
        models.append(("hierarchy SOM", hierarchy, hierarchy.som.n_units))
    rows = [_unit_counts(name, training_winners(m, data), data, labels, n) for name, m, n in models]
    return pd.DataFrame(rows)


def _unit_counts(
    name: str, winners: np.ndarray, data: pd.DataFrame, labels: pd.Series, n_units: int
) -> dict[str, Any]:
    frame = pd.DataFrame(
        {
            "word": data["behaviour"].astype(str).to_numpy(),
            "situation": labels.to_numpy(),
            "unit": winners,
        }
    )
    per_pair = frame.groupby(["word", "situation"])["unit"].nunique()
    words_per_unit = frame.groupby("unit")["word"].nunique()
    shared = int((words_per_unit > 1).sum())
    separate, multi = 0, 0
    for _, group in frame.groupby("situation"):
        sets = [set(g["unit"]) for _, g in group.groupby("word")]
        if len(sets) < 2:
            continue
        multi += 1
        union = set().union(*sets)
        separate += int(sum(len(s) for s in sets) == len(union))
    return {
        "model": name,
        "n_units": int(n_units),
        "units_used": len(words_per_unit),
        "pairs": len(per_pair),
        "units_per_pair": float(per_pair.mean()),
        "shared_units": shared,
        "shared_fraction": shared / len(words_per_unit),
        "multiword_situations": multi,
        "separate_fraction": separate / multi if multi else float("nan"),
    }
