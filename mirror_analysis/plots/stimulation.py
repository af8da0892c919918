"""Figures of the stimulation experiments: dose-response, direct path vs loop, the F6 switch.

Every function takes its long-form table as ``data=`` (seaborn style), returns a
:class:`matplotlib.figure.Figure` and never shows it. Spread is the standard deviation over
the rows of a point (seeds), which is deterministic (no bootstrap).
"""

from __future__ import annotations

from typing import Any

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import seaborn as sns
from matplotlib.figure import Figure

from mirror_analysis._validation import check_table
from mirror_analysis.plots.paper import CMAP


def _panel_grid(
    data: pd.DataFrame, row: str, col: str, size: tuple[float, float]
) -> tuple[Figure, np.ndarray, list[tuple[Any, tuple[int, int], tuple[Any, Any], pd.DataFrame]]]:
    """One panel per (``row``, ``col``) value pair, in order of appearance, shared axes.

    Returns the figure, its axes ``(n_rows, n_cols)`` and the panels as ``(ax, (i, j),
    (row value, col value), rows of data)``.
    """
    rows, cols = list(dict.fromkeys(data[row])), list(dict.fromkeys(data[col]))
    fig, axes = plt.subplots(
        len(rows),
        len(cols),
        figsize=(size[0] * len(cols), size[1] * len(rows)),
        squeeze=False,
        sharex=True,
        sharey=True,
    )
    panels = [
        (axes[i, j], (i, j), (r, c), data[(data[row] == r) & (data[col] == c)])
        for i, r in enumerate(rows)
        for j, c in enumerate(cols)
    ]
    return fig, axes, panels


