"""Statistics over seeds: Student-t intervals, tidy summaries, FDR and odds ratios.

Seeds are subjects (docs/probes.md): a value measured once per trained network is one
observation, and an interval over seeds says how much the result depends on the draw of
demonstrations and initial weights. With a single seed no interval can be estimated, so
every bound is ``NaN`` (never a zero-width interval that would look like certainty).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd
from scipy import stats

from mirror_analysis._validation import check_table

SUMMARY_COLUMNS = ("mean", "ci_low", "ci_high", "sd", "n")


def _check_confidence(confidence: float) -> float:
    c = float(confidence)
    if not (0.0 < c < 1.0):
        raise ValueError(f"confidence must lie strictly between 0 and 1, got {confidence!r}")
    return c


def _values(values: object, name: str = "values") -> np.ndarray:
    try:
        a = np.asarray(values, dtype=np.float64).ravel()
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be numeric, got {values!r:.80}") from exc
    if a.size == 0:
        raise ValueError(f"{name} is empty: need at least one value")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains a non-finite value: {a[~np.isfinite(a)][0]!r}")
    return a


def mean_ci(
    values: Sequence[float] | np.ndarray, confidence: float = 0.95
) -> tuple[float, float, float]:
    """Mean and Student-t confidence interval of the mean.

    Parameters
    ----------
    values
        One value per seed (any shape; flattened). Must be finite and non-empty.
    confidence
        Coverage of the interval, strictly between 0 and 1.

    Returns
    -------
    (mean, low, high)
        ``mean -+ t_{(1+c)/2, n-1} * sd / sqrt(n)`` with ``sd`` the sample standard deviation
        (``ddof=1``). With one value the bounds are ``NaN``: no spread can be estimated.
    """
    c = _check_confidence(confidence)
    a = _values(values)
    m = float(a.mean())
    if a.size < 2:
        return (m, float("nan"), float("nan"))
    half = float(stats.t.ppf(0.5 + c / 2.0, a.size - 1) * a.std(ddof=1) / np.sqrt(a.size))
    return (m, m - half, m + half)


def summarise(
    data: pd.DataFrame, value: str, by: Sequence[str], confidence: float = 0.95
) -> pd.DataFrame:
    """Mean, t interval, standard deviation and count of ``value`` per group.

    Parameters
    ----------
    data
        Long-form table, e.g. one row per (seed, behaviour).
    value
        The numeric column to summarise.
    by
        Grouping columns (may be empty: one overall row).
    confidence
        Coverage of the interval.

    Returns
    -------
    pandas.DataFrame
        Columns ``by + [mean, ci_low, ci_high, sd, n]``; ``sd`` and the bounds are NaN for
        groups of one.
    """
    _check_confidence(confidence)
    by = list(by)
    check_table(data, [value, *by])
    _values(data[value].to_numpy(), f"column {value!r}")
    rows = []
    groups = data.groupby(by, sort=True, observed=True) if by else [((), data)]
    for key, group in groups:
        key = key if isinstance(key, tuple) else (key,)
        a = group[value].to_numpy(np.float64)
        m, low, high = mean_ci(a, confidence)
        sd = float(a.std(ddof=1)) if a.size > 1 else float("nan")
        rows.append((*key, m, low, high, sd, int(a.size)))
    return pd.DataFrame(rows, columns=[*by, *SUMMARY_COLUMNS])


# -- tests and effect sizes of the probing toolkit ---------------------------------------------
def benjamini_hochberg(p_values: Sequence[float] | np.ndarray) -> np.ndarray:
    """Benjamini-Hochberg adjusted p-values (q-values) of one family of tests.

    Parameters
    ----------
    p_values
        Any shape; ``NaN`` entries (tests that could not be run) are left ``NaN`` and do not
        count towards the family size.

    Returns
    -------
    numpy.ndarray
        The q-values, same shape; a test is declared at false-discovery rate ``alpha`` when
        ``q < alpha`` (Benjamini & Hochberg 1995; ``scipy.stats.false_discovery_control``).
    """
    p = np.asarray(p_values, dtype=np.float64)
    finite = np.isfinite(p)
    if np.any((p[finite] < 0) | (p[finite] > 1)):
        raise ValueError("p_values must lie in [0, 1]")
    q = np.full(p.shape, np.nan)
    if finite.any():
        q[finite] = stats.false_discovery_control(p[finite], method="bh")
    return q


def odds_ratio(table: Sequence[Sequence[float]] | np.ndarray, correction: float = 0.5) -> float:
    """Odds ratio ``(a d) / (b c)`` of a 2 x 2 table ``[[a, b], [c, d]]``.

    ``correction`` (Haldane-Anscombe, default 0.5) is added to every cell when any cell is
    zero, so the ratio stays finite; ``correction=0`` gives the raw ratio (maybe inf/NaN).
    """
    t = np.asarray(table, dtype=np.float64)
    if t.shape != (2, 2) or np.any(t < 0) or not np.all(np.isfinite(t)):
        raise ValueError(f"table must be a 2 x 2 table of counts >= 0, got {t.tolist()!r}")
    if correction and np.any(t == 0):
        t = t + float(correction)
    with np.errstate(divide="ignore", invalid="ignore"):
        return float((t[0, 0] * t[1, 1]) / (t[0, 1] * t[1, 0]))
