"""Figures of the unit classification (:mod:`mirror_analysis.probing.units`).

Each function takes its long-form table as ``data`` (seaborn style), returns a
:class:`matplotlib.figure.Figure` and never shows it. Classes have fixed categorical
colours (:data:`CLASS_COLOURS`), the same in every figure.
"""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import seaborn as sns
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from mirror_analysis._validation import check_table
from mirror_analysis.model.encoding import ACTIONS
from mirror_analysis.probing.units.classes import CLASSES, DEFINITIONS, PREVIOUS_CLASSES
from mirror_analysis.probing.units.congruence import CONGRUENCE

CLASS_COLOURS = {
    "mirror": "#1b9e77",
    "canonical": "#d95f02",
    "purely_motor": "#e6ab02",
    "visual": "#7570b3",
    "unmodulated": "#e0e0e0",
    "execution_only": "#a6761d",
    "observation_only": "#b3a9d9",
}
#: Every class of both definitions, in table order.
ALL_CLASSES = tuple(dict.fromkeys((*CLASSES, *PREVIOUS_CLASSES)))
#: Contour colours of the four motor units' receptive fields.
FIELD_COLOURS = dict(zip(ACTIONS, ("black", "tab:red", "tab:blue", "gold"), strict=True))
DEFINITION_LABELS = {
    "field": "field's definitions (per cell)",
    "previous": "previous definitions (pooled)",
}


def _definitions(frame: pd.DataFrame) -> list[str]:
    present = set(frame["definition"])
    return [o for o in DEFINITIONS if o in present] + sorted(present - set(DEFINITIONS))


def plot_class_map(
    data: pd.DataFrame, *, seeds: Sequence[int] | None = None, max_seeds: int = 5
) -> Figure:
    """The unit classes on the HM sheet: one panel per (definition, seed).

    ``data`` is the frame of :func:`~mirror_analysis.probing.units.classes.classify_units` (columns
    ``seed, definition, row, col, cls``). If it has ``rf_<action>`` columns, each motor
    unit's receptive field is outlined in its colour. Each row of panels (a definition) has
    its own key at its right: the classes of that definition and the outlines.
    """
    frame = check_table(data, ["seed", "definition", "row", "col", "cls"])
    chosen = sorted(set(frame["seed"]))[:max_seeds] if seeds is None else list(seeds)
    obs = _definitions(frame)
    cmap = ListedColormap([CLASS_COLOURS[c] for c in ALL_CLASSES])
    fig, axes = plt.subplots(
        len(obs),
        len(chosen),
        figsize=(2.3 * len(chosen) + 2.3, 2.4 * len(obs) + 0.5),
        squeeze=False,
    )
    fields = [a for a in ACTIONS if f"rf_{a}" in frame.columns]
    shape = (int(frame["row"].max()) + 1, int(frame["col"].max()) + 1)
    for i, o in enumerate(obs):
        for j, seed in enumerate(chosen):
            ax = axes[i, j]
            g = frame[(frame["definition"] == o) & (frame["seed"] == seed)]
            ax.set_xticks([])
            ax.set_yticks([])
            if len(g) == 0:
                ax.set_axis_off()
                continue
            image = np.full(shape, np.nan)
            image[g["row"], g["col"]] = [ALL_CLASSES.index(c) for c in g["cls"]]
            ax.imshow(
                image, cmap=cmap, vmin=-0.5, vmax=len(ALL_CLASSES) - 0.5, interpolation="nearest"
            )
            for a in fields:
                mask = np.zeros(shape)
                mask[g["row"], g["col"]] = g[f"rf_{a}"].to_numpy(float)
                if mask.any():
                    ax.contour(mask, levels=[0.5], colors=FIELD_COLOURS[a], linewidths=0.9)
            ax.set_title(f"seed {seed}", fontsize=8)
            if j == 0:
                ax.set_ylabel(DEFINITION_LABELS.get(o, o).replace(" (", "\n("), fontsize=8)
        present = set(frame.loc[frame["definition"] == o, "cls"])
        handles = [Patch(color=CLASS_COLOURS[c], label=c) for c in ALL_CLASSES if c in present]
        if i == 0:
            handles += [
                plt.Line2D([], [], color=FIELD_COLOURS[a], label=f"RF of '{a}'") for a in fields
            ]
        axes[i, -1].legend(
            handles=handles,
            loc="center left",
            bbox_to_anchor=(1.04, 0.5),
            fontsize=7,
            frameon=False,
            title="class (fill)" if i else "class (fill); motor RF (outline)",
            title_fontsize=7,
        )
    fig.suptitle(f"HM (F5) unit classes on the {shape[0]} x {shape[1]} sheet", fontsize=10)
    fig.tight_layout()
    return fig


