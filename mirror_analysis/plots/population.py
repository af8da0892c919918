"""Figures of the population analyses: decoding with chance, RDMs, subspace alignment.

Each function takes the long-form table of its analysis as ``data``
(:mod:`mirror_analysis.probing.population.decoding`, :mod:`~mirror_analysis.probing.population.rsa`,
:mod:`~mirror_analysis.probing.population.subspaces`; any number of seeds; means over seeds are
drawn,
seeds as dots) and returns a :class:`matplotlib.figure.Figure` without showing it.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import seaborn as sns
from matplotlib.figure import Figure

from mirror_analysis._validation import check_table
from mirror_analysis.model.encoding import ACTIONS, WORDS


def _order(values: pd.Series) -> list:
    return list(dict.fromkeys(values))


def plot_decoding(data: pd.DataFrame, *, area: str | None = None) -> Figure:
    """Decoding accuracy per (train, test) condition with its permutation chance.

    One panel per target; groups of bars by test condition, one bar per training condition
    (mean over seeds, seeds as dots); the black tick on each bar is the mean chance level
    (permutation mean) and the grey tick its 95th percentile.
    """
    need = ["seed", "target", "train_condition", "test_condition", "accuracy", "chance_mean"]
    data = check_table(data, need)
    if area is not None:
        data = check_table(data[data["area"] == area], need)
    targets = _order(data["target"])
    trains, tests = _order(data["train_condition"]), _order(data["test_condition"])
    palette = dict(zip(trains, sns.color_palette("colorblind", len(trains)), strict=True))
    fig, axes = plt.subplots(1, len(targets), figsize=(4.2 * len(targets), 3.4), squeeze=False)
    width = 0.8 / len(trains)
    for ax, target in zip(axes[0], targets, strict=True):
        part = data[data["target"] == target]
        for j, train in enumerate(trains):
            for i, test in enumerate(tests):
                cell = part[(part["train_condition"] == train) & (part["test_condition"] == test)]
                if cell.empty:
                    continue
                x = i - 0.4 + width * (j + 0.5)
                ax.bar(
                    x,
                    cell["accuracy"].mean(),
                    width * 0.9,
                    color=palette[train],
                    label=train if i == 0 else None,
                )
                ax.scatter(np.full(len(cell), x), cell["accuracy"], s=6, color="0.2", zorder=3)
                ax.hlines(cell["chance_mean"].mean(), x - width / 2, x + width / 2, color="k")
                if "chance_q95" in cell:
                    ax.hlines(
                        cell["chance_q95"].mean(),
                        x - width / 2,
                        x + width / 2,
                        color="0.5",
                        linestyles="dotted",
                    )
        ax.set_xticks(range(len(tests)), [t.replace("_", " ") for t in tests], fontsize=8)
        ax.set_xlabel("tested on", fontsize=8)
        ax.set_ylim(0, 1.05)
        ax.set_ylabel("decoding accuracy (held-out episodes)", fontsize=8)
        ax.set_title(f"decoding {target}", fontsize=10)
    handles, labels = axes[0][0].get_legend_handles_labels()
    labels = [str(lab).replace("_", " ") for lab in labels]
    n_seeds = int(data["seed"].nunique())
    handles.append(plt.Line2D([], [], color="0.2", marker="o", ls="none", ms=3))
    labels.append("a seed" if n_seeds > 1 else "the seed")
    handles.append(plt.Line2D([], [], color="k"))
    labels.append("chance (permutation mean)")
    if "chance_q95" in data.columns:
        handles.append(plt.Line2D([], [], color="0.5", ls="dotted"))
        labels.append("chance, 95th percentile")
    fig.legend(
        handles,
        labels,
        title="bars: trained on" + (f"\n(mean over {n_seeds} seeds)" if n_seeds > 1 else ""),
        fontsize=7,
        title_fontsize=8,
        loc="center right",
        frameon=False,
    )
    fig.tight_layout(rect=(0, 0, 0.8, 1))
    return fig


def plot_rdms(
    data: pd.DataFrame, *, area: str | None = None, vision: str | None = "execution"
) -> Figure:
    """RDM heatmaps (mean over seeds) of the (behaviour, action) cells, one per condition.

    ``data`` is :func:`~mirror_analysis.probing.population.rsa.condition_rdms` output; with a
    ``pattern`` column, one panel per condition's response RDM, then (``vision`` naming a
    condition) the vision-code RDM of that condition's cells, the model RDM the partial RSA
    controls for (``vision=None``: no such panel).
    """
    data = check_table(data, ["condition", "cell_a", "cell_b", "dissimilarity"])
    if area is not None:
        data = check_table(data[data["area"] == area], ["condition"])
    if "pattern" not in data.columns:
        data = data.assign(pattern="response")
    panels = [
        (c, "response", c) for c in _order(data.loc[data["pattern"] == "response", "condition"])
    ]
    if vision is not None:
        rows = data[(data["pattern"] == "vision") & (data["condition"] == vision)]
        if not rows.empty:
            panels.append((vision, "vision", f"vision code ({vision} cells)"))
    canonical = [f"{b}/{a}" for b in WORDS for a in ACTIONS]
    present = set(data["cell_a"])
    cells = [c for c in canonical if c in present] + sorted(present - set(canonical))
    fig, axes = plt.subplots(1, len(panels), figsize=(3.4 * len(panels) + 0.6, 3.4), squeeze=False)
    for k, (ax, (c, pattern, title)) in enumerate(zip(axes[0], panels, strict=True)):
        part = data[(data["condition"] == c) & (data["pattern"] == pattern)]
        wide = part.pivot_table(index="cell_a", columns="cell_b", values="dissimilarity")
        sns.heatmap(
            wide.loc[cells, cells],
            ax=ax,
            vmin=0,
            vmax=max(1.0, float(data["dissimilarity"].max())),
            cmap="mako_r",
            square=True,
            cbar=k == len(panels) - 1,
            cbar_kws={"label": "1 - Pearson r", "shrink": 0.7},
            xticklabels=True,
            yticklabels=k == 0,
        )
        ax.set_title(title.replace("_", " "), fontsize=9)
        ax.set_xlabel("behaviour/action cell", fontsize=7)
        ax.set_ylabel("behaviour/action cell" if k == 0 else "", fontsize=7)
        ax.tick_params(labelsize=6)
    fig.tight_layout()
    return fig


def plot_alignment(data: pd.DataFrame, *, area: str | None = None) -> Figure:
    """Alignment index of each condition in each other's subspace, against null and ceiling.

    Dots: seeds; bar: mean; grey band: the random-subspace null (mean 5-95 % range over
    seeds); dashed tick: the split-half ceiling of the data condition.
    """
    need = ["condition", "subspace", "alignment", "null_q05", "null_q95", "within"]
    data = check_table(data, need)
    if area is not None:
        data = check_table(data[data["area"] == area], need)
    data = data.assign(pair=data["condition"] + " in\n" + data["subspace"] + " PCs")
    pairs = _order(data["pair"])
    n_seeds = int(data["seed"].nunique()) if "seed" in data.columns else 1
    fig, ax = plt.subplots(figsize=(1.4 * len(pairs) + 3.2, 3.4))
    for i, pair in enumerate(pairs):
        cell = data[data["pair"] == pair]
        ax.bar(
            i,
            cell["alignment"].mean(),
            0.5,
            color=sns.color_palette("colorblind")[0],
            label=("alignment" + (f" (mean over {n_seeds} seeds)" if n_seeds > 1 else ""))
            if i == 0
            else None,
        )
        # the null range in front of the bar, translucent, so that both stay visible
        ax.fill_between(
            [i - 0.4, i + 0.4],
            cell["null_q05"].mean(),
            cell["null_q95"].mean(),
            facecolor="0.6",
            alpha=0.45,
            edgecolor="0.35",
            zorder=2,
            label="random subspaces, 5-95 %" if i == 0 else None,
        )
        ax.scatter(
            np.full(len(cell), i),
            cell["alignment"],
            s=8,
            color="0.15",
            zorder=3,
            label=("a seed" if n_seeds > 1 else "the seed") if i == 0 else None,
        )
        ax.hlines(
            cell["within"].mean(),
            i - 0.35,
            i + 0.35,
            color="k",
            linestyles="dashed",
            zorder=3,
            label="split-half ceiling" if i == 0 else None,
        )
    ax.set_xticks(range(len(pairs)), [p.replace("_", " ") for p in pairs], fontsize=7)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("alignment index")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    fig.tight_layout()
    return fig
