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

from ._validation import check_rng, check_table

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
    check_rng(rng)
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


def one_sample_test(
    values: Sequence[float] | np.ndarray, mu: float = 0.0, alternative: str = "greater"
) -> dict[str, float]:
    """One-sample t-test of the mean of ``values`` against ``mu`` with Cohen's d.

    Parameters
    ----------
    values
        One value per seed (finite, at least two).
    mu
        The value under the null hypothesis.
    alternative
        ``'greater'``, ``'less'`` or ``'two-sided'``.

    Returns
    -------
    dict
        ``mean``, ``t``, ``p_value``, ``cohens_d`` (``(mean - mu) / sd``, ``sd`` with
        ``ddof=1``) and ``n``. With fewer than two values, or every value equal to ``mu``,
        ``t``, ``p_value`` and ``d`` are ``NaN``; with no spread otherwise ``t`` and ``d``
        are ``+-inf`` and ``p_value`` is 0 (the direction of ``alternative``) or 1.
    """
    if alternative not in ("greater", "less", "two-sided"):
        raise ValueError(
            f"unknown alternative {alternative!r}; expected one of ('greater', 'less', 'two-sided')"
        )
    a = _values(values)
    m, n = float(a.mean()), int(a.size)
    sd = float(a.std(ddof=1)) if n > 1 else float("nan")
    if n < 2 or (m == mu and sd == 0.0):
        return {"mean": m, "t": np.nan, "p_value": np.nan, "cohens_d": np.nan, "n": n}
    if sd == 0.0:  # no spread: the t statistic is infinite, the p-value 0 or 1
        t = float(np.sign(m - mu) * np.inf)
        agree = {"greater": m > mu, "less": m < mu, "two-sided": True}[alternative]
        return {"mean": m, "t": t, "p_value": 0.0 if agree else 1.0, "cohens_d": t, "n": n}
    res = stats.ttest_1samp(a, mu, alternative=alternative)
    return {
        "mean": m,
        "t": float(res.statistic),
        "p_value": float(res.pvalue),
        "cohens_d": (m - mu) / sd,
        "n": n,
    }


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


