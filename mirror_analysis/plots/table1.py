"""Table 1 figures: errors per behaviour over seeds, and under several readings of the test.

The interval of an error count is Student-t over seeds; with ``bounds`` (e.g. ``(0,
steps)``: an error count is a rate of its steps) it is taken on the logit scale of that
range and cannot leave it (:func:`mirror_analysis.stats.claims.interval`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import seaborn as sns
from matplotlib.figure import Figure

from mirror_analysis._validation import check_table
from mirror_analysis.model.encoding import WORDS
from mirror_analysis.plots.intervals import draw_errorbars
from mirror_analysis.reproduction.table1 import PAPER_TABLE1
from mirror_analysis.stats.claims import interval
from mirror_analysis.stats.summary import summarise


def _bounded_summary(
    frame: pd.DataFrame, value: str, by: list[str], bounds: tuple[float, float] | None
) -> pd.DataFrame:
    """``by + [mean, ci_low, ci_high, n]`` per group: Student-t (``bounds=None``) or within
    ``bounds`` on the logit scale."""
    if bounds is None:
        return summarise(frame, value, by)
    rows = []
    for key, group in frame.groupby(by, sort=True):
        key = key if isinstance(key, tuple) else (key,)
        mean, low, high = interval(group[value].to_numpy(float), bounds)
        rows.append((*key, mean, low, high, len(group)))
    return pd.DataFrame(rows, columns=[*by, "mean", "ci_low", "ci_high", "n"])


def _interval_title(title: str, n: int, bounds: str | None) -> str:
    """``title`` with what the error bars are: the interval over ``n`` seeds, or none."""
    if n < 2:
        return f"{title}\none seed: no interval"
    scale = f", logit scale of {bounds}" if bounds else ""
    return f"{title}\nmean over {n} seeds, 95 % interval{scale}"


def _label_zero_bars(ax, x: np.ndarray, mean: np.ndarray) -> None:
    """Write '0' on bars of height zero, which are otherwise invisible (no errors at all)."""
    for xi, m in zip(x, mean, strict=True):
        if np.isfinite(m) and m == 0:
            ax.text(xi, 0, "0", ha="center", va="bottom", fontsize=7)


def plot_table1_summary(
    summary: pd.DataFrame,
    paper: Mapping[str, tuple[int, str, str, int]] = PAPER_TABLE1,
    *,
    ylabel: str = "errors per 1000 steps",
    bounds: str | None = "[0, 1000]",
) -> Figure:
    """Table 1 over seeds from its summary: mean errors per behaviour as bars, the interval as
    error bars, the paper's figures as markers.

    ``summary`` has one row per behaviour with ``behaviour, mean, ci_low, ci_high, n`` (e.g.
    :func:`analyses.table1.summarise_over_seeds`), in the paper's unit (errors per 1000
    steps), so the figure shows exactly the interval of the table beside it. Rows with NaN
    bounds (one seed) get no error bar; the title says which (``bounds`` names the range
    whose logit scale the interval was taken on, None for a Student-t interval).
    """
    check_table(summary, ("behaviour", "mean", "ci_low", "ci_high", "n"))
    order = [w for w in WORDS if w in set(summary["behaviour"])]
    rows = summary.set_index("behaviour").loc[order]
    n = int(rows["n"].max())
    fig, ax = plt.subplots(figsize=(4.5, 3.6))
    x = np.arange(len(order))
    mean = rows["mean"].to_numpy(float)
    seeds = "one seed" if n < 2 else f"mean over {n} seeds"
    ax.bar(x, mean, color="0.6", label=f"this model ({seeds})")
    bars = draw_errorbars(ax, x, mean, rows["ci_low"], rows["ci_high"], capsize=4)
    if bars is not None:
        bars.set_label("95 % interval over seeds")
    _label_zero_bars(ax, x, mean)
    ref = [paper[w][0] if w in paper else np.nan for w in order]
    ax.plot(x, ref, "D", color="tab:red", label="paper's Table 1", markersize=7, ls="none")
    ax.set_xticks(x)
    ax.set_xticklabels([f"'{w}'" for w in order])
    ax.set_xlabel("instructed behaviour")
    ax.set_ylabel(ylabel)
    ax.set_title(_interval_title("Performance errors (cf. Table 1)", n, bounds), fontsize=9)
    top = np.nanmax([*rows["ci_high"].fillna(rows["mean"]).to_numpy(float), *ref, 1.0])
    ax.set_ylim(0.0, 1.3 * top)
    ax.legend(fontsize=7, loc="upper left")
    return fig


def plot_table1_readings(
    data: pd.DataFrame,
    paper: Mapping[str, tuple[int, str, str, int]] = PAPER_TABLE1,
    *,
    hue: str = "reading",
    value: str = "errors",
    order: Sequence[str] | None = None,
    per_steps: float | None = 1000.0,
    bounded: bool = False,
) -> Figure:
    """Errors per behaviour for every ``hue`` level (e.g. reading): mean, 95 % interval over
    seeds (Student-t; with ``bounded`` on the logit scale of ``[0, per_steps]``, inside it),
    the paper's figures as markers.

    ``data`` is long form with ``behaviour``, ``hue`` and ``value``, one row per seed (e.g.
    :func:`~mirror_analysis.reproduction.table1.table1_counts` with
    ``by=['reading', 'seed']``). If
    it has a ``steps`` column and ``per_steps`` is set, errors are rescaled to that many
    steps (the paper's unit). ``order`` fixes the order of the ``hue`` levels (default: as
    they first appear). Single-seed groups get no error bar. The paper's figure of each
    behaviour is a diamond with a dashed line across the behaviour's bars.
    """
    check_table(data, ("behaviour", hue, value))
    frame = data.copy()
    if per_steps is not None and "steps" in frame.columns:
        frame[value] = frame[value] / frame["steps"] * per_steps
    levels = list(order) if order is not None else list(dict.fromkeys(frame[hue].astype(str)))
    frame[hue] = frame[hue].astype(str)
    unknown = sorted(set(frame[hue]) - set(levels))
    if unknown:
        raise ValueError(f"{hue} levels {unknown} are not in order={levels}")
    if bounded and (per_steps is None or "steps" not in frame.columns):
        raise ValueError("bounded=True needs a 'steps' column and per_steps (the range)")
    bounds = (0.0, float(per_steps)) if bounded else None
    summary = _bounded_summary(frame, value, [hue, "behaviour"], bounds)
    summary = summary.set_index([hue, "behaviour"])
    words = [w for w in WORDS if w in set(frame["behaviour"])]
    colours = sns.color_palette("colorblind", len(levels))
    fig, ax = plt.subplots(figsize=(2.8 + 0.45 * len(levels) * len(words), 3.6))
    width = 0.8 / max(len(levels), 1)
    x = np.arange(len(words))
    bars = None
    for k, level in enumerate(levels):
        rows = summary.reindex([(level, w) for w in words])
        mean = rows["mean"].to_numpy(float)
        pos = x - 0.4 + width * (k + 0.5)
        ax.bar(pos, mean, width * 0.92, color=colours[k], label=level)
        drawn = draw_errorbars(ax, pos, mean, rows["ci_low"], rows["ci_high"], capsize=3, lw=1)
        bars = bars or drawn
        _label_zero_bars(ax, pos, mean)
    if bars is not None:
        bars.set_label("95 % interval over seeds")
    ref = np.array([paper[w][0] if w in paper else np.nan for w in words], dtype=float)
    ax.hlines(ref, x - 0.42, x + 0.42, colors="tab:red", linestyles="--", lw=1.2)
    ax.plot(x, ref, "D", color="tab:red", markersize=7, ls="none")
    # the legend's key: the diamond and the dashed line across the bars
    ax.plot([], [], "D", color="tab:red", markersize=7, ls="--", lw=1.2, label="paper's Table 1")
    ax.set_xticks(x)
    ax.set_xticklabels([f"'{w}'" for w in words])
    ax.set_xlabel("instructed behaviour")
    unit = f" per {per_steps:g} steps" if per_steps is not None and "steps" in data else ""
    ax.set_ylabel(f"{value}{unit}")
    n = int(summary["n"].max()) if len(summary) else 0
    scale = f"[0, {per_steps:g}]" if bounded and per_steps is not None else None
    ax.set_title(_interval_title(f"Table 1 by {hue}", n, scale), fontsize=9)
    top = np.nanmax([*summary["ci_high"].fillna(summary["mean"]).to_numpy(float), *ref, 1.0])
    ax.set_ylim(0.0, 1.1 * top)
    handles, labels = ax.get_legend_handles_labels()
    keys = [*levels, "paper's Table 1", "95 % interval over seeds"]
    found = dict(zip(labels, handles, strict=True))
    keys = [k for k in keys if k in found]
    ax.legend(
        [found[k] for k in keys],
        keys,
        fontsize=7,
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        title=hue,
    )
    return fig
