"""The error tables: Table 1 and recognition errors with bootstrap intervals.

Table 1 and the behaviour x motor-unit confusion with percentile bootstrap intervals over
steps (:func:`table1_error_tables`; the confusion alone :func:`action_confusion`), the
recognition error table (behaviour x recognised word) likewise
(:func:`recognition_error_tables`), and how consistently the seeds fail on the paper's unit
(:func:`worst_unit_agreement`). Every figure of one resample comes from the same draw.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from mirror_analysis._validation import check_int, check_rng, check_table
from mirror_analysis.model.encoding import ACTIONS, WORDS
from mirror_analysis.reproduction.states import _check_values, _extra
from mirror_analysis.reproduction.table1 import PAPER_TABLE1, SIGNS

#: Resamples evaluated at once by the bootstrap of the error tables (bounds the memory).
_BOOT_CHUNK = 250


def _check_confidence(confidence: float) -> float:
    c = float(confidence)
    if not 0.0 < c < 1.0:
        raise ValueError(f"confidence must lie strictly between 0 and 1, got {confidence!r}")
    return c


def _bootstrap_cells(
    codes: np.ndarray,
    n_cells: int,
    n_boot: int,
    rng: np.random.Generator,
    clusters: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Cell counts of one stratum and of ``n_boot`` percentile-bootstrap resamples of it.

    ``codes`` holds one cell index per row. Rows are resampled with replacement, or whole
    ``clusters`` (e.g. episodes) when given, so that the counts of one resample are jointly
    consistent (every derived rate of a resample comes from the same draw).

    Returns
    -------
    (counts, boot)
        ``(n_cells,)`` counts of the sample and ``(n_boot, n_cells)`` counts of the resamples.
    """
    counts = np.bincount(codes, minlength=n_cells).astype(np.int64)
    if clusters is None:
        ids, n_groups = codes, len(codes)
        per_group = None
    else:
        _, inverse = np.unique(clusters, return_inverse=True)
        n_groups = int(inverse.max()) + 1
        per_group = np.bincount(inverse * n_cells + codes, minlength=n_groups * n_cells)
        per_group = per_group.reshape(n_groups, n_cells).astype(np.float64)
    boot = np.empty((n_boot, n_cells), dtype=np.int64)
    for start in range(0, n_boot, _BOOT_CHUNK):
        k = min(_BOOT_CHUNK, n_boot - start)
        draws = rng.integers(0, n_groups, size=(k, n_groups))
        row = np.arange(k)[:, None]
        if per_group is None:
            flat = (row * n_cells + ids[draws]).ravel()
            boot[start : start + k] = np.bincount(flat, minlength=k * n_cells).reshape(k, n_cells)
        else:
            mult = np.bincount((row * n_groups + draws).ravel(), minlength=k * n_groups)
            boot[start : start + k] = np.rint(mult.reshape(k, n_groups) @ per_group)
    return counts, boot