def mantel_haenszel(
    tables: Sequence[np.ndarray] | np.ndarray, correction: float = 0.5
) -> dict[str, float]:
    """Mantel-Haenszel pooled odds ratio and Cochran-Mantel-Haenszel test of 2 x 2 tables.

    Parameters
    ----------
    tables
        ``(k, 2, 2)`` counts, one table ``[[a, b], [c, d]]`` per stratum (seed).
    correction
        Added to every cell of a stratum holding a zero cell for ``odds_ratio_corrected``
        (Haldane-Anscombe), which stays finite when a cell is zero in every stratum.

    Returns
    -------
    dict
        ``odds_ratio`` (``sum(a d / n) / sum(b c / n)``; may be inf or NaN),
        ``odds_ratio_corrected``, ``chi2`` (with continuity
        correction), ``p_value`` (two-sided, chi-square with 1 degree of freedom),
        ``p_greater`` (one-sided, odds ratio > 1, from the signed normal deviate without
        continuity correction) and ``k``. Strata with fewer than two units are skipped.
    """
    t = np.asarray(tables, dtype=np.float64)
    if t.ndim != 3 or t.shape[1:] != (2, 2) or np.any(t < 0) or not np.all(np.isfinite(t)):
        raise ValueError(f"tables must have shape (k, 2, 2) of counts >= 0, got {t.shape}")
    n = t.sum(axis=(1, 2))
    t, n = t[n > 1], n[n > 1]
    if len(t) == 0:
        raise ValueError("tables hold no stratum with two or more counts")
    a, b, c, d = t[:, 0, 0], t[:, 0, 1], t[:, 1, 0], t[:, 1, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = float(np.sum(a * d / n) / np.sum(b * c / n))
        tc = t + float(correction) * np.any(t == 0, axis=(1, 2))[:, None, None]
        nc = tc.sum(axis=(1, 2))
        corrected = float(
            np.sum(tc[:, 0, 0] * tc[:, 1, 1] / nc) / np.sum(tc[:, 0, 1] * tc[:, 1, 0] / nc)
        )
    row1, col1 = a + b, a + c
    expected = row1 * col1 / n
    var = row1 * (c + d) * col1 * (b + d) / (n**2 * (n - 1))
    diff, v = float(np.sum(a - expected)), float(np.sum(var))
    if v <= 0:
        return {
            "odds_ratio": ratio,
            "odds_ratio_corrected": corrected,
            "chi2": float("nan"),
            "p_value": float("nan"),
            "p_greater": float("nan"),
            "k": len(t),
        }
    chi2 = max(abs(diff) - 0.5, 0.0) ** 2 / v
    return {
        "odds_ratio": ratio,
        "odds_ratio_corrected": corrected,
        "chi2": float(chi2),
        "p_value": float(stats.chi2.sf(chi2, 1)),
        "p_greater": float(stats.norm.sf(diff / np.sqrt(v))),
        "k": len(t),
    }


#: The columns of the claims table: one row per claim of the paper, tested.
CLAIM_COLUMNS = (
    "claim",
    "test",
    "statistic",
    "p_value",
    "effect_size",
    "effect_measure",
    "n",
    "result",
)


def seeds_needed(alpha: float, floor_per_seed: float, factor: float = 1.0) -> int:
    """The fewest seeds with which an exact test can reach ``p < alpha``: the smallest ``n``
    with ``factor * floor_per_seed ** n < alpha``.

    An exact sign-flip test has ``floor_per_seed = 1/2`` (``factor`` 2 when two-sided: 5
    seeds one-sided at alpha = 0.05, 6 two-sided); a binomial test over seeds against a
    chance rate ``p0``, ``floor_per_seed = p0``.
    """
    if not (0 < alpha < 1) or not (0 < floor_per_seed < 1) or factor <= 0:
        raise ValueError(
            f"seeds_needed(alpha={alpha!r}, floor_per_seed={floor_per_seed!r}, "
            f"factor={factor!r}); expected alpha and floor_per_seed in (0, 1), factor > 0"
        )
    n = 1
    while factor * floor_per_seed**n >= alpha:
        n += 1
    return n


def claim_row(
    claim: str,
    test: str,
    *,
    statistic: float,
    p_value: float,
    effect_size: float,
    effect_measure: str,
    n: int,
    alpha: float,
    supported: bool = True,
    min_n: int = 1,
) -> dict[str, object]:
    """One row of the claims table (:data:`CLAIM_COLUMNS`).

    The claim passes when ``p_value`` is finite and below ``alpha`` and the effect lies in
    the claimed direction (``supported``); an undefined test (NaN) fails: a claim passes
    only on evidence. With fewer seeds ``n`` than the test needs to be able to reach its
    level (``min_n``, e.g. :func:`seeds_needed`), the result is ``'needs >= <min_n> seeds'``
    instead: the row is untestable, neither a pass nor a fail.
    """
    p = float(p_value)
    passed = bool(np.isfinite(p) and p < alpha and supported)
    result = "pass" if passed else "fail"
    if int(n) < int(min_n):
        result = f"needs >= {int(min_n)} seeds"
    return {
        "claim": claim,
        "test": test,
        "statistic": float(statistic),
        "p_value": p,
        "effect_size": float(effect_size),
        "effect_measure": effect_measure,
        "n": int(n),
        "result": result,
    }


def is_testable(result: str) -> bool:
    """Whether a claims-table result is a test outcome ('pass' or 'fail'), not 'needs ...'."""
    return result in ("pass", "fail")


def result_phrase(result: str) -> str:
    """A claims-table result for a sentence: 'passed', 'failed' or 'needs >= N seeds'."""
    return {"pass": "passed", "fail": "failed"}.get(result, result)
