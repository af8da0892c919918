"""Figures of the time-resolved views (:mod:`mirror_analysis.probing.views`).

Each function takes the long-form table of its view as ``data`` (any number of seeds),
returns a :class:`matplotlib.figure.Figure` and never shows it. With several seeds, lines
are means over seeds and bands their 95 % Student-t intervals (seeds are the subjects;
:func:`mirror_analysis.stats.summary.summarise` of each seed's mean). Time courses and tuning
curves also take a summary over seeds (columns ``mean, ci_low, ci_high`` in place of
``value``, e.g. the report's ``analyses.table1.summarise_over_seeds``), drawn as given.
Views that live in one seed's own space (rasters, PCA trajectories) draw one seed. The
model has rates, not spikes: heatmaps and time courses show activations.
"""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import seaborn as sns
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from mpl_toolkits.axes_grid1 import make_axes_locatable

from mirror_analysis._validation import check_table
from mirror_analysis.model.encoding import WORDS
from mirror_analysis.plots.intervals import draw_band
from mirror_analysis.plots.maps import ACTION_COLOURS, BEHAVIOUR_COLOURS, _one_seed
from mirror_analysis.plots.paper import CMAP
from mirror_analysis.plots.units import CLASS_COLOURS
from mirror_analysis.probing.units.classes import CLASSES
from mirror_analysis.probing.views.frames import ALL
from mirror_analysis.stats.summary import summarise

#: Colour of the whole population (:data:`mirror_analysis.probing.views.frames.ALL`).
ALL_COLOUR = "0.15"
#: Line styles of the conditions in trajectories, time courses and tuning curves.
CONDITION_STYLES = {"observation": "-", "execution": "--", "vision_only": ":"}
#: The recording conditions in words.
CONDITION_NAMES = {
    "observation": "observation",
    "execution": "execution",
    "vision_only": "vision only",
}
#: The events of the time courses in words.
EVENT_NAMES = {"onset": "behaviour onset", "action_change": "teacher's action change"}
#: Axis labels of the robot's state variables (the arena's units; 1 unit = 3 cm).
FEATURE_LABELS = {
    "x": "x: distance from the front wall (units)",
    "y": "y (units)",
    "phi": "phi (rad; 0: facing the front wall)",
}


def _n_seeds(frame: pd.DataFrame) -> int:
    """How many seeds a summary (its ``n``) or a long-form table (its ``seed``) holds."""
    if "n" in frame.columns and {"mean", "ci_low"} <= set(frame.columns):
        return int(frame["n"].max()) if len(frame) else 0
    return int(frame["seed"].nunique()) if "seed" in frame.columns else 1


def _band_key(n_seeds: int) -> tuple[list, list[str]]:
    """The legend entry of the bands: the interval over ``n_seeds`` seeds, or none."""
    from matplotlib.patches import Patch

    if n_seeds > 1:
        return [Patch(color="0.6", alpha=0.4)], [f"95 % interval over {n_seeds} seeds"]
    return [plt.Line2D([], [], color="none")], ["one seed: no interval"]


def _present(values: pd.Series, order: Sequence[str]) -> list[str]:
    """The values present, in ``order`` first, then the others in order of appearance."""
    seen = list(dict.fromkeys(values.astype(str)))
    return [v for v in order if v in seen] + [v for v in seen if v not in order]


def _population_order(values: pd.Series) -> list[str]:
    return _present(values, (ALL, *CLASSES))


def _colour(name: str) -> str:
    """A population's line colour: the class colours, with unmodulated units (pale on the
    sheet maps) in a grey that shows on white."""
    if name == ALL:
        return ALL_COLOUR
    return "0.55" if name == "unmodulated" else CLASS_COLOURS.get(name, "0.5")


