"""Statistics over seeds: Student-t and percentile-bootstrap intervals, tidy summaries.

Seeds are subjects (DESIGN.md section 8): a value measured once per trained network is one
observation, and an interval over seeds says how much the result depends on the draw of
demonstrations and initial weights. With a single seed no interval can be estimated, so
every bound is ``NaN`` (never a zero-width interval that would look like certainty).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import pandas as pd
from scipy import stats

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
    if not isinstance(data, pd.DataFrame):
        raise ValueError(f"data must be a pandas DataFrame, got {type(data)!r}")
    by = list(by)
    missing = [c for c in [value, *by] if c not in data.columns]
    if missing:
        raise ValueError(f"data lacks columns {missing}; it has {list(data.columns)}")
    if len(data) == 0:
        raise ValueError("data has no rows to summarise")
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


def bootstrap_ci(
    values: Sequence[float] | np.ndarray,
    statistic: Callable[..., float] = np.mean,
    n_boot: int = 2000,
    confidence: float = 0.95,
    *,
    rng: np.random.Generator,
) -> tuple[float, float, float]:
    """Percentile-bootstrap interval of ``statistic``.

    Parameters
    ----------
    values
        The sample (flattened, finite, non-empty).
    statistic
        A function of a 1-D sample. If it accepts ``axis=`` (numpy reductions do) all
        resamples are evaluated in one call.
    n_boot
        Number of resamples (>= 1).
    confidence
        Coverage of the interval.
    rng
        The only source of randomness.

    Returns
    -------
    (estimate, low, high)
        The statistic of the sample and the ``(1 -+ c) / 2`` quantiles of its bootstrap
        distribution. With one value the bounds are ``NaN`` (every resample is the same).
    """
    c = _check_confidence(confidence)
    a = _values(values)
    if isinstance(n_boot, bool) or not isinstance(n_boot, (int, np.integer)) or n_boot < 1:
        raise ValueError(f"n_boot must be a positive integer, got {n_boot!r}")
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng)!r}")
    estimate = float(statistic(a))
    if a.size < 2:
        return (estimate, float("nan"), float("nan"))
    samples = a[rng.integers(0, a.size, size=(int(n_boot), a.size))]
    try:
        boot = np.asarray(statistic(samples, axis=1), dtype=np.float64)
        if boot.shape != (int(n_boot),):
            raise TypeError
    except TypeError:
        boot = np.array([float(statistic(s)) for s in samples])
    low, high = np.quantile(boot, [0.5 - c / 2.0, 0.5 + c / 2.0])
    return (estimate, float(low), float(high))
