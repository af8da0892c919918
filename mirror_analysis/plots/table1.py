"""Table 1 under several readings of the paper's test: errors per reading and behaviour."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import seaborn as sns
from matplotlib.figure import Figure

from .._validation import check_table
from ..encoding import WORDS
from ..experiments import PAPER_TABLE1
from ..statistics import summarise


def plot_table1_readings(
    data: pd.DataFrame,
    paper: Mapping[str, tuple[int, str, str, int]] = PAPER_TABLE1,
    *,
    hue: str = "reading",
    value: str = "errors",
    order: Sequence[str] | None = None,
    per_steps: float | None = 1000.0,
) -> Figure:
    """Errors per behaviour for every ``hue`` level (e.g. reading): mean, 95 % t interval,
    the paper's figures as markers.

    ``data`` is long form with ``behaviour``, ``hue`` and ``value``, one row per seed (e.g.
    :func:`~mirror_analysis.experiments.table1_counts` with ``by=['reading', 'seed']``). If
    it has a ``steps`` column and ``per_steps`` is set, errors are rescaled to that many
    steps (the paper's unit). ``order`` fixes the order of the ``hue`` levels (default: as
    they first appear). Single-seed groups get no error bar.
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
    summary = summarise(frame, value, [hue, "behaviour"]).set_index([hue, "behaviour"])
    words = [w for w in WORDS if w in set(frame["behaviour"])]
    colours = sns.color_palette("colorblind", len(levels))
    fig, ax = plt.subplots(figsize=(2.8 + 0.45 * len(levels) * len(words), 3.6))
    width = 0.8 / max(len(levels), 1)
    x = np.arange(len(words))
    for k, level in enumerate(levels):
        rows = summary.reindex([(level, w) for w in words])
        mean = rows["mean"].to_numpy(float)
        low = (rows["mean"] - rows["ci_low"]).fillna(0.0).to_numpy(float)
        high = (rows["ci_high"] - rows["mean"]).fillna(0.0).to_numpy(float)
        pos = x - 0.4 + width * (k + 0.5)
        ax.bar(pos, mean, width * 0.92, color=colours[k], label=level)
        ax.errorbar(pos, mean, yerr=[low, high], fmt="none", ecolor="k", capsize=3, lw=1)
    ref = np.array([paper[w][0] if w in paper else np.nan for w in words], dtype=float)
    ax.hlines(ref, x - 0.42, x + 0.42, colors="tab:red", linestyles="--", lw=1.2)
    ax.plot(x, ref, "D", color="tab:red", markersize=7, label="paper")
    ax.set_xticks(x)
    ax.set_xticklabels([f"'{w}'" for w in words])
    unit = f" per {per_steps:g} steps" if per_steps is not None and "steps" in data else ""
    ax.set_ylabel(f"{value}{unit}")
    n = int(summary["n"].max()) if len(summary) else 0
    ax.set_title(f"Table 1 by {hue}: mean and 95 % CI over {n} seed(s)")
    top = np.nanmax([*summary["ci_high"].fillna(summary["mean"]).to_numpy(float), *ref, 1.0])
    ax.set_ylim(0.0, 1.1 * top)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), title=hue)
    return fig