def _over_seeds(frame: pd.DataFrame, by: list[str], value: str = "value") -> pd.DataFrame:
    """Mean and 95 % interval over seeds per group ``by``: taken as given when ``frame`` is
    already a summary over seeds (columns ``mean, ci_low, ci_high``), else the Student-t
    interval of each seed's mean ``value`` (NaN values left out; one seed: no interval)."""
    if {"mean", "ci_low", "ci_high"} <= set(frame.columns):
        return frame.dropna(subset=["mean"])
    data = frame if "seed" in frame.columns else frame.assign(seed=0)
    data = data[np.isfinite(data[value].to_numpy(np.float64))]
    if data.empty:
        raise ValueError(f"data has no finite {value!r} to draw")
    per_seed = data.groupby([*by, "seed"], sort=False, observed=True)[value].mean()
    return summarise(per_seed.reset_index(), value, by)


def _band(ax, x: np.ndarray, rows: pd.DataFrame, colour, style: str = "-", label=None) -> None:
    """A mean line and, where defined, its interval as a band."""
    order = np.argsort(x)
    x = x[order]
    ax.plot(x, rows["mean"].to_numpy()[order], color=colour, ls=style, lw=1.4, label=label)
    low, high = rows["ci_low"].to_numpy()[order], rows["ci_high"].to_numpy()[order]
    draw_band(ax, x, low, high, color=colour)


def plot_time_courses(
    data: pd.DataFrame, *, behaviour: str = ALL, area: str | None = None
) -> Figure:
    """Event-aligned time courses: one panel per (event, population), one line per condition.

    ``data`` is :func:`mirror_analysis.probing.views.time_courses.time_courses` output;
    ``behaviour``
    chooses the episodes' behaviour (:data:`~mirror_analysis.probing.views.frames.ALL`: every
    one). Lines are means over seeds, bands 95 % intervals over seeds; the dotted line marks
    the event (lag 0).
    """
    need = ["event", "behaviour", "condition", "cls", "lag"]
    frame = check_table(data, need)
    if area is not None:
        frame = check_table(frame[frame["area"] == area], need, f"data of area {area!r}")
    frame = frame[frame["behaviour"].astype(str) == behaviour]
    if frame.empty:
        raise ValueError(f"data has no rows of behaviour {behaviour!r}")
    summary = _over_seeds(frame, ["event", "cls", "condition", "lag"])
    events = _present(summary["event"], ("onset", "action_change"))
    pops = _population_order(summary["cls"])
    conditions = _present(summary["condition"], tuple(CONDITION_STYLES))
    palette = dict(zip(conditions, sns.color_palette("colorblind", len(conditions)), strict=True))
    styles = {c: CONDITION_STYLES.get(c, "-") for c in conditions}
    fig, axes = plt.subplots(
        len(events),
        len(pops),
        figsize=(2.4 * len(pops) + 0.8, 2.3 * len(events) + 0.6),
        squeeze=False,
        sharex=True,
    )
    for i, event in enumerate(events):
        for j, pop in enumerate(pops):
            ax = axes[i, j]
            part = summary[(summary["event"] == event) & (summary["cls"] == pop)]
            for c in conditions:
                rows = part[part["condition"] == c]
                if len(rows):
                    _band(ax, rows["lag"].to_numpy(float), rows, palette[c], styles[c], label=c)
            ax.axvline(0, color="0.5", ls=":", lw=1)
            name = "all units" if pop == ALL else pop
            ax.set_title(
                f"{name}, {EVENT_NAMES.get(event, event.replace('_', ' '))}",
                fontsize=8,
                color=_colour(pop),
            )
            ax.tick_params(labelsize=7)
            if i == len(events) - 1:
                ax.set_xlabel("steps from the event", fontsize=8)
            if j == 0:
                ax.set_ylabel("mean HM activation", fontsize=8)
    handles = [plt.Line2D([], [], color=palette[c], ls=styles[c]) for c in conditions]
    names = [CONDITION_NAMES.get(c, c) for c in conditions]
    handles.append(plt.Line2D([], [], color="0.5", ls=":", lw=1))
    names.append("the event (step 0)")
    extra, labels = _band_key(_n_seeds(summary))
    fig.legend(handles + extra, names + labels, loc="lower center", ncol=len(names) + 1, fontsize=7)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    return fig


