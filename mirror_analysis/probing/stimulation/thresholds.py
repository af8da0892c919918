"""Stimulation thresholds: logistic dose-response fits, a threshold not reached is said so.

:func:`fit_threshold` fits ``top / (1 + exp(-(dose - d50) / width))`` (:func:`logistic`) to
one dose-response curve and reports the dose at which it reaches ``level`` (default
:data:`HALF_MAXIMAL`) only inside the doses tried, never extrapolated;
:func:`dose_thresholds` does it per group of a long-form table of curves.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd
from scipy import optimize

from mirror_analysis._validation import (
    check_table,
)
from mirror_analysis.probing.stimulation.electrode import check_doses

#: Default response level of a threshold: half of the largest possible rate (1).
HALF_MAXIMAL = 0.5


def logistic(dose: np.ndarray, top: float, d50: float, width: float) -> np.ndarray:
    """``top / (1 + exp(-(dose - d50) / width))``."""
    with np.errstate(over="ignore"):
        return top / (1.0 + np.exp(-(np.asarray(dose, dtype=float) - d50) / width))


def fit_threshold(
    doses: Sequence[float] | np.ndarray,
    response: Sequence[float] | np.ndarray,
    *,
    level: float = HALF_MAXIMAL,
) -> dict[str, Any]:
    """Fit a logistic to a rate dose-response curve; its threshold, or why there is none.

    Parameters
    ----------
    doses
        Increasing doses (>= 3 with a finite response).
    response
        A rate in [0, 1] at each dose (NaN points are dropped).
    level
        The response that defines the threshold (default 0.5: half of the largest
        possible rate, a half-maximal response).

    Returns
    -------
    dict
        ``threshold`` (the dose at which the fitted curve reaches ``level``; NaN unless
        ``status == 'reached'``), ``ec50`` (the fit's own half-plateau dose, NaN if outside
        the doses), ``top``, ``width``, ``max_response``, ``dose_at_max`` and ``status``:
        ``'reached'`` (the fitted plateau exceeds ``level``, the crossing lies within the
        doses and some measured response reaches ``level``), ``'not reached'`` (no measured
        response reaches ``level``: nothing is extrapolated), ``'fit failed'`` or
        ``'too few points'``.
    """
    d = check_doses(doses)
    y = np.asarray(response, dtype=float)
    if y.shape != d.shape:
        raise ValueError(f"response must have one value per dose ({d.size}), got {y.shape}")
    lvl = float(level)
    if not 0.0 < lvl < 1.0:
        raise ValueError(f"level must lie strictly between 0 and 1, got {level!r}")
    ok = np.isfinite(y)
    if np.any((y[ok] < 0) | (y[ok] > 1)):
        raise ValueError(f"response must be rates in [0, 1], got {y[ok].tolist()}")
    d, y = d[ok], y[ok]
    nan = float("nan")
    out: dict[str, Any] = {
        "threshold": nan,
        "ec50": nan,
        "top": nan,
        "width": nan,
        "max_response": float(y.max()) if y.size else nan,
        "dose_at_max": float(d[np.argmax(y)]) if y.size else nan,
        "status": "too few points",
    }
    if y.size < 3:
        return out
    span = float(d[-1] - d[0])
    p0 = (max(float(y.max()), 1e-3), float(np.median(d)), span / 10.0)
    bounds = ([0.0, float(d[0]) - span, span * 1e-4], [1.0, float(d[-1]) + 10.0 * span, 10 * span])
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optimize.OptimizeWarning)
            (top, d50, width), _ = optimize.curve_fit(
                logistic, d, y, p0=p0, bounds=bounds, maxfev=20000
            )
    except (RuntimeError, ValueError):
        out["status"] = "not reached" if y.max() < lvl else "fit failed"
        return out
    out.update(top=float(top), width=float(width))
    if d[0] <= d50 <= d[-1]:
        out["ec50"] = float(d50)
    crossing = d50 - width * np.log(top / lvl - 1.0) if top > lvl else np.inf
    if y.max() < lvl:
        out["status"] = "not reached"
    elif np.isfinite(crossing) and d[0] <= crossing <= d[-1]:
        out.update(threshold=float(crossing), status="reached")
    else:
        out["status"] = "fit failed"
    return out


def dose_thresholds(
    curves: pd.DataFrame,
    value: str = "target_rate",
    by: Sequence[str] = ("seed", "kind", "site", "context"),
    *,
    level: float = HALF_MAXIMAL,
) -> pd.DataFrame:
    """:func:`fit_threshold` per group of ``by``, on the mean of ``value`` at each dose.

    Several unit sets of a group (motor fields, random repeats) are averaged dose by dose
    before the fit. Returns one row per group: ``by`` + the fields of :func:`fit_threshold`.
    """
    by = list(by)
    check_table(curves, [*by, "dose", value], "curves")
    mean = curves.groupby([*by, "dose"], sort=True, observed=True)[value].mean().reset_index()
    rows = []
    for key, group in mean.groupby(by, sort=True, observed=True):
        key = key if isinstance(key, tuple) else (key,)
        g = group.sort_values("dose")
        rows.append(
            {**dict(zip(by, key, strict=True)), **fit_threshold(g["dose"], g[value], level=level)}
        )
    return pd.DataFrame(rows)
