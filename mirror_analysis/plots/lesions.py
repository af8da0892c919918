"""Figures of the lesion experiments and of the error tables.

Each function takes its long-form table as ``data`` (seaborn style), returns a
:class:`matplotlib.figure.Figure` and never shows it. With a ``seed`` column, seeds are the
subjects: lines are means over seeds and intervals are the report's 95 % intervals over
seeds (:mod:`mirror_analysis.plots.intervals`: Student-t, on the logit scale of the range
for the raw scores, errors per 1000 steps in [0, 1000] and accuracies in [0, 1]); one seed
has no interval.
"""

from __future__ import annotations

from typing import Any

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import seaborn as sns
from matplotlib.figure import Figure

from mirror_analysis._validation import check_table
from mirror_analysis.model.encoding import ACTIONS, WORDS
from mirror_analysis.plots.intervals import draw_errorbars, seed_intervals
from mirror_analysis.plots.paper import CMAP, recognition_heatmap
from mirror_analysis.probing.lesions.scoring import METRICS, TESTS

LABELS = {
    "performance": "Table 1 errors per 1000 steps",
    "recognition": "recognition accuracy",
}
#: The range of each test's raw score (its interval is taken on the logit scale of it).
BOUNDS = {"performance": (0.0, 1000.0), "recognition": (0.0, 1.0)}
#: The lesioned sets in words.
LESION_LABELS = {
    "motor_rf": "motor RFs (every unit in a motor unit's field)",
    "canonical": "canonical units",
    "mirror": "mirror units",
    "intact": "intact network",
}


def _with_seed(frame: pd.DataFrame) -> pd.DataFrame:
    return frame if "seed" in frame.columns else frame.assign(seed=0)


def _chance_lines(ax, chance: pd.DataFrame | None, test: str, behaviour: str, style: str) -> None:
    if chance is None:
        return
    rows = chance[(chance["test"] == test) & (chance["behaviour"] == behaviour)]
    if len(rows):
        ax.axhline(float(rows["value"].mean()), color="k", ls=style, lw=1, label="chance")


def plot_ablation_curves(
    data: pd.DataFrame,
    *,
    chance: pd.DataFrame | None = None,
    behaviour: str = "all",
    random: str = "random",
) -> Figure:
    """Ablation curves: random orders as a band, targeted orders as lines.

    Parameters
    ----------
    data
        :func:`mirror_analysis.probing.lesions.curves.ablation_curves` output (``order, repeat,
        fraction, test, behaviour, value``; ``seed`` optional).
    chance
        :func:`mirror_analysis.probing.lesions.scoring.chance_levels` output, drawn dashed.
    behaviour
        Which behaviour's scores to show (``'all'``: every step).
    random
        The name of the random orders.

    Returns
    -------
    matplotlib.figure.Figure
        One panel per test: the band spans the random curves (all orders and seeds), its
        line is their mean; each targeted order is the mean over seeds.
    """
    frame = _with_seed(
        check_table(data, ["order", "repeat", "fraction", "test", "behaviour", "value"])
    )
    frame = frame[frame["behaviour"] == behaviour]
    if len(frame) == 0:
        raise ValueError(f"data has no rows of behaviour {behaviour!r}")
    tests = [t for t in TESTS if t in set(frame["test"])]
    fig, axes = plt.subplots(1, len(tests), figsize=(5.2 * len(tests), 3.8), squeeze=False)
    targeted = [o for o in dict.fromkeys(frame["order"]) if o != random]
    palette = dict(zip(targeted, sns.color_palette("tab10", len(targeted)), strict=False))
    for ax, test in zip(axes[0], tests, strict=True):
        part = frame[frame["test"] == test]
        rnd = part[part["order"] == random]
        if len(rnd):
            band = rnd.groupby("fraction")["value"].agg(["min", "max", "mean"]).reset_index()
            ax.fill_between(
                band["fraction"],
                band["min"],
                band["max"],
                color="0.8",
                lw=0,
                label=f"{random} orders: range over orders and seeds",
            )
            ax.plot(
                band["fraction"], band["mean"], color="0.45", lw=2, label=f"{random} orders: mean"
            )
        lines = part[part["order"] != random]
        if len(lines):
            mean = lines.groupby(["order", "fraction"], sort=False)["value"].mean().reset_index()
            sns.lineplot(
                data=mean,
                x="fraction",
                y="value",
                hue="order",
                palette=palette,
                marker="o",
                markersize=4,
                ax=ax,
                errorbar=None,
            )
        _chance_lines(ax, chance, test, behaviour, "--")
        ax.set_xlabel("fraction of HM units ablated")
        ax.set_xlim(0, 1)
        _label_panel(ax, test, behaviour)
    _one_legend(fig, axes[0])
    return fig


