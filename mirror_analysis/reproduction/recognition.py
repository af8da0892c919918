"""Recognition with the language omitted: the word a model recognises in each step, and how well.

Per step the recognised word (:func:`recognition_steps`), the accuracy per behaviour
(:func:`recognition_accuracy`), the confusion matrix (:func:`confusion`, wide
:func:`confusion_wide`) and the accuracy as a function of the step within a behaviour
(:func:`accuracy_by_step`, positions :func:`behaviour_step`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from mirror_analysis._validation import check_table
from mirror_analysis.model.encoding import ACTIONS, WORDS, encode_motor
from mirror_analysis.reproduction.states import (
    STATE_COLUMNS,
    _check_values,
    _codes_of,
    _vision_codes,
)


def recognition_steps(model: Any, demonstrations: pd.DataFrame) -> pd.DataFrame:
    """Recognise every step of demonstrations with the language omitted.

    Returns
    -------
    pandas.DataFrame
        One row per step: ``episode, step, behaviour, action, recognised, correct,
        som_winner`` (``-1`` for models without a winning unit, e.g. the one-step HM) and
        the distance of the top-down language activation to each word, ``d_go, d_pick,
        d_lift``.
    """
    cols = ["episode", "step", "behaviour", *STATE_COLUMNS, "action"]
    demonstrations = check_table(demonstrations, cols, "demonstrations")
    _check_values(demonstrations["behaviour"], "behaviour", WORDS)
    _check_values(demonstrations["action"], "action", ACTIONS)
    codes = _codes_of(model)
    vision = _vision_codes(model, demonstrations)
    motor = encode_motor(list(demonstrations["action"].astype(str)), codes)
    rec = model.recognise(vision, motor)
    word = np.asarray(rec.word, dtype=object).astype(str)
    winner = getattr(rec, "som_winner", None)
    out = pd.DataFrame(
        {
            "episode": demonstrations["episode"].to_numpy(),
            "step": demonstrations["step"].to_numpy(),
            "behaviour": demonstrations["behaviour"].astype(str).to_numpy(),
            "action": demonstrations["action"].astype(str).to_numpy(),
            "recognised": word,
            "correct": word == demonstrations["behaviour"].astype(str).to_numpy(),
            "som_winner": (
                np.full(len(word), -1, dtype=np.int64)
                if winner is None
                else np.asarray(winner, dtype=np.int64)
            ),
        }
    )
    distance = np.atleast_2d(np.asarray(rec.word_distance, dtype=np.float64))
    for k, w in enumerate(WORDS):
        out[f"d_{w}"] = distance[:, k]
    return out


def recognition_accuracy(steps: pd.DataFrame, *, overall: bool = True) -> pd.DataFrame:
    """Accuracy per behaviour: ``behaviour, n, correct, accuracy`` (plus ``'all'`` if asked)."""
    steps = check_table(steps, ["behaviour", "correct"], "steps")
    _check_values(steps["behaviour"], "behaviour", WORDS)
    grouped = steps.groupby("behaviour")["correct"]
    out = pd.DataFrame({"n": grouped.size(), "correct": grouped.sum().astype(int)})
    out = out.reindex([w for w in WORDS if w in out.index]).rename_axis("behaviour")
    out = out.reset_index()
    if overall:
        total = pd.DataFrame(
            {"behaviour": ["all"], "n": [len(steps)], "correct": [int(steps["correct"].sum())]}
        )
        out = pd.concat([out, total], ignore_index=True)
    out["accuracy"] = out["correct"] / out["n"]
    return out


def confusion(steps: pd.DataFrame) -> pd.DataFrame:
    """Long-form confusion matrix: ``behaviour, recognised, count, fraction``.

    ``fraction`` is the share of the behaviour's steps recognised as each word (each
    behaviour's fractions sum to 1). All ``WORDS`` x ``WORDS`` pairs of the behaviours
    present appear, zero counts included.
    """
    steps = check_table(steps, ["behaviour", "recognised"], "steps")
    _check_values(steps["behaviour"], "behaviour", WORDS)
    _check_values(steps["recognised"], "recognised", WORDS)
    table = pd.crosstab(steps["behaviour"], steps["recognised"])
    present = [w for w in WORDS if w in table.index]
    table = table.reindex(index=present, columns=list(WORDS), fill_value=0)
    long = table.stack().rename("count").reset_index()
    long.columns = ["behaviour", "recognised", "count"]
    long["count"] = long["count"].astype(int)
    totals = long.groupby("behaviour")["count"].transform("sum")
    long["fraction"] = long["count"] / totals
    return long


def confusion_wide(conf: pd.DataFrame, value: str = "fraction") -> pd.DataFrame:
    """The confusion matrix as a behaviour x recognised table of ``value`` (mean over rows)."""
    conf = check_table(conf, ["behaviour", "recognised", value], "confusion")
    wide = conf.pivot_table(index="behaviour", columns="recognised", values=value, aggfunc="mean")
    rows = [w for w in WORDS if w in wide.index]
    return wide.reindex(index=rows, columns=list(WORDS)).fillna(0.0)


def behaviour_step(steps: pd.DataFrame) -> np.ndarray:
    """The position (0, 1, ...) of each row within its run of one behaviour in one episode.

    Rows are ordered by ``episode, step``; a run is a maximal stretch of consecutive rows
    with the same episode and behaviour, so this works whether an episode is one behaviour
    or a whole go -> pick -> lift loop.
    """
    steps = check_table(steps, ["episode", "step", "behaviour"], "steps")
    order = np.lexsort((steps["step"].to_numpy(), steps["episode"].to_numpy()))
    ep = steps["episode"].to_numpy()[order]
    beh = steps["behaviour"].astype(str).to_numpy()[order]
    new_run = np.r_[True, (ep[1:] != ep[:-1]) | (beh[1:] != beh[:-1])]
    run = np.cumsum(new_run) - 1
    starts = np.flatnonzero(new_run)
    position = np.arange(len(order)) - starts[run]
    out = np.empty(len(order), dtype=np.int64)
    out[order] = position
    return out


def accuracy_by_step(steps: pd.DataFrame, max_step: int | None = None) -> pd.DataFrame:
    """Recognition accuracy as a function of the step within the behaviour.

    Returns ``behaviour, step_in_behaviour, n, accuracy``; steps beyond ``max_step`` are
    dropped (not pooled).
    """
    steps = check_table(steps, ["episode", "step", "behaviour", "correct"], "steps")
    if max_step is not None and (
        isinstance(max_step, bool) or not isinstance(max_step, (int, np.integer)) or max_step < 0
    ):
        raise ValueError(f"max_step must be a non-negative integer or None, got {max_step!r}")
    frame = steps.assign(step_in_behaviour=behaviour_step(steps))
    if max_step is not None:
        frame = frame[frame["step_in_behaviour"] <= max_step]
    grouped = frame.groupby(["behaviour", "step_in_behaviour"])["correct"]
    out = pd.DataFrame({"n": grouped.size(), "accuracy": grouped.mean()}).reset_index()
    rank = out["behaviour"].map({w: k for k, w in enumerate(WORDS)})
    out = out.assign(_rank=rank).sort_values(["_rank", "step_in_behaviour"], kind="stable")
    return out.drop(columns="_rank").reset_index(drop=True)