def plot_dose_response(
    data: pd.DataFrame,
    *,
    value: str = "target_rate",
    x: str = "dose",
    hue: str = "kind",
    col: str = "site",
    row: str = "context",
    thresholds: pd.DataFrame | None = None,
    title: str | None = None,
    ylabel: str | None = None,
    xlabel: str | None = None,
) -> Figure:
    """Dose-response curves: ``value`` against ``x``, one line per ``hue``, panels ``row x col``.

    ``data`` is long form (e.g. one row per seed, set kind, site, context and dose); a line
    is the mean over the rows of each point, the band its standard deviation. With
    ``thresholds`` (columns ``hue, col, row, threshold, status``, as from
    :func:`~mirror_analysis.probing.stimulation.thresholds.dose_thresholds`) the median
    reached threshold of each line is drawn as a dotted vertical line.
    """
    data = check_table(data, [value, x, hue, col, row])
    hues = list(dict.fromkeys(data[hue]))
    palette = dict(zip(hues, sns.color_palette("colorblind", len(hues)), strict=True))
    fig, axes, panels = _panel_grid(data, row, col, (3.6, 2.8))
    for ax, _, (r, c), part in panels:
        part = part.dropna(subset=[value])
        # mean and sd over the rows of each point (seeds), drawn directly: fast and exact
        stats = part.groupby([hue, x], sort=False)[value].agg(["mean", "std"]).reset_index()
        for h, line in stats.groupby(hue, sort=False):
            line = line.sort_values(x)
            xs, mean = line[x].to_numpy(float), line["mean"].to_numpy(float)
            sd = np.nan_to_num(line["std"].to_numpy(float))
            ax.plot(xs, mean, marker="o", ms=4, color=palette[h], label=str(h))
            ax.fill_between(xs, mean - sd, mean + sd, color=palette[h], alpha=0.2, lw=0)
        if thresholds is not None and {hue, col, row, "threshold", "status"} <= set(
            thresholds.columns
        ):
            th = thresholds[
                (thresholds[row] == r)
                & (thresholds[col] == c)
                & (thresholds["status"] == "reached")
            ]
            for h, group in th.groupby(hue):
                if h in palette:
                    ax.axvline(group["threshold"].median(), ls=":", color=palette[h])
        ax.set_title(f"{r}, {c}", fontsize=9)
        ax.set_xlabel(xlabel or x)
        ax.set_ylabel(ylabel or value)
    handles = [plt.Line2D([], [], color=palette[h], marker="o", ms=4) for h in hues]
    axes[0, -1].legend(handles, hues, title=hue, fontsize=7, title_fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_direct_vs_loop(
    data: pd.DataFrame, *, value: str = "per_dose", x: str = "kind", hue: str = "path"
) -> Figure:
    """Bars of the motor change per unit dose for each unit set: direct path, loop, tonic.

    ``data`` is long form (one row per seed, set kind and path); bars are means, error bars
    the standard deviation over seeds.
    """
    data = check_table(data, [value, x, hue])
    fig, ax = plt.subplots(figsize=(7.0, 3.4))
    sns.barplot(
        data=data,
        x=x,
        y=value,
        hue=hue,
        errorbar="sd",
        palette="tab10",
        ax=ax,
        capsize=0.1,
    )
    ax.set_ylabel("max |motor change| per unit dose")
    ax.set_xlabel("stimulated units")
    ax.set_title("Direct path (step 2), loop through the SOM (step 1), both steps")
    ax.legend(fontsize=7, title=None)
    fig.tight_layout()
    return fig


def plot_switch_curves(
    data: pd.DataFrame,
    *,
    value: str = "target_rate",
    x: str = "dose_rel",
    hue: str = "stimulated",
    col: str = "pair",
    col_wrap: int = 3,
) -> Figure:
    """Switch curves: the rate at which the action becomes the other instruction's.

    ``data`` is long form (one row per seed, stimulated set, trial/target pair and dose);
    ``x`` is the relative dose (HM: added activation; SOM: multiples of the switch
    margin).
    """
    data = check_table(data, [value, x, hue, col])
    cols = list(dict.fromkeys(data[col]))
    hues = list(dict.fromkeys(data[hue]))
    palette = dict(zip(hues, sns.color_palette("tab10", len(hues)), strict=True))
    n_cols = min(col_wrap, len(cols))
    n_rows = -(-len(cols) // n_cols)
    fig, axes = plt.subplots(
        n_rows,
        n_cols,
        figsize=(3.6 * n_cols, 3.0 * n_rows),
        squeeze=False,
        sharey=True,
        sharex=True,
    )
    for j, c in enumerate(cols):
        ax = axes.flat[j]
        sns.lineplot(
            data=data[data[col] == c].dropna(subset=[value]),
            x=x,
            y=value,
            hue=hue,
            errorbar="sd",
            marker="o",
            markersize=4,
            palette=palette,
            ax=ax,
            legend=False,
        )
        ax.set_title(str(c), fontsize=9)
        ax.set_xlabel("dose (HM: activation; SOM: x switch margin)", fontsize=8)
        ax.set_ylabel("switch rate" if value == "target_rate" else value)
        ax.set_ylim(-0.03, 1.03)
    for ax in axes.flat[len(cols) :]:
        ax.set_visible(False)
    handles = [plt.Line2D([], [], color=palette[h], marker="o", ms=4) for h in hues]
    fig.legend(handles, hues, loc="lower center", ncol=len(hues), fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    return fig


def plot_survey_maps(
    data: pd.DataFrame,
    shapes: dict[str, tuple[int, int]],
    *,
    value: str = "action_change",
    dose: str = "dose",
) -> Figure:
    """Microstimulation maps: per site, the smallest dose at which a unit alone evokes a change.

    ``data`` is long form (``site, unit, dose, value``, e.g. from
    :func:`~mirror_analysis.probing.stimulation.doses.electrode_survey`, one seed);
    ``shapes`` maps each site to its sheet ``(n_rows, n_cols)``; ``dose`` names the dose
    column (e.g. a relative dose). Each panel has its own scale; units that never evoke one
    are left white.
    """
    data = check_table(data, ["site", "unit", dose, value])
    sites = [s for s in dict.fromkeys(data["site"]) if s in shapes]
    if not sites:
        raise ValueError(f"no site of data is in shapes {sorted(shapes)}")
    fig, axes = plt.subplots(1, len(sites), figsize=(3.6 * len(sites), 3.4), squeeze=False)
    for ax, site in zip(axes[0], sites, strict=True):
        top = float(data.loc[data["site"] == site, dose].max())
        part = data[(data["site"] == site) & data[value].astype(bool)]
        first = part.groupby("unit")[dose].min()
        n_rows, n_cols = shapes[site]
        image = np.full(n_rows * n_cols, np.nan)
        image[first.index.to_numpy(int)] = first.to_numpy(float)
        im = ax.imshow(
            image.reshape(n_rows, n_cols),
            cmap=CMAP + "_r",
            vmin=0.0,
            vmax=top,
            interpolation="nearest",
        )
        ax.set_title(f"{site}: {len(first)} of {n_rows * n_cols} units", fontsize=8)
        ax.set_xticks([])
        ax.set_yticks([])
        fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04, label=f"smallest evoking {dose}")
    fig.suptitle("Single-unit stimulation of the resting network")
    fig.tight_layout()
    return fig


def plot_closed_loop_paths(
    data: pd.DataFrame,
    *,
    x: str = "x",
    y: str = "y",
    row: str = "stimulated",
    col: str = "behaviour",
    units: str = "episode",
) -> Figure:
    """Closed-loop trajectories in the arena plane: one line per episode, panels ``row x col``.

    ``data`` is long form (one row per step of an episode: ``x, y``, the episode id, the
    condition and the behaviour). Each episode keeps its colour across the rows (the same
    start with and without stimulation); its start is a dot.
    """
    data = check_table(data, [x, y, row, col, units])
    episodes = list(dict.fromkeys(data[units]))
    colours = dict(zip(episodes, sns.color_palette("husl", len(episodes)), strict=True))
    fig, _, panels = _panel_grid(data, row, col, (3.8, 3.6))
    for ax, _, (r, c), part in panels:
        for e, path in part.groupby(units, sort=False):
            ax.plot(path[x], path[y], color=colours[e], lw=1.0, alpha=0.85)
            ax.plot(path[x].iloc[0], path[y].iloc[0], "o", color=colours[e], ms=3)
        ax.set_title(f"'{c}' episodes, {row} = {r}", fontsize=9)
        ax.set_xlabel(x)
        ax.set_ylabel(y)
        ax.set_aspect("equal", adjustable="box")
    fig.tight_layout()
    return fig
