"""Intervals over seeds as the figures draw them: the report's own method, never for one seed.

:func:`seed_intervals` is the interval of the report's tables
(:func:`mirror_analysis.stats.claims.interval`: Student-t over seeds, on the logit scale of the
quantity's range for a bounded one such as a rate or a share, so that it never leaves the
range), computed per group of a long-form table from each seed's mean. With one seed there
is no interval (NaN bounds), and :func:`draw_errorbars` and :func:`draw_band` draw nothing
for such a point: a figure of one seed shows its points and lines only.
:func:`interval_note` is the matching phrase for a caption, :func:`mean_note` the phrase of a
mean over seeds.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from mirror_analysis.stats.claims import interval

#: The columns :func:`seed_intervals` adds to the groups.
INTERVAL_COLUMNS = ("mean", "ci_low", "ci_high", "n")
#: The range of a rate, share or accuracy.
RATE_BOUNDS = (0.0, 1.0)


def seed_intervals(
    frame: pd.DataFrame,
    value: str,
    by: Sequence[str],
    bounds: tuple[float, float] | None = None,
) -> pd.DataFrame:
    """Mean over seeds and its 95 % interval per group of ``by``, from each seed's mean.

    Rows with a non-finite ``value`` are left out; without a ``seed`` column every row is
    one seed's value. ``bounds`` (e.g. :data:`RATE_BOUNDS`) gives the logit-scale interval
    of a bounded quantity. Returns ``by + [mean, ci_low, ci_high, n]`` (``n`` seeds; NaN
    bounds with one seed), groups in order of appearance.
    """
    by = list(by)
    data = frame[np.isfinite(frame[value].to_numpy(np.float64))]
    if "seed" in data.columns:
        data = data.groupby([*by, "seed"], sort=False, observed=True)[value].mean().reset_index()
    rows = []
    for key, group in data.groupby(by, sort=False, observed=True):
        key = key if isinstance(key, tuple) else (key,)
        x = group[value].to_numpy(np.float64)
        mean, low, high = interval(x, bounds)
        rows.append((*key, mean, low, high, int(x.size)))
    return pd.DataFrame(rows, columns=[*by, *INTERVAL_COLUMNS])


def _finite_interval(mean: Any, low: Any, high: Any) -> tuple[np.ndarray, ...]:
    m, lo, hi = (np.asarray(v, dtype=np.float64).ravel() for v in (mean, low, high))
    return m, lo, hi, np.isfinite(m) & np.isfinite(lo) & np.isfinite(hi)


def draw_errorbars(ax: Any, x: Any, mean: Any, low: Any, high: Any, **style: Any) -> Any:
    """Error bars from ``low`` to ``high`` at the points whose interval is defined (none for
    a point of one seed); returns the errorbar container, or None when nothing is drawn."""
    m, lo, hi, ok = _finite_interval(mean, low, high)
    if not ok.any():
        return None
    xs = np.asarray(x, dtype=np.float64).ravel()[ok]
    err = np.clip([m[ok] - lo[ok], hi[ok] - m[ok]], 0.0, None)
    return ax.errorbar(xs, m[ok], yerr=err, **{"fmt": "none", "ecolor": "k", **style})


def draw_band(ax: Any, x: Any, low: Any, high: Any, **style: Any) -> Any:
    """A band from ``low`` to ``high`` where the interval is defined (none for one seed);
    returns the PolyCollection, or None when nothing is drawn."""
    xs = np.asarray(x, dtype=np.float64).ravel()
    lo, hi = (np.asarray(v, dtype=np.float64).ravel() for v in (low, high))
    ok = np.isfinite(lo) & np.isfinite(hi)
    if not ok.any():
        return None
    return ax.fill_between(xs, lo, hi, where=ok, **{"alpha": 0.2, "lw": 0, **style})


def interval_note(n_seeds: int, what: str = "95 % interval over seeds") -> str:
    """The caption's phrase for the intervals of ``n_seeds`` seeds: ``what`` with the number
    of seeds, or 'one seed: no interval'."""
    n = int(n_seeds)
    return "one seed: no interval" if n < 2 else f"{what} (n = {n} seeds)"


def mean_note(n_seeds: int) -> str:
    """The caption's phrase for a mean over ``n_seeds`` seeds: 'mean over 3 seeds', or 'one
    seed' (never 'mean over 1 seed(s)')."""
    n = int(n_seeds)
    return "one seed" if n < 2 else f"mean over {n} seeds"
