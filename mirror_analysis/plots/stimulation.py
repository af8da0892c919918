"""Figures of the stimulation experiments: dose-response, direct path vs loop, the F6 switch.

Every function takes its long-form table as ``data=`` (seaborn style), returns a
:class:`matplotlib.figure.Figure` and never shows it. Lines are means over seeds; bands and
error bars are the report's 95 % interval over seeds (:mod:`mirror_analysis.plots.intervals`:
Student-t, on the logit scale of [0, 1] for rates, so a band never leaves [0, 1]), none for
one seed. Unit sets that are the same units (every measure identical at every point, e.g.
the canonical sets when every unit of each motor field is canonical) are drawn once, with
both names. Set kinds, sites and contexts are named in words (:data:`SET_LABELS`,
:data:`SITE_LABELS`, :data:`CONTEXT_LABELS`).
"""

from __future__ import annotations

from typing import Any

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import seaborn as sns
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from mirror_analysis._validation import check_table
from mirror_analysis.plots.intervals import (
    RATE_BOUNDS,
    draw_band,
    draw_errorbars,
    seed_intervals,
)

#: The stimulated unit sets of the F5 experiment in words.
SET_LABELS = {
    "canonical": "canonical units of a motor field",
    "field": "every unit of a motor field",
    "mirror": "visual mirror units, size-matched",
    "mirror_all": "every visual mirror unit",
    "mirror_class": "every mirror unit",
    "random": "random units, size-matched",
}
#: The stimulation sites in words.
SITE_LABELS = {
    "HM.both": "HM, both steps (tonic)",
    "HM.r1": "HM, step 1 only (loop via SOM)",
    "HM.r2": "HM, step 2 only (direct path)",
    "SOM.distance": "SOM (distance lowered)",
}
#: The stimulation contexts in words.
CONTEXT_LABELS = {"rest": "resting network", "trials": "trial states"}
#: Markers of successive lines, so that lines lying on each other stay told apart.
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")


def _draw_curves(ax, summary, hue: str, x: str, markers: dict, palette: dict) -> None:
    """One line per ``hue`` level of ``summary`` (:func:`seed_intervals` rows) over ``x``,
    with its interval band (none where one seed)."""
    for h in markers:
        line = summary[summary[hue] == h].sort_values(x)
        if line.empty:
            continue
        xs = line[x].to_numpy(float)
        ax.plot(xs, line["mean"], marker=markers[h], ms=3.5, color=palette[h])
        draw_band(ax, xs, line["ci_low"], line["ci_high"], color=palette[h])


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


def same_sets(data: pd.DataFrame, hue: str) -> dict[Any, list[Any]]:
    """The ``hue`` levels whose rows are identical in every other column (the same units
    stimulated), grouped: first level -> every level of its group, in order of appearance."""
    groups: dict[Any, list[Any]] = {}
    signatures: dict[Any, pd.DataFrame] = {}
    rest = [c for c in data.columns if c != hue]
    for level in dict.fromkeys(data[hue]):
        rows = data.loc[data[hue] == level, rest]
        rows = rows.sort_values(rest, kind="stable").reset_index(drop=True)
        for first, sig in signatures.items():
            if sig.shape == rows.shape and sig.equals(rows):
                groups[first].append(level)
                break
        else:
            signatures[level] = rows
            groups[level] = [level]
    return groups


