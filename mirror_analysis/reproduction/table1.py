"""Table 1 of the paper (section 3; docs/reproduce.md): how often the student errs, and where.

Per behaviour, how often the student's action differs from the teacher's in the same state,
and which motor unit fails most, '-' (the teacher's unit wrongly inactive) or '+' (the
student's unit wrongly active): the protocol on states the caller sampled
(:func:`table1_protocol`, test states drawn from demonstrations by
:func:`states_from_demonstrations`), the counts (:func:`table1_counts`, long form
:func:`table1_long`, the most failing unit over seeds :func:`mean_worst_unit`), the table as
Markdown beside the paper's (:func:`format_table1`) and the paper's figures
(:data:`PAPER_TABLE1`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from mirror_analysis._validation import check_table
from mirror_analysis.model.encoding import ACTIONS, WORDS
from mirror_analysis.reproduction.states import (
    STATE_COLUMNS,
    _check_values,
    _extra,
    _vision_codes,
)

#: The paper's Table 1: behaviour -> (errors in 1000 steps, most failing unit, sign, count).
PAPER_TABLE1: dict[str, tuple[int, str, str, int]] = {
    "go": (242, "forward", "-", 205),
    "pick": (538, "right", "-", 218),
    "lift": (62, "backward", "+", 48),
}
SIGNS = ("-", "+")


def table1_long(data: pd.DataFrame, by: Sequence[str] | None = None) -> pd.DataFrame:
    """Per behaviour (and ``by`` groups, e.g. ``['seed']``), the '-' and '+' count of every unit.

    Parameters
    ----------
    data
        One row per performance step with columns ``behaviour, teacher_action,
        student_action`` (plus the ``by`` columns).
    by
        Extra grouping columns placed before ``behaviour``.

    Returns
    -------
    pandas.DataFrame
        Columns ``by + [behaviour, unit, sign, count]``: ``'-'`` counts steps where the
        teacher used ``unit`` and the student did not; ``'+'`` steps where the student used
        ``unit`` and the teacher did not. Every (behaviour, unit, sign) appears, zeros too.
    """
    extra = _extra(by)
    data = check_table(data, [*extra, "behaviour", "teacher_action", "student_action"], "data")
    _check_values(data["behaviour"], "behaviour", WORDS)
    _check_values(data["teacher_action"], "teacher_action", ACTIONS)
    _check_values(data["student_action"], "student_action", ACTIONS)
    teacher = data["teacher_action"].astype(str).to_numpy()
    student = data["student_action"].astype(str).to_numpy()
    wrong = teacher != student
    flags = {}
    for unit in ACTIONS:
        flags[(unit, "-")] = wrong & (teacher == unit)
        flags[(unit, "+")] = wrong & (student == unit)
    rows = []
    keys = [*extra, "behaviour"]
    for key, index in data.groupby(keys, sort=True).indices.items():
        key = key if isinstance(key, tuple) else (key,)
        for unit in ACTIONS:
            for sign in SIGNS:
                rows.append((*key, unit, sign, int(flags[(unit, sign)][index].sum())))
    out = pd.DataFrame(rows, columns=[*keys, "unit", "sign", "count"])
    return _order_behaviours(out, extra)


def _order_behaviours(frame: pd.DataFrame, extra: list[str]) -> pd.DataFrame:
    order = {w: k for k, w in enumerate(WORDS)}
    rank = frame["behaviour"].map(order)
    frame = frame.assign(_rank=rank).sort_values([*extra, "_rank"], kind="stable")
    return frame.drop(columns="_rank").reset_index(drop=True)


def table1_counts(data: pd.DataFrame, by: Sequence[str] | None = None) -> pd.DataFrame:
    """Table 1 of the paper: errors per behaviour and the most failing motor unit.

    Parameters
    ----------
    data
        One row per performance step: ``behaviour, teacher_action, student_action``.
    by
        Extra grouping columns (e.g. ``['seed']``).

    Returns
    -------
    pandas.DataFrame
        One row per behaviour (in ``WORDS`` order) with ``steps``, ``errors`` (student !=
        teacher), ``error_rate``, ``minus_<unit>`` and ``plus_<unit>`` for every unit of
        ``ACTIONS`` and ``worst_unit``, ``worst_sign``, ``worst_count``: the largest of the
        eight counts. Ties go to the first unit in ``ACTIONS`` order, '-' before '+'. With
        no errors ``worst_unit`` and ``worst_sign`` are missing (``None``) and ``worst_count`` 0.
        Every error adds one '-' (teacher's unit) and one '+' (student's unit), so the
        '-' counts and the '+' counts each sum to ``errors``.
    """
    extra = _extra(by)
    long = table1_long(data, by)
    keys = [*extra, "behaviour"]
    steps = data.groupby(keys, sort=True).size().rename("steps")
    errors = (
        (data["teacher_action"].astype(str) != data["student_action"].astype(str))
        .groupby([data[k] for k in keys], sort=True)
        .sum()
        .rename("errors")
    )
    rows = []
    for key, group in long.groupby(keys, sort=False):
        key = key if isinstance(key, tuple) else (key,)
        counts = {(u, s): int(c) for u, s, c in group[["unit", "sign", "count"]].itertuples(False)}
        row: dict[str, Any] = dict(zip(keys, key, strict=True))
        row["steps"] = int(steps.loc[key if len(key) > 1 else key[0]])
        row["errors"] = int(errors.loc[key if len(key) > 1 else key[0]])
        row["error_rate"] = row["errors"] / row["steps"]
        for unit in ACTIONS:
            row[f"minus_{unit}"] = counts[(unit, "-")]
            row[f"plus_{unit}"] = counts[(unit, "+")]
        worst = _worst(counts)
        row.update(worst, worst_count=int(worst["worst_count"]))
        rows.append(row)
    return pd.DataFrame(rows)


def _worst(counts: Mapping[tuple[str, str], float]) -> dict[str, Any]:
    best_unit, best_sign, best = None, None, 0
    for unit in ACTIONS:
        for sign in SIGNS:
            if counts[(unit, sign)] > best:
                best_unit, best_sign, best = unit, sign, counts[(unit, sign)]
    return {"worst_unit": best_unit, "worst_sign": best_sign, "worst_count": best}


def count_column(unit: str, sign: str) -> str:
    """The :func:`table1_counts` column of ``unit``'s ``sign`` errors: ``minus_<unit>`` or
    ``plus_<unit>``."""
    return f"{'minus' if sign == '-' else 'plus'}_{unit}"


def mean_worst_unit(rows: pd.DataFrame) -> dict[str, Any]:
    """The most failing unit over several :func:`table1_counts` rows (e.g. seeds): the unit
    and sign with the largest mean count, ``worst_count`` that mean (ties as in
    :func:`table1_counts`; no errors: ``None``, ``None``, 0)."""
    means = {(u, s): float(rows[count_column(u, s)].mean()) for u in ACTIONS for s in SIGNS}
    return _worst(means)


def _cell(errors: float, unit: str | None, sign: str | None, count: float) -> str:
    err = f"{errors:.0f}" if float(errors).is_integer() else f"{errors:.1f}"
    if unit is None:
        return err
    cnt = f"{count:.0f}" if float(count).is_integer() else f"{count:.1f}"
    return f"{err} ({unit}, {sign}{cnt})"


def format_table1(
    counts: pd.DataFrame,
    paper: Mapping[str, tuple[int, str, str, int]] = PAPER_TABLE1,
) -> str:
    """Table 1 as Markdown, this model's figures beside the paper's.

    ``counts`` is :func:`table1_counts` output. With several rows per behaviour (seeds),
    the cell shows the mean errors, the most failing unit over the rows
    (:func:`mean_worst_unit`: the largest mean count) with that mean count, and the number
    of rows; the paper's counts are per 1000 steps, so ``steps`` is shown too.
    """
    needed = [
        "behaviour",
        "steps",
        "errors",
        *(count_column(u, s) for u in ACTIONS for s in SIGNS),
    ]
    counts = check_table(counts, needed, "counts")
    lines = [
        "| Performing | steps | errors (this model) | errors (paper, 1000 steps) |",
        "|---|---|---|---|",
    ]
    for word in WORDS:
        rows = counts[counts["behaviour"] == word]
        if len(rows) == 0:
            continue
        ours = _cell_from_rows(rows)
        ref = paper.get(word)
        theirs = _cell(ref[0], ref[1], ref[2], ref[3]) if ref else "-"
        steps = rows["steps"].mean()
        steps_txt = f"{steps:.0f}" + (f" x {len(rows)}" if len(rows) > 1 else "")
        lines.append(f"| '{word}' | {steps_txt} | {ours} | {theirs} |")
    return "\n".join(lines) + "\n"


def _cell_from_rows(rows: pd.DataFrame) -> str:
    worst = mean_worst_unit(rows)
    text = _cell(
        float(rows["errors"].mean()), worst["worst_unit"], worst["worst_sign"], worst["worst_count"]
    )
    return text if len(rows) == 1 else f"{text}, mean of {len(rows)}"


def table1_protocol(model: Any, states: pd.DataFrame) -> pd.DataFrame:
    """Run the Table 1 protocol on states the caller sampled: the student's action per state.

    Parameters
    ----------
    model
        Anything with ``perform(vision_codes, words)`` returning ``.action``.
    states
        One row per test step: ``behaviour`` (the instruction, held fixed), the
        vision-frame state ``vision_x, vision_y, vision_phi`` and the teacher's action in
        that state ``teacher_action``.

    Returns
    -------
    pandas.DataFrame
        A copy of ``states`` with ``student_action`` (one batched ``perform`` call).
    """
    states = check_table(states, ["behaviour", *STATE_COLUMNS, "teacher_action"], "states")
    _check_values(states["behaviour"], "behaviour", WORDS)
    _check_values(states["teacher_action"], "teacher_action", ACTIONS)
    vision = _vision_codes(model, states)
    perf = model.perform(vision, list(states["behaviour"].astype(str)))
    out = states.copy()
    out["student_action"] = np.asarray(perf.action, dtype=object).astype(str)
    return out


def states_from_demonstrations(
    demonstrations: pd.DataFrame, n_per_behaviour: int, rng: np.random.Generator
) -> pd.DataFrame:
    """Random test states of each behaviour drawn from recorded demonstration steps.

    A physics-free stand-in for sampling random arena states: ``n_per_behaviour`` rows of
    each behaviour drawn uniformly with replacement; the recorded ``action`` is the
    teacher's action. Returns ``behaviour, vision_x, vision_y, vision_phi, teacher_action``.
    """
    demonstrations = check_table(
        demonstrations, ["behaviour", *STATE_COLUMNS, "action"], "demonstrations"
    )
    if isinstance(n_per_behaviour, bool) or not isinstance(n_per_behaviour, (int, np.integer)):
        raise ValueError(f"n_per_behaviour must be a positive integer, got {n_per_behaviour!r}")
    if n_per_behaviour < 1:
        raise ValueError(f"n_per_behaviour must be a positive integer, got {n_per_behaviour!r}")
    parts = []
    for word in WORDS:
        rows = demonstrations[demonstrations["behaviour"] == word]
        if len(rows) == 0:
            continue
        pick = rng.integers(0, len(rows), size=int(n_per_behaviour))
        parts.append(rows.iloc[pick])
    if not parts:
        raise ValueError(f"demonstrations hold none of the behaviours {WORDS}")
    out = pd.concat(parts, ignore_index=True)
    out = out[["behaviour", *STATE_COLUMNS, "action"]].rename(columns={"action": "teacher_action"})
    return out.reset_index(drop=True)