def plot_raster(
    data: pd.DataFrame, *, seed: int | None = None, vmax: float | None = None
) -> Figure:
    """Unit x step heatmaps of one seed, one panel per condition (strong = dark).

    ``data`` is :func:`mirror_analysis.probing.views.rasters.unit_raster` output (rows: units in
    their
    ``order``, with a strip of their class and of their preferred label at the left) or
    :func:`mirror_analysis.probing.views.rasters.class_raster` output (rows: class populations).
    Columns are steps; thin lines separate episodes, labelled with their behaviour.
    """
    frame = _one_seed(check_table(data, ["condition", "order", "t", "episode", "value"]), seed)
    conditions = _present(frame["condition"], ("observation", "execution"))
    n_rows, n_t = int(frame["order"].max()) + 1, int(frame["t"].max()) + 1
    top = float(frame["value"].max()) if vmax is None else float(vmax)
    height = min(9.0, 1.2 + 0.05 * n_rows) if "unit" in frame.columns else 2.2
    fig, axes = plt.subplots(
        1, len(conditions), figsize=(4.6 * len(conditions) + 0.8, height), squeeze=False
    )
    for ax, condition in zip(axes[0], conditions, strict=True):
        part = frame[frame["condition"] == condition]
        image = np.full((n_rows, n_t), np.nan)
        image[part["order"].to_numpy(int), part["t"].to_numpy(int)] = part["value"].to_numpy()
        im = ax.imshow(image, aspect="auto", cmap=CMAP, vmin=0.0, vmax=top, interpolation="nearest")
        steps = part.drop_duplicates("t").sort_values("t")
        starts = np.flatnonzero(
            np.r_[True, steps["episode"].to_numpy()[1:] != steps["episode"].to_numpy()[:-1]]
        )
        for s in starts[1:]:
            ax.axvline(s - 0.5, color="tab:red", lw=0.6)
        if "behaviour" in steps.columns:
            for s in starts:
                ax.text(s, -0.6, str(steps["behaviour"].iloc[s]), fontsize=6, va="bottom")
        ax.set_title(f"{condition}", fontsize=9, pad=10)
        ax.set_xlabel("step (episodes in order)", fontsize=8)
        ax.tick_params(labelsize=7)
        rows = part.drop_duplicates("order").sort_values("order")
        if "unit" in part.columns:
            _unit_strips(ax, rows)
        else:
            ax.set_yticks(range(len(rows)), rows["cls"].astype(str), fontsize=7)
        bar = fig.colorbar(im, ax=ax, fraction=0.03, pad=0.02)
        bar.set_label("HM activation", fontsize=8)
        bar.ax.tick_params(labelsize=7)
    if "unit" in frame.columns:
        _strip_legend(fig, frame)
        fig.tight_layout(rect=(0, 0.1, 1, 1))
    else:
        fig.tight_layout()
    return fig


def _strip_legend(fig: Figure, frame: pd.DataFrame) -> None:
    """The key of a unit raster's strips: its classes and its preferred labels."""
    from matplotlib.patches import Patch

    classes = _present(frame["cls"].dropna(), CLASSES)
    handles = [Patch(color=CLASS_COLOURS.get(c, "0.85"), label=c) for c in classes]
    if "preferred" in frame.columns:
        colours = {**BEHAVIOUR_COLOURS, **ACTION_COLOURS}
        prefs = _present(frame["preferred"].dropna(), tuple(dict.fromkeys((*WORDS, *colours))))
        handles += [Patch(color=colours.get(str(p), "0.85"), label=f"prefers '{p}'") for p in prefs]
    fig.legend(
        handles=handles,
        loc="lower center",
        ncol=len(handles),
        fontsize=7,
        frameon=False,
        title="strips: class ('class'), preferred behaviour in execution ('pref.')",
        title_fontsize=7,
    )


def _unit_strips(ax, rows: pd.DataFrame) -> None:
    """Class and preferred-label colour strips left of a unit raster."""
    ax.set_yticks([])
    ax.set_ylabel(f"units ({len(rows)})", fontsize=8)
    divider = make_axes_locatable(ax)
    strips = [("cls", lambda c: to_rgb(CLASS_COLOURS.get(str(c), "0.85")))]
    if "preferred" in rows.columns:
        colours = {**BEHAVIOUR_COLOURS, **ACTION_COLOURS}
        strips.append(("preferred", lambda p: to_rgb(colours.get(str(p), "0.85"))))
    for column, colour in strips:
        if column not in rows.columns:
            continue
        strip = divider.append_axes("left", size="4%", pad=0.03)
        strip.imshow(
            np.array([[colour(v)] for v in rows[column]]), aspect="auto", interpolation="nearest"
        )
        strip.set_xticks([0], ["class" if column == "cls" else "pref."], fontsize=6, rotation=90)
        strip.set_yticks([])