def _one_legend(fig: Figure, axes: Any, title: str | None = None) -> None:
    """The panels' legends as one legend below the figure (every entry once)."""
    entries: dict[str, Any] = {}
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            entries.setdefault(label, handle)
        if ax.get_legend() is not None:
            ax.get_legend().remove()
    fig.tight_layout(rect=(0, 0.1 + 0.03 * (len(entries) // 4), 1, 1))
    fig.legend(
        list(entries.values()),
        list(entries),
        loc="lower center",
        ncol=min(4, len(entries)),
        fontsize=7,
        frameon=False,
        title=title,
        title_fontsize=7,
    )


def _label_panel(ax: Any, test: str, behaviour: str) -> None:
    """Axis label, range (accuracies in [0, 1]), title and legend of one test's panel."""
    ax.set_ylabel(LABELS[test])
    if METRICS[test] == "accuracy":
        ax.set_ylim(0, 1.02)
    which = "every behaviour" if behaviour == "all" else f"'{behaviour}'"
    ax.set_title(f"{test} ({which})", fontsize=9)
    ax.legend(fontsize=7, loc="best")


def plot_class_lesions(
    data: pd.DataFrame,
    *,
    chance: pd.DataFrame | None = None,
    behaviour: str = "all",
) -> Figure:
    """Class lesions beside size-matched random lesions, one panel per test.

    Parameters
    ----------
    data
        :func:`mirror_analysis.probing.lesions.dissociation.class_lesions` output (``kind, lesion,
        test, behaviour, value``; ``seed`` optional): random controls are averaged per seed first.
    chance
        :func:`mirror_analysis.probing.lesions.scoring.chance_levels` output, drawn dotted.
    behaviour
        Which behaviour's scores to show.

    Returns
    -------
    matplotlib.figure.Figure
        Bars: mean over seeds with the 95 % interval over seeds on the logit scale of the
        score's range (:data:`BOUNDS`; none for one seed); dashed line: the intact network.
    """
    frame = _with_seed(check_table(data, ["kind", "lesion", "test", "behaviour", "value"]))
    frame = frame[frame["behaviour"] == behaviour]
    if len(frame) == 0:
        raise ValueError(f"data has no rows of behaviour {behaviour!r}")
    per_seed = frame.groupby(["seed", "kind", "lesion", "test"], sort=False)["value"].mean()
    per_seed = per_seed.reset_index()
    summary = pd.concat(
        [
            seed_intervals(part, "value", ["test", "kind", "lesion"], BOUNDS.get(test))
            for test, part in per_seed.groupby("test", sort=False)
        ],
        ignore_index=True,
    )
    n_seeds = int(per_seed["seed"].nunique())
    lesions = [x for x in dict.fromkeys(frame.loc[frame["kind"] == "class", "lesion"])]
    kinds = [k for k in ("class", "random") if k in set(frame["kind"])]
    tests = [t for t in TESTS if t in set(frame["test"])]
    fig, axes = plt.subplots(
        1,
        len(tests),
        figsize=(max(4.5, 1.1 * len(lesions) + 2) * len(tests) / 1.4, 3.8),
        squeeze=False,
    )
    width = 0.8 / max(len(kinds), 1)
    colours = {"class": "0.25", "random": "0.7"}
    for ax, test in zip(axes[0], tests, strict=True):
        part = summary[summary["test"] == test]
        for j, kind in enumerate(kinds):
            rows = part[part["kind"] == kind].set_index("lesion").reindex(lesions)
            x = np.arange(len(lesions)) + (j - (len(kinds) - 1) / 2) * width
            mean = rows["mean"].to_numpy(float)
            label = "the whole set lesioned" if kind == "class" else "size-matched random sets"
            ax.bar(x, mean, width=width, color=colours[kind], label=label)
            bars = draw_errorbars(ax, x, mean, rows["ci_low"], rows["ci_high"], capsize=3)
            if bars is not None and j == 0:
                bars.set_label(f"95 % interval over {n_seeds} seeds")
        intact = part[part["kind"] == "intact"]
        if len(intact):
            ax.axhline(
                float(intact["mean"].mean()), color="tab:blue", ls="--", lw=1, label="intact"
            )
        _chance_lines(ax, chance, test, behaviour, ":")
        ax.set_xticks(np.arange(len(lesions)))
        ax.set_xticklabels(
            [LESION_LABELS.get(str(x), str(x)).replace(" (", "\n(") for x in lesions],
            fontsize=7,
        )
        ax.set_xlabel("lesioned set", fontsize=8)
        _label_panel(ax, test, behaviour)
    if n_seeds < 2:
        fig.suptitle("one seed: no interval", fontsize=9)
    _one_legend(fig, axes[0])
    return fig


#: How each kind of set lesion is drawn in :func:`plot_dissociation`.
KIND_STYLES = {
    "class": ("the whole set", "0.15", "-", "o"),
    "random": ("size-matched random sets", "0.6", "--", "s"),
    "matched": ("random subsets, size-matched to the other class", "tab:red", ":", "^"),
}


def plot_dissociation(data: pd.DataFrame) -> Figure:
    """The class x test interaction of set lesions: deficits in both tests, one panel per set.

    Parameters
    ----------
    data
        :func:`mirror_analysis.probing.lesions.dissociation.lesion_deficits` output (``kind, lesion,
        performance_deficit, recognition_deficit``; ``seed`` optional).

    Returns
    -------
    matplotlib.figure.Figure
        Per set: the deficit (0 intact, 1 chance) in performance and in recognition after
        lesioning the whole set, after size-matched random sets and, where drawn, after
        random subsets of the set (mean over seeds, random draws averaged per seed first;
        95 % t intervals). Crossing lines are a double dissociation. Sets that are empty
        (``n_units`` 0) are not drawn.
    """
    need = ["kind", "lesion", "performance_deficit", "recognition_deficit"]
    frame = _with_seed(check_table(data, need))
    if "n_units" in frame.columns:  # an empty set was not lesioned: nothing to draw
        frame = frame[frame["n_units"] > 0]
    lesions = list(dict.fromkeys(frame.loc[frame["kind"] == "class", "lesion"]))
    if not lesions:
        raise ValueError("data has no rows of kind 'class': nothing to draw")
    long = frame.melt(
        id_vars=["seed", "kind", "lesion"],
        value_vars=["performance_deficit", "recognition_deficit"],
        var_name="test",
        value_name="deficit",
    ).dropna(subset=["deficit"])
    long["test"] = long["test"].str.replace("_deficit", "", regex=False)
    per_seed = long.groupby(["seed", "kind", "lesion", "test"], sort=False)["deficit"].mean()
    summary = seed_intervals(per_seed.reset_index(), "deficit", ["lesion", "kind", "test"])
    n_seeds = int(long["seed"].nunique())
    fig, axes = plt.subplots(
        1, len(lesions), figsize=(3.3 * len(lesions) + 0.6, 3.6), squeeze=False, sharey=True
    )
    x = np.arange(len(TESTS))
    for ax, lesion in zip(axes[0], lesions, strict=True):
        part = summary[summary["lesion"] == lesion]
        for kind, (label, colour, style, marker) in KIND_STYLES.items():
            rows = part[part["kind"] == kind].set_index("test").reindex(list(TESTS))
            if rows["mean"].isna().all():
                continue
            mean = rows["mean"].to_numpy(float)
            ax.plot(x, mean, color=colour, ls=style, marker=marker, label=label)
            draw_errorbars(ax, x, mean, rows["ci_low"], rows["ci_high"], ecolor=colour, capsize=3)
        ax.axhline(0.0, color="tab:blue", lw=0.8, ls="--", label="0: intact")
        ax.axhline(1.0, color="k", lw=0.8, ls=":", label="1: chance")
        ax.set_xticks(x)
        ax.set_xticklabels(list(TESTS))
        ax.set_xlim(-0.4, len(TESTS) - 0.6)
        ax.set_title(LESION_LABELS.get(str(lesion), str(lesion)), fontsize=8)
    axes[0][0].set_ylabel("deficit (0 intact, 1 chance)")
    fig.suptitle(
        "one seed: no interval"
        if n_seeds < 2
        else f"mean over {n_seeds} seeds, error bars: 95 % Student-t interval",
        fontsize=9,
    )
    legend: dict[str, Any] = {}
    for ax in axes[0]:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            legend.setdefault(label, handle)
    axes[0][0].legend(list(legend.values()), list(legend), fontsize=7, loc="best")
    fig.tight_layout()
    return fig


def plot_field_lesions(data: pd.DataFrame, *, value: str = "deficit") -> Figure:
    """The 4 x 4 table of receptive-field lesions as a heat map (mean over seeds).

    Parameters
    ----------
    data
        :func:`mirror_analysis.probing.lesions.performance.action_deficits` output (``field, action,
        deficit``; ``seed`` optional): rows are the lesioned motor unit's field, columns the
        teacher's action whose errors per 1000 steps changed.
    value
        The column to show.

    Returns
    -------
    matplotlib.figure.Figure
        A diverging map centred on 0 (no change from intact), annotated with the means.
    """
    frame = check_table(data, ["field", "action", value])
    wide = frame.pivot_table(index="field", columns="action", values=value, aggfunc="mean")
    wide = wide.reindex(index=list(ACTIONS), columns=list(ACTIONS))
    cells = np.abs(wide.to_numpy(float))
    top = float(np.nanmax(cells)) if np.isfinite(cells).any() else 0.0
    top = top if top > 0 else 1.0
    fig, ax = plt.subplots(figsize=(4.6, 3.9))
    sns.heatmap(
        wide,
        ax=ax,
        annot=True,
        fmt=".0f",
        cmap="RdBu_r",
        vmin=-top,
        vmax=top,
        square=True,
        cbar_kws={"label": "errors per 1000 steps, lesioned - intact"},
        annot_kws={"fontsize": 8},
    )
    ax.set_xlabel("teacher's action (errors counted)")
    ax.set_ylabel("lesioned receptive field")
    fig.tight_layout()
    return fig


def _groups(frame: pd.DataFrame, by: str | None) -> list:
    """The values of ``by`` in order of appearance, the intact network first."""
    if by is None:
        return [None]
    values = list(dict.fromkeys(frame[by]))
    return sorted(values, key=lambda v: v != "intact")


def _group_title(group: Any) -> str:
    return "" if group is None else LESION_LABELS.get(str(group), str(group)).split(" (")[0]


def plot_action_confusion(
    data: pd.DataFrame, *, value: str = "rate", by: str | None = None
) -> Figure:
    """The confusion over behaviour x motor unit: one teacher x student heat map per behaviour.

    ``data`` is :func:`mirror_analysis.reproduction.error_tables.action_confusion` (or
    :func:`~mirror_analysis.reproduction.error_tables.table1_error_tables`) output; cells are means
    over
    any other rows (seeds). ``value`` is ``'rate'`` (each teacher row sums to 1) or
    ``'per_1000'``/``'count'``. With ``by`` (e.g. ``'lesion'``), one row of maps per value,
    the intact network first. Rows of an action the teacher never takes in a behaviour are
    blank; one colour bar serves every map.
    """
    frame = check_table(data, ["behaviour", "teacher_action", "student_action", value])
    if by is not None and by not in frame.columns:
        raise ValueError(f"data lacks the column {by!r}; it has {list(frame.columns)}")
    behaviours = [w for w in WORDS if w in set(frame["behaviour"])]
    groups = _groups(frame, by)
    fig, axes = plt.subplots(
        len(groups),
        len(behaviours),
        figsize=(2.9 * len(behaviours) + 1.0, 2.7 * len(groups) + 0.3),
        squeeze=False,
    )
    vmax = 1.0 if value == "rate" else float(np.nanmax(frame[value].to_numpy(float))) or 1.0
    last = len(groups) - 1
    for i, (row, group) in enumerate(zip(axes, groups, strict=True)):
        part = frame if group is None else frame[frame[by] == group]
        for j, (ax, behaviour) in enumerate(zip(row, behaviours, strict=True)):
            rows = part[part["behaviour"] == behaviour]
            wide = rows.pivot_table(
                index="teacher_action", columns="student_action", values=value, aggfunc="mean"
            )
            wide = wide.reindex(index=list(ACTIONS), columns=list(ACTIONS))
            sns.heatmap(
                wide,
                ax=ax,
                annot=True,
                fmt=".2f" if value == "rate" else ".0f",
                cmap=CMAP,
                vmin=0.0,
                vmax=vmax,
                cbar=False,
                square=True,
                annot_kws={"fontsize": 7},
            )
            title = f"'{behaviour}'" if group is None else f"{_group_title(group)}: '{behaviour}'"
            ax.set_title(title, fontsize=9)
            ax.set_xlabel("student's action" if i == last else "", fontsize=8)
            ax.set_ylabel("teacher's action" if j == 0 else "", fontsize=8)
            ax.tick_params(labelsize=7)
            if i != last:
                ax.set_xticklabels([])
            if j != 0:
                ax.set_yticklabels([])
    mappable = plt.cm.ScalarMappable(cmap=CMAP, norm=plt.Normalize(0.0, vmax))
    bar = fig.colorbar(mappable, ax=axes.ravel().tolist(), fraction=0.025, pad=0.02)
    label = {"rate": "share of the teacher's action's steps", "per_1000": "per 1000 steps"}
    bar.set_label(label.get(value, value), fontsize=8)
    return fig


def plot_recognition_errors(
    data: pd.DataFrame, *, value: str = "fraction", by: str | None = "lesion"
) -> Figure:
    """Recognition error tables: behaviour x recognised word, one heat map per ``by`` value.

    ``data`` is the confusion of
    :func:`mirror_analysis.reproduction.error_tables.recognition_error_tables`
    (``behaviour, recognised, value``); cells are means over other rows (seeds). The intact
    network comes first; one colour bar serves every map.
    """
    frame = check_table(data, ["behaviour", "recognised", value])
    if by is not None and by not in frame.columns:
        raise ValueError(f"data lacks the column {by!r}; it has {list(frame.columns)}")
    groups = _groups(frame, by)
    fig, axes = plt.subplots(1, len(groups), figsize=(2.8 * len(groups) + 1.2, 3.0), squeeze=False)
    for j, (ax, group) in enumerate(zip(axes[0], groups, strict=True)):
        rows = frame if group is None else frame[frame[by] == group]
        recognition_heatmap(ax, rows, value, cbar=False, fontsize=7)
        ax.set_title(_group_title(group), fontsize=9)
        ax.tick_params(labelsize=7)
        if j:
            ax.set_ylabel("")
            ax.set_yticklabels([])
    if value == "fraction":
        mappable = plt.cm.ScalarMappable(cmap=CMAP, norm=plt.Normalize(0.0, 1.0))
        bar = fig.colorbar(mappable, ax=list(axes[0]), fraction=0.025, pad=0.02)
        bar.set_label("share of the behaviour's steps", fontsize=8)
    return fig