def _set_name(levels: list[Any], labels: dict[str, str] = SET_LABELS) -> str:
    """One legend entry for the levels of one group: their names joined by '='."""
    return " = ".join(labels.get(str(h), str(h)) for h in levels)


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
    bounds: tuple[float, float] | None = RATE_BOUNDS,
) -> Figure:
    """Dose-response curves: ``value`` against ``x``, one line per ``hue``, panels ``row x col``.

    ``data`` is long form (e.g. one row per seed, set kind, site, context and dose); a line
    is the mean over seeds at each point, the band its 95 % interval over seeds (with
    ``bounds``, default that of a rate, on the logit scale of that range, inside it; none
    with one seed). Levels of ``hue`` whose rows are identical are drawn once, named
    together. With ``thresholds`` (columns ``hue, col, row, threshold, status``, as from
    :func:`~mirror_analysis.probing.stimulation.thresholds.dose_thresholds`) the median
    threshold of each line over the seeds that reach it is drawn as a dotted vertical line.
    Kinds, sites and contexts are named in words where :data:`SET_LABELS`,
    :data:`SITE_LABELS` and :data:`CONTEXT_LABELS` know them.
    """
    data = check_table(data, [value, x, hue, col, row])
    groups = same_sets(data, hue)
    hues = list(groups)
    palette = dict(zip(hues, sns.color_palette("colorblind", len(hues)), strict=True))
    markers = {h: MARKERS[k % len(MARKERS)] for k, h in enumerate(hues)}
    data = data[data[hue].isin(hues)]
    fig, _, panels = _panel_grid(data, row, col, (3.4, 2.7))
    n_seeds = int(data["seed"].nunique()) if "seed" in data.columns else 1
    dotted = False
    for ax, _, (r, c), part in panels:
        _draw_curves(ax, seed_intervals(part, value, [hue, x], bounds), hue, x, markers, palette)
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
                    ax.axvline(group["threshold"].median(), ls=":", color=palette[h], lw=1.4)
                    dotted = True
        ax.set_title(f"{CONTEXT_LABELS.get(str(r), r)}: {SITE_LABELS.get(str(c), c)}", fontsize=8)
        ax.set_xlabel(xlabel or x, fontsize=8)
        ax.set_ylabel(ylabel or value, fontsize=8)
        ax.tick_params(labelsize=7)
        if bounds is not None:
            ax.set_ylim(bounds[0] - 0.03 * np.ptp(bounds), bounds[1] + 0.03 * np.ptp(bounds))
    handles = [plt.Line2D([], [], color=palette[h], marker=markers[h], ms=4) for h in hues]
    names = [_set_name(groups[h]) for h in hues]
    if n_seeds > 1:
        handles.append(Patch(color="0.6", alpha=0.4))
        names.append(f"95 % interval over {n_seeds} seeds")
    if dotted:
        handles.append(plt.Line2D([], [], color="0.3", ls=":", lw=1.4))
        names.append("median threshold over the seeds\nreaching it (fitted rate 0.5)")
    fig.legend(
        handles,
        names,
        title="stimulated units" + ("" if n_seeds > 1 else " (one seed: no interval)"),
        fontsize=7,
        title_fontsize=8,
        loc="center left",
        bbox_to_anchor=(1.0, 0.5),
        frameon=False,
    )
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def plot_direct_vs_loop(
    data: pd.DataFrame, *, value: str = "per_dose", x: str = "kind", hue: str = "path"
) -> Figure:
    """Bars of the motor change per unit dose for each unit set: direct path, loop, tonic.

    ``data`` is long form (one row per seed, set kind and path); bars are means over seeds,
    error bars the 95 % Student-t interval over seeds (none with one seed). Kinds whose
    rows are identical (the same units) are drawn once, named together.
    """
    data = check_table(data, [value, x, hue])
    groups = same_sets(data, x)
    kinds = list(groups)
    paths = list(dict.fromkeys(data[hue]))
    palette = dict(zip(paths, sns.color_palette("tab10", len(paths)), strict=True))
    summary = seed_intervals(data[data[x].isin(kinds)], value, [x, hue])
    n_seeds = int(data["seed"].nunique()) if "seed" in data.columns else 1
    fig, ax = plt.subplots(figsize=(1.25 * len(kinds) + 2.6, 3.6))
    width = 0.8 / max(len(paths), 1)
    for j, path in enumerate(paths):
        rows = summary[summary[hue] == path].set_index(x).reindex(kinds)
        pos = np.arange(len(kinds)) - 0.4 + width * (j + 0.5)
        mean = rows["mean"].to_numpy(float)
        ax.bar(pos, mean, width * 0.92, color=palette[path], label=str(path))
        draw_errorbars(ax, pos, mean, rows["ci_low"], rows["ci_high"], capsize=2, lw=1)
    ax.set_xticks(np.arange(len(kinds)))
    ax.set_xticklabels(
        [_set_name(groups[k]).replace(" = ", " =\n").replace(", ", ",\n") for k in kinds],
        fontsize=7,
    )
    ax.set_ylabel("largest |motor change| per unit current", fontsize=8)
    ax.set_xlabel("stimulated units", fontsize=8)
    ax.set_title(
        "Direct path (step 2), loop through the SOM (step 1), both steps\n"
        + (f"mean over {n_seeds} seeds, 95 % interval" if n_seeds > 1 else "one seed: no interval"),
        fontsize=9,
    )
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
    bounds: tuple[float, float] | None = RATE_BOUNDS,
) -> Figure:
    """Switch curves: the rate at which the action becomes the other instruction's.

    ``data`` is long form (one row per seed, stimulated set, trial/target pair and dose);
    ``x`` is the relative dose (HM: current into the net input; SOM: multiples of the
    switch margin). Lines are means over seeds, bands the 95 % interval over seeds (with
    ``bounds``, default that of a rate, on the logit scale of that range; none for one seed).
    Sets whose rows are identical (the same units) are drawn once, named together.
    """
    data = check_table(data, [value, x, hue, col])
    cols = list(dict.fromkeys(data[col]))
    groups = same_sets(data, hue)
    hues = list(groups)
    data = data[data[hue].isin(hues)]
    palette = dict(zip(hues, sns.color_palette("tab10", len(hues)), strict=True))
    markers = {h: MARKERS[k % len(MARKERS)] for k, h in enumerate(hues)}
    n_seeds = int(data["seed"].nunique()) if "seed" in data.columns else 1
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
        summary = seed_intervals(data[data[col] == c], value, [hue, x], bounds)
        _draw_curves(ax, summary, hue, x, markers, palette)
        ax.set_title(str(c), fontsize=9)
        ax.set_xlabel("dose (HM: current; SOM: switch margins)", fontsize=8)
        ax.set_ylabel("switch rate" if value == "target_rate" else value, fontsize=8)
        ax.tick_params(labelsize=7)
        ax.set_ylim(-0.03, 1.03)
    for ax in axes.flat[len(cols) :]:
        ax.set_visible(False)
    handles = [plt.Line2D([], [], color=palette[h], marker=markers[h], ms=4) for h in hues]
    names = [" = ".join(_switch_label(g) for g in groups[h]) for h in hues]
    if n_seeds > 1:
        handles.append(Patch(color="0.6", alpha=0.4))
        names.append(f"95 % interval over {n_seeds} seeds")
    else:
        handles.append(plt.Line2D([], [], color="none"))
        names.append("one seed: no interval")
    fig.legend(
        handles, names, loc="lower center", ncol=min(4, len(names)), fontsize=7, frameon=False
    )
    fig.tight_layout(rect=(0, 0.05 + 0.03 * (len(names) // 4), 1, 1))
    return fig


def _switch_label(name: Any) -> str:
    """A switch experiment's set in words: 'HM word units @ HM.r1' -> 'HM: units
    preferring the word, step 1 only (loop via SOM)'."""
    text = str(name)
    area, _, rest = text.partition(" ")
    kind, _, site = rest.partition(" units @ ")
    kind = kind.removesuffix(" units")
    words = {
        "word": "the word's units" if area == "SOM" else "units preferring the word",
        "random": "random units, size-matched",
        "recruited": "units the word recruits in these trials",
    }
    if kind not in words:
        return text
    out = f"{area}: {words[kind]}"
    return out + (f", {SITE_LABELS.get(site, site).removeprefix('HM, ')}" if site else "")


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
    up to the largest dose are left white (a panel where none does says so).
    """
    data = check_table(data, ["site", "unit", dose, value])
    sites = [s for s in dict.fromkeys(data["site"]) if s in shapes]
    if not sites:
        raise ValueError(f"no site of data is in shapes {sorted(shapes)}")
    fig, axes = plt.subplots(1, len(sites), figsize=(3.6 * len(sites), 3.6), squeeze=False)
    for ax, site in zip(axes[0], sites, strict=True):
        top = float(data.loc[data["site"] == site, dose].max())
        part = data[(data["site"] == site) & data[value].astype(bool)]
        first = part.groupby("unit")[dose].min()
        n_rows, n_cols = shapes[site]
        image = np.full(n_rows * n_cols, np.nan)
        image[first.index.to_numpy(int)] = first.to_numpy(float)
        im = ax.imshow(
            np.ma.masked_invalid(image.reshape(n_rows, n_cols)),
            # a colour map that never reaches white: white is the units that change nothing
            cmap=plt.get_cmap("viridis").with_extremes(bad="white"),
            vmin=0.0,
            vmax=top,
            interpolation="nearest",
        )
        name = SITE_LABELS.get(str(site), str(site))
        ax.set_title(
            f"{name}\n{len(first)} of {n_rows * n_cols} units change the action", fontsize=8
        )
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_xlabel(f"{n_rows} x {n_cols} sheet", fontsize=7)
        if first.empty:
            ax.text(
                0.5,
                0.5,
                f"no single unit changes\nthe action up to {top:g}",
                transform=ax.transAxes,
                ha="center",
                va="center",
                fontsize=8,
                color="0.3",
            )
        unit = "switch margins" if str(site).startswith("SOM") else "current"
        bar = fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04)
        bar.set_label(f"smallest dose changing\nthe action ({unit})", fontsize=8)
        bar.ax.tick_params(labelsize=7)
    fig.suptitle("Single-unit stimulation of the resting network (white: no change)", fontsize=10)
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
    condition and the behaviour). Drawn as the arena figures are: ``x`` (the distance from
    the front wall) downward, ``y`` across (positive to the left), the front wall at the
    top. Each episode keeps its colour across the rows (the same start with and without
    stimulation); its start is a dot, its end a square.
    """
    data = check_table(data, [x, y, row, col, units])
    episodes = list(dict.fromkeys(data[units]))
    colours = dict(zip(episodes, sns.color_palette("husl", len(episodes)), strict=True))
    fig, axes, panels = _panel_grid(data, row, col, (3.8, 3.8))
    for ax, _, (r, c), part in panels:
        for e, path in part.groupby(units, sort=False):
            ax.plot(path[y], path[x], color=colours[e], lw=1.0, alpha=0.85)
            ax.plot(path[y].iloc[0], path[x].iloc[0], "o", color=colours[e], ms=3.5)
            ax.plot(path[y].iloc[-1], path[x].iloc[-1], "s", color=colours[e], ms=3, mfc="none")
        ax.axhline(0.0, color="0.3", lw=2)
        if isinstance(r, (bool, np.bool_)):
            condition = "stimulated" if r else "not stimulated"
        else:
            condition = f"{row} = {r}"
        ax.set_title(f"'{c}' episodes, {condition}", fontsize=9)
        ax.set_xlabel(f"{y} (units; 1 unit = 3 cm)", fontsize=8)
        ax.set_ylabel(f"{x}: distance from the front wall (units)", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.set_aspect("equal", adjustable="box")
    first = axes.flat[0]
    if not first.xaxis_inverted():
        first.invert_xaxis()
    if not first.yaxis_inverted():
        first.invert_yaxis()
    handles = [
        plt.Line2D([], [], color="0.3", marker="o", ls="none", ms=4),
        plt.Line2D([], [], color="0.3", marker="s", mfc="none", ls="none", ms=4),
        plt.Line2D([], [], color="0.3", lw=2),
    ]
    names = ["start", "end", "front wall (x = 0)"]
    fig.legend(handles, names, loc="lower center", ncol=3, fontsize=7, frameon=False)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    return fig