def plot_trajectories(
    data: pd.DataFrame, *, seed: int | None = None, components: tuple[int, int] = (1, 2)
) -> Figure:
    """Mean population trajectories of one seed in its shared PC plane, one panel per area.

    ``data`` is :func:`mirror_analysis.probing.views.time_courses.population_trajectories` output:
    one colour per behaviour, one line style per condition (observation solid, execution dashed); a
    dot marks the onset (step 0), a cross the last step drawn.
    """
    need = ["area", "condition", "behaviour", "step", "component", "value"]
    frame = _one_seed(check_table(data, need), seed)
    a, b = components
    areas = _present(frame["area"], ("HM", "SOM"))
    fig, axes = plt.subplots(1, len(areas), figsize=(4.0 * len(areas), 3.8), squeeze=False)
    for ax, area in zip(axes[0], areas, strict=True):
        part = frame[frame["area"] == area]
        wide = part.pivot_table(
            index=["condition", "behaviour", "step"],
            columns="component",
            values="value",
            observed=True,
        )
        if a not in wide.columns or b not in wide.columns:
            raise ValueError(f"data of area {area!r} lacks component {a} or {b}")
        for (condition, behaviour), line in wide.groupby(level=[0, 1], sort=False):
            line = line.sort_index(level="step")
            colour = BEHAVIOUR_COLOURS.get(str(behaviour), "0.4")
            style = CONDITION_STYLES.get(str(condition), "-.")
            ax.plot(line[a], line[b], color=colour, ls=style, lw=1.3)
            ax.plot(line[a].iloc[0], line[b].iloc[0], "o", color=colour, ms=4)
            ax.plot(line[a].iloc[-1], line[b].iloc[-1], "x", color=colour, ms=5)
        explained = part.drop_duplicates("component").set_index("component").get("explained")
        for axis, k in ((ax.set_xlabel, a), (ax.set_ylabel, b)):
            share = f" ({explained[k]:.0%})" if explained is not None and k in explained else ""
            axis(f"PC{k}{share}", fontsize=8)
        ax.set_title(f"{area}: observation and execution in one PCA space", fontsize=8)
        ax.tick_params(labelsize=7)
    handles = [plt.Line2D([], [], color=BEHAVIOUR_COLOURS[w], label=w) for w in WORDS]
    handles += [
        plt.Line2D([], [], color="0.3", ls=s, label=CONDITION_NAMES.get(c, c))
        for c, s in CONDITION_STYLES.items()
        if c in set(frame["condition"].astype(str))
    ]
    handles += [
        plt.Line2D([], [], color="0.3", marker="o", ls="none", ms=4, label="onset (step 0)"),
        plt.Line2D([], [], color="0.3", marker="x", ls="none", ms=5, label="last step drawn"),
    ]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=7)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    return fig