def _quantiles(boot: np.ndarray, confidence: float) -> tuple[np.ndarray, np.ndarray]:
    """Percentile bounds over resamples (axis 0); NaN resamples (an empty row) are skipped
    and a bound is NaN when every resample is."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        q = [0.5 - confidence / 2.0, 0.5 + confidence / 2.0]
        low, high = np.nanquantile(np.asarray(boot, dtype=np.float64), q, axis=0)
    return low, high


def _eight_counts(cells: np.ndarray) -> np.ndarray:
    """The '-' and '+' count of every unit, interleaved ``(unit0 -, unit0 +, unit1 -, ...)``,
    from ``(..., 16)`` teacher x student cell counts (cell ``4 * teacher + student``)."""
    k = len(ACTIONS)
    grid = cells.reshape(*cells.shape[:-1], k, k)
    off = grid * (1 - np.eye(k, dtype=grid.dtype))
    minus = off.sum(axis=-1)  # the teacher used the unit, the student another
    plus = off.sum(axis=-2)  # the student used the unit, the teacher another
    return np.stack([minus, plus], axis=-1).reshape(*cells.shape[:-1], 2 * k)


def _worst_index(eight: np.ndarray) -> np.ndarray:
    """Index of the worst of the eight counts (first on ties, as
    :func:`~mirror_analysis.reproduction.table1.table1_counts`); ``-1`` where there is no error."""
    idx = np.argmax(eight, axis=-1)
    return np.where(eight.max(axis=-1) > 0, idx, -1)


def _strata(data: pd.DataFrame, keys: list[str]) -> list[tuple[tuple, np.ndarray]]:
    groups = data.groupby(keys, sort=True).indices
    out = []
    for key, index in groups.items():
        out.append((key if isinstance(key, tuple) else (key,), np.asarray(index)))
    rank = {w: k for k, w in enumerate(WORDS)}
    pos = keys.index("behaviour")
    return sorted(out, key=lambda kv: (kv[0][:pos], rank[kv[0][pos]], kv[0][pos + 1 :]))


def action_confusion(data: pd.DataFrame, by: Sequence[str] | None = None) -> pd.DataFrame:
    """The confusion over behaviour x motor unit: the teacher's action x the student's.

    Parameters
    ----------
    data
        One row per performance step: ``behaviour, teacher_action, student_action`` (plus
        the ``by`` columns), e.g. :func:`~mirror_analysis.reproduction.table1.table1_protocol`
        output.
    by
        Extra grouping columns placed before ``behaviour`` (e.g. ``['seed']``).

    Returns
    -------
    pandas.DataFrame
        Columns ``by + [behaviour, teacher_action, student_action, count, steps,
        teacher_steps, per_1000, rate]``, every ``ACTIONS`` x ``ACTIONS`` pair of every
        group (zeros too): ``steps`` the group's steps, ``teacher_steps`` those where the
        teacher used ``teacher_action``, ``per_1000 = 1000 count / steps`` (the paper's unit)
        and ``rate = count / teacher_steps`` (each teacher row sums to 1; NaN if the teacher
        never used the action).
    """
    extra = _extra(by)
    data = check_table(data, [*extra, "behaviour", "teacher_action", "student_action"], "data")
    _check_values(data["behaviour"], "behaviour", WORDS)
    _check_values(data["teacher_action"], "teacher_action", ACTIONS)
    _check_values(data["student_action"], "student_action", ACTIONS)
    codes = _action_codes(data)
    rows = []
    for key, index in _strata(data, [*extra, "behaviour"]):
        counts = np.bincount(codes[index], minlength=len(ACTIONS) ** 2)
        rows.extend(_confusion_rows(key, counts, len(index)))
    columns = [*extra, "behaviour", "teacher_action", "student_action", "count", "steps"]
    out = pd.DataFrame(rows, columns=columns)
    return _finish_action_confusion(out, extra)


def _action_codes(data: pd.DataFrame) -> np.ndarray:
    index = {a: k for k, a in enumerate(ACTIONS)}
    teacher = data["teacher_action"].astype(str).map(index).to_numpy(np.int64)
    student = data["student_action"].astype(str).map(index).to_numpy(np.int64)
    return teacher * len(ACTIONS) + student


def _confusion_rows(key: tuple, counts: np.ndarray, steps: int) -> list[tuple]:
    k = len(ACTIONS)
    return [
        (*key, ACTIONS[t], ACTIONS[s], int(counts[t * k + s]), int(steps))
        for t in range(k)
        for s in range(k)
    ]


def _finish_action_confusion(out: pd.DataFrame, extra: list[str]) -> pd.DataFrame:
    keys = [*extra, "behaviour", "teacher_action"]
    out["teacher_steps"] = out.groupby(keys, sort=False)["count"].transform("sum").astype(int)
    out["per_1000"] = 1000.0 * out["count"] / out["steps"]
    with np.errstate(invalid="ignore", divide="ignore"):
        out["rate"] = np.where(
            out["teacher_steps"] > 0, out["count"] / out["teacher_steps"].clip(lower=1), np.nan
        )
    return out


def table1_error_tables(
    data: pd.DataFrame,
    n_boot: int,
    rng: np.random.Generator,
    *,
    by: Sequence[str] | None = None,
    confidence: float = 0.95,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Table 1 and its behaviour x motor-unit confusion, with bootstrap intervals over steps.

    Within each group (``by`` + behaviour) the steps are resampled with replacement
    ``n_boot`` times (a stratified percentile bootstrap, Efron & Tibshirani 1993: the
    protocol fixes the number of steps per behaviour); every figure of one resample comes
    from the same draw.

    Parameters
    ----------
    data
        One row per performance step: ``behaviour, teacher_action, student_action`` (plus
        the ``by`` columns), e.g. :func:`~mirror_analysis.reproduction.table1.table1_protocol`
        output.
    n_boot
        Bootstrap resamples (>= 1).
    rng
        The only source of randomness; groups draw from it in sorted order.
    by
        Extra grouping columns (e.g. ``['seed', 'condition']``).
    confidence
        Coverage of the percentile intervals.

    Returns
    -------
    (errors, confusion)
        ``errors``: one row per group: ``by + [behaviour, steps, errors, errors_per_1000,
        errors_low, errors_high, worst_unit, worst_sign, worst_count, worst_share]`` where
        the worst unit and sign follow :func:`~mirror_analysis.reproduction.table1.table1_counts`
        and ``worst_share`` is the share of resamples whose worst (unit, sign) is the same
        (the stability of the paper's braces column). ``confusion``: :func:`action_confusion`
        plus ``per_1000_low, per_1000_high, rate_low, rate_high``.
    """
    extra = _extra(by)
    n_boot = check_int(n_boot, "n_boot")
    rng = check_rng(rng)
    c = _check_confidence(confidence)
    data = check_table(data, [*extra, "behaviour", "teacher_action", "student_action"], "data")
    _check_values(data["behaviour"], "behaviour", WORDS)
    _check_values(data["teacher_action"], "teacher_action", ACTIONS)
    _check_values(data["student_action"], "student_action", ACTIONS)
    codes = _action_codes(data)
    k = len(ACTIONS)
    error_rows, conf_rows, conf_bounds = [], [], []
    for key, index in _strata(data, [*extra, "behaviour"]):
        n = len(index)
        counts, boot = _bootstrap_cells(codes[index], k * k, n_boot, rng)
        diagonal = np.arange(k) * (k + 1)
        errors = n - int(counts[diagonal].sum())
        boot_errors = n - boot[:, diagonal].sum(axis=1)
        low, high = _quantiles(1000.0 * boot_errors / n, c)
        worst = int(_worst_index(_eight_counts(counts)))
        share = float(np.mean(_worst_index(_eight_counts(boot)) == worst))
        unit = None if worst < 0 else ACTIONS[worst // 2]
        sign = None if worst < 0 else SIGNS[worst % 2]
        count = 0 if worst < 0 else int(_eight_counts(counts)[worst])
        error_rows.append(
            (*key, n, errors, 1000.0 * errors / n, low, high, unit, sign, count, share)
        )
        conf_rows.extend(_confusion_rows(key, counts, n))
        teacher_boot = boot.reshape(n_boot, k, k).sum(axis=2)
        with np.errstate(invalid="ignore", divide="ignore"):
            rate_boot = boot.reshape(n_boot, k, k) / teacher_boot[:, :, None]
        p_low, p_high = _quantiles(1000.0 * boot / n, c)
        r_low, r_high = _quantiles(rate_boot.reshape(n_boot, k * k), c)
        conf_bounds.append(np.stack([p_low, p_high, r_low, r_high], axis=1))
    errors = pd.DataFrame(
        error_rows,
        columns=[
            *extra,
            "behaviour",
            "steps",
            "errors",
            "errors_per_1000",
            "errors_low",
            "errors_high",
            "worst_unit",
            "worst_sign",
            "worst_count",
            "worst_share",
        ],
    )
    columns = [*extra, "behaviour", "teacher_action", "student_action", "count", "steps"]
    confusion_table = _finish_action_confusion(pd.DataFrame(conf_rows, columns=columns), extra)
    bounds = np.concatenate(conf_bounds, axis=0)
    for j, name in enumerate(("per_1000_low", "per_1000_high", "rate_low", "rate_high")):
        confusion_table[name] = bounds[:, j]
    return errors, confusion_table


def recognition_error_tables(
    steps: pd.DataFrame,
    n_boot: int,
    rng: np.random.Generator,
    *,
    by: Sequence[str] | None = None,
    cluster: str | None = None,
    confidence: float = 0.95,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The recognition error table (true behaviour x recognised word) with bootstrap intervals.

    Within each group (``by`` + true behaviour) steps are resampled with replacement, or
    whole ``cluster`` units (e.g. ``'episode'``: steps of one episode are not independent);
    the ``'all'`` row sums the strata of one resample (a stratified bootstrap).

    Parameters
    ----------
    steps
        :func:`~mirror_analysis.reproduction.recognition.recognition_steps` output
        (``behaviour, recognised`` plus the ``by`` columns and ``cluster``).
    n_boot, rng, by, confidence
        As in :func:`table1_error_tables`.
    cluster
        Column whose values are resampled as wholes within a stratum, or None (steps).

    Returns
    -------
    (errors, confusion)
        ``errors``: ``by + [behaviour, n, errors, error_rate, error_low, error_high]`` per
        behaviour and ``'all'``; ``confusion``: ``by + [behaviour, recognised, count, n,
        fraction, fraction_low, fraction_high]`` (every ``WORDS`` pair, zeros too).
    """
    extra = _extra(by)
    n_boot = check_int(n_boot, "n_boot")
    rng = check_rng(rng)
    c = _check_confidence(confidence)
    needed = [*extra, "behaviour", "recognised", *([cluster] if cluster else [])]
    steps = check_table(steps, needed, "steps")
    _check_values(steps["behaviour"], "behaviour", WORDS)
    _check_values(steps["recognised"], "recognised", WORDS)
    index_of = {w: k for k, w in enumerate(WORDS)}
    k = len(WORDS)
    truth = steps["behaviour"].astype(str).map(index_of).to_numpy(np.int64)
    said = steps["recognised"].astype(str).map(index_of).to_numpy(np.int64)
    codes = truth * k + said
    clusters = None if cluster is None else steps[cluster].to_numpy()
    error_rows, conf_rows = [], []
    totals: dict[tuple, list] = {}
    for key, index in _strata(steps, [*extra, "behaviour"]):
        n = len(index)
        t = index_of[key[len(extra)]]
        sub = None if clusters is None else clusters[index]
        counts, boot = _bootstrap_cells(codes[index], k * k, n_boot, rng, sub)
        row_counts, row_boot = counts[t * k : (t + 1) * k], boot[:, t * k : (t + 1) * k]
        size_boot = row_boot.sum(axis=1)
        wrong, wrong_boot = n - int(row_counts[t]), size_boot - row_boot[:, t]
        low, high = _quantiles(wrong_boot / size_boot, c)
        error_rows.append((*key, n, wrong, wrong / n, low, high))
        f_low, f_high = _quantiles(row_boot / size_boot[:, None], c)
        for j, word in enumerate(WORDS):
            conf_rows.append(
                (*key, word, int(row_counts[j]), n, row_counts[j] / n, f_low[j], f_high[j])
            )
        acc = totals.setdefault(tuple(key[: len(extra)]), [0, 0, 0, 0])
        acc[0] += n
        acc[1] += wrong
        acc[2] = acc[2] + size_boot
        acc[3] = acc[3] + wrong_boot
    for key, (n, wrong, size_boot, wrong_boot) in totals.items():
        low, high = _quantiles(wrong_boot / size_boot, c)
        error_rows.append((*key, "all", n, wrong, wrong / n, low, high))
    cols = [*extra, "behaviour", "n", "errors", "error_rate", "error_low", "error_high"]
    errors = pd.DataFrame(error_rows, columns=cols)
    if extra:
        errors = errors.sort_values(extra, kind="stable").reset_index(drop=True)
    conf_cols = [
        *extra,
        "behaviour",
        "recognised",
        "count",
        "n",
        "fraction",
        "fraction_low",
        "fraction_high",
    ]
    return errors, pd.DataFrame(conf_rows, columns=conf_cols)


def worst_unit_agreement(
    errors: pd.DataFrame,
    *,
    by: Sequence[str] | None = None,
    seed: str = "seed",
    paper: Mapping[str, tuple[int, str, str, int]] = PAPER_TABLE1,
) -> pd.DataFrame:
    """How consistently the seeds' most failing motor unit (Table 1's braces) agrees.

    Parameters
    ----------
    errors
        One row per seed and behaviour with ``worst_unit, worst_sign, worst_count`` (e.g. the
        first table of :func:`table1_error_tables` or
        :func:`~mirror_analysis.reproduction.table1.table1_counts` output).
    by
        Extra grouping columns (e.g. ``['condition']``).
    seed
        The column naming the seed (subject).
    paper
        The reference (default :data:`~mirror_analysis.reproduction.table1.PAPER_TABLE1`).

    Returns
    -------
    pandas.DataFrame
        ``by + [behaviour, n_seeds, modal, modal_seeds, modal_share, modal_count,
        paper, paper_seeds, paper_share, per_seed]``: ``modal`` the most frequent
        ``unit sign`` over seeds (ties: the first in sorted order), ``modal_count`` its mean
        count over those seeds, ``paper`` the paper's cell, ``paper_seeds`` how many seeds
        fail most on exactly it and ``per_seed`` every seed's cell (``'none'`` without
        errors).
    """
    extra = _extra(by)
    errors = check_table(
        errors, [*extra, seed, "behaviour", "worst_unit", "worst_sign", "worst_count"], "errors"
    )
    _check_values(errors["behaviour"], "behaviour", WORDS)
    cell = [
        "none" if (u is None or pd.isna(u)) else f"{u} {s}"
        for u, s in zip(errors["worst_unit"], errors["worst_sign"], strict=True)
    ]
    frame = errors.assign(_cell=cell)
    rows = []
    for key, index in _strata(frame, [*extra, "behaviour"]):
        group = frame.iloc[index].sort_values(seed)
        cells = list(group["_cell"])
        modal = max(sorted(set(cells)), key=cells.count)
        counts = group.loc[group["_cell"] == modal, "worst_count"].astype(float)
        ref = paper.get(key[len(extra)])
        ref_cell = f"{ref[1]} {ref[2]}" if ref else "none"
        per_seed = ", ".join(f"{s}: {c}" for s, c in zip(group[seed], cells, strict=True))
        rows.append(
            (
                *key,
                len(cells),
                modal,
                cells.count(modal),
                cells.count(modal) / len(cells),
                float(counts.mean()),
                ref_cell,
                cells.count(ref_cell),
                cells.count(ref_cell) / len(cells),
                per_seed,
            )
        )
    columns = [
        *extra,
        "behaviour",
        "n_seeds",
        "modal",
        "modal_seeds",
        "modal_share",
        "modal_count",
        "paper",
        "paper_seeds",
        "paper_share",
        "per_seed",
    ]
    return pd.DataFrame(rows, columns=columns)