def plot_class_proportions(data: pd.DataFrame, *, value: str = "fraction") -> Figure:
    """Class proportions with and without the teacher's motor input across seeds.

    ``data`` is :func:`~mirror_analysis.probing.units.tables.class_proportions` (``seed,
    observation, cls`` and ``value``): bars are the mean over seeds, dots the seeds.
    """
    frame = check_table(data, ["seed", "definition", "cls", value])
    frame = frame.dropna(subset=[value])
    order = [c for c in ALL_CLASSES if c in set(frame["cls"])]
    hue_order = _definitions(frame)
    palette = dict(zip(hue_order, ("0.35", "0.75", "0.55"), strict=False))
    fig, ax = plt.subplots(figsize=(5.5, 3.4))
    sns.barplot(
        data=frame,
        x="cls",
        y=value,
        hue="definition",
        order=order,
        hue_order=hue_order,
        palette=palette,
        errorbar=None,
        ax=ax,
    )
    sns.stripplot(
        data=frame,
        x="cls",
        y=value,
        hue="definition",
        order=order,
        hue_order=hue_order,
        dodge=True,
        jitter=False,
        palette={o: "k" for o in hue_order},
        size=3,
        legend=False,
        ax=ax,
    )
    for tick, cls in zip(ax.get_xticklabels(), order, strict=True):
        tick.set_color(CLASS_COLOURS[cls] if cls != "unmodulated" else "0.4")
        tick.set_rotation(30)
        tick.set_horizontalalignment("right")
        tick.set_fontsize(8)
    ax.set_xlabel("")
    ax.set_ylabel("fraction of HM units" if value == "fraction" else value)
    n = frame["seed"].nunique()
    ax.set_title(
        "Unit classes of one seed"
        if n < 2
        else f"Unit classes: bars, mean over {n} seeds; dots, seeds",
        fontsize=9,
    )
    handles, _ = ax.get_legend_handles_labels()
    ax.legend(handles, [DEFINITION_LABELS.get(o, o) for o in hue_order], fontsize=7)
    return fig


def plot_overlap(data: pd.DataFrame, *, bins: int = 30) -> Figure:
    """Histogram of the per-unit recognition-performance overlap index, by class.

    ``data`` is the frame of :func:`~mirror_analysis.probing.units.classes.classify_units`
    (``observation,
    cls, overlap``); one panel per observation condition, units with an undefined index
    (constant activity) left out.
    """
    frame = check_table(data, ["definition", "cls", "overlap"]).dropna(subset=["overlap"])
    if len(frame) == 0:
        raise ValueError("data has no unit with a defined overlap index")
    obs = _definitions(frame)
    fig, axes = plt.subplots(1, len(obs), figsize=(4.2 * len(obs), 3.2), squeeze=False)
    edges = np.linspace(-1.0, 1.0, int(bins) + 1)
    for ax, o in zip(axes[0], obs, strict=True):
        g = frame[frame["definition"] == o]
        sns.histplot(
            data=g,
            x="overlap",
            hue="cls",
            hue_order=[c for c in ALL_CLASSES if c in set(g["cls"])],
            palette=CLASS_COLOURS,
            bins=edges,
            multiple="stack",
            element="step",
            ax=ax,
        )
        ax.set_title(DEFINITION_LABELS.get(o, o), fontsize=9)
        ax.set_xlabel("overlap index (Pearson r over steps)", fontsize=8)
        n = int(g["seed"].nunique()) if "seed" in g.columns else 1
        ax.set_ylabel(
            "HM units" + (f" (stacked; {n} seeds pooled)" if n > 1 else " (stacked)"), fontsize=8
        )
        legend = ax.get_legend()
        if legend is not None:
            legend.set_title("class")
    fig.suptitle(
        "Recognition-performance overlap per unit:\ncorrelation over steps of the observation "
        "r and the execution r2",
        fontsize=9,
    )
    fig.tight_layout()
    return fig


def plot_congruence(data: pd.DataFrame) -> Figure:
    """Mirror units per congruence category against the state-matched null.

    ``data`` is :func:`~mirror_analysis.probing.units.congruence.congruence_counts` (``by, states,
    category, count, null_mean, null_low, null_high``; several seeds allowed): one panel per
    (tuning variable, states); bars are the mean count over seeds, diamonds the mean null
    count with its 95 % range.
    """
    frame = check_table(
        data, ["by", "states", "category", "count", "null_mean", "null_low", "null_high"]
    )
    states = [s for s in ("all", "ambiguous") if s in set(frame["states"])]
    bys = [b for b in ("action", "behaviour") if b in set(frame["by"])]
    fig, axes = plt.subplots(
        len(bys), len(states), figsize=(3.6 * len(states), 2.8 * len(bys)), squeeze=False
    )
    x = np.arange(len(CONGRUENCE))
    for i, by in enumerate(bys):
        for j, st in enumerate(states):
            ax = axes[i, j]
            g = frame[(frame["states"] == st) & (frame["by"] == by)]
            m = g.groupby("category")[["count", "null_mean", "null_low", "null_high"]]
            m = m.mean().reindex(CONGRUENCE)
            ax.bar(x, m["count"], color=CLASS_COLOURS["mirror"], label="mirror units")
            # a skewed null can put a percentile beyond the mean: clip the bars at zero
            err = np.clip(
                [m["null_mean"] - m["null_low"], m["null_high"] - m["null_mean"]], 0, None
            )
            ax.errorbar(
                x,
                m["null_mean"],
                yerr=err,
                fmt="D",
                color="k",
                ms=5,
                capsize=3,
                label="state-matched null: mean, 2.5-97.5 %",
            )
            ax.set_xticks(x)
            ax.set_xticklabels(CONGRUENCE, fontsize=8)
            ax.set_title(f"by {by}; {st} states", fontsize=8)
            if j == 0:
                n = int(g["seed"].nunique()) if "seed" in g.columns else 1
                ax.set_ylabel("mirror units" + (f" (mean over {n} seeds)" if n > 1 else ""))
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Congruence of mirror units (Gallese et al. 1996)", fontsize=10)
    fig.tight_layout()
    return fig