def plot_tuning_curves(data: pd.DataFrame, *, hue: str | None = None) -> Figure:
    """Tuning curves: one panel per (condition, feature), one line per ``hue``.

    ``data`` is :func:`mirror_analysis.probing.views.tuning.tuning_curves` output (``hue`` default
    ``'unit'``) or class means of it (a ``cls`` column; ``hue`` default ``'cls'``), with
    ``centre`` the bin centres. Lines are means over seeds, bands 95 % intervals over seeds.
    """
    frame = check_table(data, ["condition", "feature", "centre"])
    hue = hue or ("cls" if "cls" in frame.columns else "unit")
    frame = check_table(frame, [hue])
    summary = _over_seeds(frame, ["condition", "feature", hue, "centre"])
    conditions = _present(summary["condition"], ("vision_only", "execution", "observation"))
    features = _present(summary["feature"], ("x", "y", "phi"))
    names = _population_order(summary[hue]) if hue == "cls" else list(dict.fromkeys(summary[hue]))
    if hue == "cls":
        palette = {n: _colour(n) for n in names}
    else:
        palette = dict(zip(names, sns.color_palette("husl", len(names)), strict=True))
    fig, axes = plt.subplots(
        len(conditions),
        len(features),
        figsize=(3.2 * len(features), 2.5 * len(conditions) + 0.5),
        squeeze=False,
    )
    for i, condition in enumerate(conditions):
        for j, feature in enumerate(features):
            ax = axes[i, j]
            part = summary[(summary["condition"] == condition) & (summary["feature"] == feature)]
            for name in names:
                rows = part[part[hue] == name]
                if len(rows):
                    _band(ax, rows["centre"].to_numpy(float), rows, palette[name])
            ax.set_title(f"{CONDITION_NAMES.get(condition, condition)}: {feature}", fontsize=8)
            ax.set_xlabel(FEATURE_LABELS.get(feature, feature), fontsize=8)
            ax.tick_params(labelsize=7)
            if j == 0:
                ax.set_ylabel("mean HM activation", fontsize=8)
    handles = [plt.Line2D([], [], color=palette[n]) for n in names]
    labels = ["all units" if n == ALL else str(n) for n in names]
    extra, band = _band_key(_n_seeds(summary))
    fig.legend(
        handles + extra,
        labels + band,
        loc="lower center",
        ncol=min(len(names) + 1, 8),
        fontsize=7,
    )
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    return fig


def plot_observation_execution(
    data: pd.DataFrame,
    *,
    x: str = "execution",
    y: str = "observation_increment",
    seeds: Sequence[int] | None = None,
) -> Figure:
    """Each unit's observation response against its execution response, by class.

    ``data`` is :func:`mirror_analysis.probing.views.tuning.observation_execution` output; ``x`` and
    ``y`` name two of its tests. Dots are units (of every seed, or of ``seeds``), coloured by
    class; dashed lines mark zero and the diagonal.
    """
    frame = check_table(data, ["test", "unit", "value"])
    frame = frame if "seed" in frame.columns else frame.assign(seed=0)
    if seeds is not None:
        frame = frame[frame["seed"].isin(list(seeds))]
    if "cls" not in frame.columns:
        frame = frame.assign(cls=None)
    wide = frame.pivot_table(
        index=["seed", "unit"], columns="test", values="value", observed=True
    ).reset_index()
    for test in (x, y):
        if test not in wide.columns:
            raise ValueError(f"data has no test {test!r}; it has {sorted(set(frame['test']))}")
    cls = frame.drop_duplicates(["seed", "unit"]).set_index(["seed", "unit"])["cls"]
    wide["cls"] = cls.reindex(pd.MultiIndex.from_frame(wide[["seed", "unit"]])).to_numpy()
    fig, ax = plt.subplots(figsize=(4.6, 4.2))
    order = _present(wide["cls"].dropna(), CLASSES)
    for name in ["unmodulated", *[c for c in order if c != "unmodulated"]]:
        rows = wide[wide["cls"].astype(str) == name]
        if len(rows):
            ax.scatter(rows[x], rows[y], s=6, color=_colour(name), label=name, alpha=0.8)
    rest = wide[wide["cls"].isna()]
    if len(rest):
        ax.scatter(rest[x], rest[y], s=6, color="0.6", label="no class", alpha=0.8)
    lo = float(np.nanmin(wide[[x, y]].to_numpy()))
    hi = float(np.nanmax(wide[[x, y]].to_numpy()))
    ax.plot([lo, hi], [lo, hi], color="0.5", ls="--", lw=0.8, label="equal responses")
    ax.axhline(0, color="0.7", lw=0.6, label="zero")
    ax.axvline(0, color="0.7", lw=0.6)
    ax.set_xlabel(f"{x.replace('_', ' ')} response", fontsize=8)
    ax.set_ylabel(f"{y.replace('_', ' ')} response", fontsize=8)
    n = int(wide["seed"].nunique())
    ax.set_title("HM units of one seed" if n < 2 else f"HM units of {n} seeds", fontsize=9)
    ax.legend(fontsize=7, markerscale=2)
    fig.tight_layout()
    return fig
