"""Figures of the paper (Fig. 3-6) and of the reproduction (Table 1 bars, confusion map).

Every function returns a :class:`matplotlib.figure.Figure` and never shows it; the caller
chooses the backend (scripts and tests use Agg). :func:`save_figure` writes a PNG
atomically and closes the figure. Strong activations and weights are dark (``'Greys'``),
as in the paper.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import seaborn as sns
from matplotlib.figure import Figure

from mirror_analysis._validation import as_float_array, check_table
from mirror_analysis.model.config import CodeConfig
from mirror_analysis.model.encoding import (
    ACTIONS,
    WORDS,
    encode_motor,
    encode_vision,
    word_patterns,
)
from mirror_analysis.model.layout import N_PHONEME_FEATURES, N_PHONEME_ROWS
from mirror_analysis.plots.intervals import draw_errorbars, seed_intervals
from mirror_analysis.reproduction.table1 import PAPER_TABLE1

CMAP = "Greys"


def save_figure(fig: Figure, path: str | os.PathLike[str], *, dpi: int = 120) -> Path:
    """Write ``fig`` as a PNG at ``path`` atomically (temporary file, then rename); close it."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    os.close(fd)
    try:
        fig.savefig(tmp, format="png", dpi=dpi, bbox_inches="tight")
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    finally:
        plt.close(fig)
    return target


def sheet(ax: Any, image: np.ndarray, title: str, vmax: float | None = None) -> Any:
    """Draw one 2-D sheet (HM or SOM area, a field) on ``ax``, strong = dark."""
    im = ax.imshow(image, cmap=CMAP, vmin=0.0, vmax=vmax, interpolation="nearest")
    ax.set_title(title, fontsize=8)
    ax.set_xticks([])
    ax.set_yticks([])
    return im


# -- Fig. 3: input codes ------------------------------------------------------------------
def plot_input_codes(
    config: CodeConfig | None = None,
    example: tuple[float, float, float] = (10.0, -5.0, 0.5),
) -> Figure:
    """Fig. 3: an example state's x, y, phi population codes, the word patterns, the motor codes.

    Axes: three bar plots (x, y, phi of ``example``), three 4 x 20 word images and one
    4 x 4 image of the motor unit patterns (one row per action): 7 axes.
    """
    codes = config if config is not None else CodeConfig()
    v = encode_vision(*example, codes)
    parts = {
        "x": v[: codes.n_x],
        "y": v[codes.n_x : codes.n_x + codes.n_y],
        "phi": v[codes.n_x + codes.n_y :],
    }
    fig = plt.figure(figsize=(10, 4.8))
    grid = fig.add_gridspec(3, 3, width_ratios=[1.3, 1, 1])
    for row, (name, code) in enumerate(parts.items()):
        ax = fig.add_subplot(grid[row, 0])
        ax.bar(np.arange(len(code)), code, color="0.3", width=0.9)
        ax.set_ylim(0, codes.vision_peak * 1.1)
        ax.set_ylabel(f"{name} input", fontsize=8)
        ax.set_xticks([0, len(code) - 1], ["1", str(len(code))], fontsize=7)
        ax.tick_params(labelsize=7)
    ax.set_xlabel("input unit (population code)", fontsize=8)
    fig.axes[0].set_title(
        f"vision: x={example[0]:g}, y={example[1]:g}, phi={example[2]:g}", fontsize=9
    )
    patterns = word_patterns(codes)
    vmax = float(patterns.max())
    for k, word in enumerate(WORDS):
        ax = fig.add_subplot(grid[k, 1])
        sheet(ax, patterns[k].reshape(N_PHONEME_ROWS, N_PHONEME_FEATURES), f"'{word}'", vmax)
        ax.set_ylabel("phoneme", fontsize=7)
    ax.set_xlabel(f"phonetic feature (1-{N_PHONEME_FEATURES}); black: active", fontsize=7)
    ax = fig.add_subplot(grid[:, 2])
    sheet(ax, encode_motor(list(ACTIONS), codes), "motor input of each action", codes.motor_value)
    ax.set_yticks(range(len(ACTIONS)))
    ax.set_yticklabels(ACTIONS, fontsize=8)
    ax.set_xticks(range(len(ACTIONS)))
    ax.set_xticklabels(ACTIONS, fontsize=7, rotation=45)
    ax.set_xlabel(f"motor unit (black: {codes.motor_value:g}, white: 0)", fontsize=8)
    fig.suptitle("Network inputs (cf. paper Fig. 3)")
    return fig


# -- Fig. 4: receptive fields -------------------------------------------------------------
def motor_fields(net: Any) -> np.ndarray:
    """Each motor unit's field on the HM sheet: its row of ``W_td``, ``(4, n_rows, n_cols)``."""
    W = np.asarray(net.hm.W_td, dtype=np.float64)[net.layout.motor]
    return W.reshape(len(ACTIONS), *net.hm.grid_shape)


def plot_motor_fields(net: Any) -> Figure:
    """Fig. 4a: the four motor units' receptive fields on the HM sheet (strong = dark)."""
    fields = motor_fields(net)
    top = float(fields.max()) if fields.max() > 0 else None
    fig, axes = plt.subplots(1, len(ACTIONS), figsize=(2.4 * len(ACTIONS) + 0.8, 2.8))
    for ax, unit, field in zip(axes, ACTIONS, fields, strict=True):
        im = sheet(ax, field, unit, top)
    rows, cols = fields.shape[1:]
    axes[0].set_ylabel(f"HM sheet ({rows} x {cols} units)", fontsize=8)
    bar = fig.colorbar(im, ax=list(axes), fraction=0.02, pad=0.02)
    bar.set_label("top-down weight W_td\n(HM unit -> motor unit)", fontsize=8)
    fig.suptitle("Motor units' receptive fields on the HM area (cf. Fig. 4a)")
    return fig


def plot_som_fields(net: Any, units: Sequence[int], *, contour_level: float = 0.5) -> Figure:
    """Fig. 4b: the SOM units' weights onto the HM sheet, motor fields as contours.

    Each panel shows ``som.W[unit, hidden]`` on the HM sheet; each motor unit's field is
    outlined where it reaches ``contour_level`` of its own maximum, so the overlap between
    a SOM unit's field and a motor unit's field is visible.
    """
    units = [int(u) for u in units]
    if not units:
        raise ValueError("units is empty: name at least one SOM unit")
    n = net.som.n_units
    for u in units:
        if not 0 <= u < n:
            raise ValueError(f"SOM unit {u} is not on the {n}-unit map")
    if not 0.0 < contour_level < 1.0:
        raise ValueError(f"contour_level must lie in (0, 1), got {contour_level!r}")
    fields = motor_fields(net)
    colours = dict(zip(ACTIONS, ("tab:red", "tab:blue", "tab:green", "tab:orange"), strict=True))
    weights = np.asarray(net.som.W, dtype=np.float64)[units][:, net.layout.hidden]
    wmax = float(weights.max()) if weights.max() > 0 else None
    fig, axes = plt.subplots(1, len(units), figsize=(2.6 * len(units) + 0.8, 3.1), squeeze=False)
    for ax, u, w in zip(axes[0], units, weights, strict=True):
        im = sheet(ax, w.reshape(net.hm.grid_shape), f"SOM unit {u}", wmax)
        for unit, field in zip(ACTIONS, fields, strict=True):
            top = field.max()
            if top > 0 and np.ptp(field) > 0:
                ax.contour(field, levels=[contour_level * top], colors=colours[unit], linewidths=1)
    rows, cols = net.hm.grid_shape
    axes[0][0].set_ylabel(f"HM sheet ({rows} x {cols} units)", fontsize=8)
    fig.subplots_adjust(bottom=0.2)
    bar = fig.colorbar(im, ax=list(axes[0]), fraction=0.02, pad=0.02)
    bar.set_label("SOM weight from the HM unit", fontsize=8)
    handles = [plt.Line2D([], [], color=c, label=f"'{a}'") for a, c in colours.items()]
    fig.legend(
        handles=handles,
        loc="lower center",
        ncol=4,
        fontsize=8,
        frameon=False,
        title=f"outlines: each motor unit's receptive field (Fig. 4a) at {contour_level:.0%} of "
        "its largest weight",
        title_fontsize=8,
    )
    fig.suptitle("SOM units' receptive fields on the HM area (cf. Fig. 4b)")
    return fig


# -- Fig. 5 / 6: activation sequences -----------------------------------------------------
def plot_activation_sequence(
    frames: Mapping[str, np.ndarray],
    shapes: Mapping[str, tuple[int, int]],
    title: str = "",
    *,
    step_labels: Sequence[str] | None = None,
) -> Figure:
    """Fig. 5/6: one row per area, one column per time step, each frame on its sheet.

    Parameters
    ----------
    frames
        Area name -> activations ``(n_steps, n_units)``; every area has the same steps.
    shapes
        Area name -> sheet shape ``(rows, cols)`` with ``rows * cols == n_units``.
    title
        Figure title.
    step_labels
        Column titles (default ``t=0, t=1, ...``). Labels that are all initials of the
        actions (``'f'``, ``'b'``, ``'r'``, ``'l'``) get a key of the initials under the title.

    Every row has its own grey scale (white 0, black the row's largest value) with a
    colour bar at its right; an area of four units named ``'motor'`` is drawn as the four
    motor units, labelled. Below each column is its step number.
    """
    if not frames:
        raise ValueError("frames is empty: give at least one area")
    arrays = {}
    for name, frame in frames.items():
        if name not in shapes:
            raise ValueError(f"no sheet shape for area {name!r}; shapes has {list(shapes)}")
        a = as_float_array(frame, f"frames[{name!r}]")
        rows, cols = shapes[name]
        if a.ndim != 2 or a.shape[1] != rows * cols:
            raise ValueError(
                f"frames[{name!r}] must have shape (n_steps, {rows * cols}) for a {rows} x "
                f"{cols} sheet, got {a.shape}"
            )
        arrays[name] = a.reshape(len(a), rows, cols)
    n_steps = {len(a) for a in arrays.values()}
    if len(n_steps) != 1 or 0 in n_steps:
        raise ValueError(f"every area needs the same, non-zero number of steps, got {n_steps}")
    n = n_steps.pop()
    labels = list(step_labels) if step_labels is not None else [f"t={t}" for t in range(n)]
    if len(labels) != n:
        raise ValueError(f"step_labels has {len(labels)} labels for {n} steps")
    motor = [
        name for name, a in arrays.items() if "motor" in name and a.shape[1:] == (1, len(ACTIONS))
    ]
    key = _action_key(labels, bool(motor))
    height = 1.4 * len(arrays) + 1.0
    fig, axes = plt.subplots(len(arrays), n, figsize=(1.3 * n + 1.6, height), squeeze=False)
    fig.subplots_adjust(top=1 - (0.75 if key else 0.55) / height, bottom=0.5 / height, hspace=0.5)
    for r, (name, a) in enumerate(arrays.items()):
        vmax = float(a.max()) if a.max() > 0 else None
        for t in range(n):
            im = sheet(axes[r, t], a[t], labels[t] if r == 0 else "", vmax)
        axes[r, 0].set_ylabel(name, fontsize=8)
        if name in motor:
            for t in range(n):
                axes[r, t].set_xticks(range(len(ACTIONS)), [u[0] for u in ACTIONS], fontsize=6)
        bar = fig.colorbar(im, ax=list(axes[r]), fraction=0.012, pad=0.01)
        bar.ax.tick_params(labelsize=6)
    for t in range(n):
        axes[-1, t].set_xlabel(f"step {t + 1}", fontsize=7)
    fig.suptitle(title + (f"\n{key}" if key else ""), fontsize=10)
    return fig


def _action_key(labels: Sequence[str], motor: bool = False) -> str:
    """The key of the actions' initials when the step labels are all initials of actions
    or a motor row is labelled with them, else ''."""
    initials = {a[0]: a for a in ACTIONS}
    titles = all(str(x) in initials for x in labels)
    if not (titles or motor):
        return ""
    where = {(True, True): "column titles and motor units", (True, False): "column titles"}
    where = where.get((titles, motor), "motor units")
    return f"{where}: " + ", ".join(f"{k} = {a}" for k, a in initials.items())


# -- Table 1 and recognition --------------------------------------------------------------
def plot_table1(
    data: pd.DataFrame,
    paper: Mapping[str, tuple[int, str, str, int]] = PAPER_TABLE1,
    *,
    value: str = "errors",
    per_steps: float | None = 1000.0,
) -> Figure:
    """Table 1 across seeds: mean errors per behaviour, 95 % interval, paper as markers.

    ``data`` is long form with ``behaviour`` and ``value`` (one row per seed, e.g.
    :func:`~mirror_analysis.reproduction.table1.table1_counts` with ``by=['seed']``). If it
    has a ``steps`` column and ``per_steps`` is set, errors are rescaled to that many steps,
    the paper's unit, and the interval is the report's: Student-t on the logit scale of
    ``[0, per_steps]`` (an error count is a rate of its steps), inside that range; else
    Student-t. Single-seed behaviours get no error bar, and the title says so.
    """
    check_table(data, ("behaviour", value))
    frame = data.copy()
    bounds = None
    if per_steps is not None and "steps" in frame.columns:
        frame[value] = frame[value] / frame["steps"] * per_steps
        bounds = (0.0, float(per_steps))
    summary = seed_intervals(frame, value, ["behaviour"], bounds)
    order = [w for w in WORDS if w in set(summary["behaviour"])]
    summary = summary.set_index("behaviour").loc[order]
    n = int(summary["n"].max())
    fig, ax = plt.subplots(figsize=(4.5, 3.6))
    x = np.arange(len(order))
    mean = summary["mean"].to_numpy(float)
    ax.bar(x, mean, color="0.6", label="this model" + (f" (mean over {n} seeds)" if n > 1 else ""))
    bars = draw_errorbars(ax, x, mean, summary["ci_low"], summary["ci_high"], capsize=4)
    if bars is not None:
        bars.set_label("95 % interval over seeds")
    ref = [paper[w][0] if w in paper else np.nan for w in order]
    ax.plot(x, ref, "D", color="tab:red", label="paper's Table 1", markersize=7, ls="none")
    ax.set_xticks(x)
    ax.set_xticklabels([f"'{w}'" for w in order])
    ax.set_xlabel("instructed behaviour")
    unit = f" per {per_steps:g} steps" if per_steps is not None and "steps" in data else ""
    ax.set_ylabel(f"{value}{unit}")
    ax.set_title(
        "Performance errors (cf. Table 1)\n"
        + ("one seed: no interval" if n < 2 else f"mean over {n} seeds, 95 % interval"),
        fontsize=9,
    )
    top = np.nanmax([*np.asarray(summary["ci_high"].fillna(summary["mean"])), *ref, 1.0])
    ax.set_ylim(0.0, 1.3 * top)
    ax.legend(fontsize=8, loc="upper left")
    return fig


def plot_confusion(data: pd.DataFrame, *, value: str = "fraction") -> Figure:
    """Recognition confusion heat map from the long form of :func:`confusion`.

    Rows are the demonstrated behaviour, columns the recognised word; with several rows per
    cell (seeds) the mean is shown.
    """
    check_table(data, ("behaviour", "recognised", value))
    fig, ax = plt.subplots(figsize=(4.2, 3.6))
    recognition_heatmap(ax, data, value, fill=0.0)
    ax.set_ylabel("demonstrated behaviour")
    ax.set_title("Recognition (language omitted)")
    if value == "fraction" and len(ax.figure.axes) > 1:
        ax.figure.axes[-1].set_ylabel("share of the behaviour's steps", fontsize=8)
    return fig


def recognition_heatmap(
    ax: Any,
    data: pd.DataFrame,
    value: str = "fraction",
    *,
    fill: float | None = None,
    cbar: bool = True,
    fontsize: float | None = None,
) -> None:
    """Behaviour x recognised word of ``value`` (mean over rows) on ``ax``, words in order.

    Cells without data are ``fill`` (or left blank).
    """
    wide = data.pivot_table(index="behaviour", columns="recognised", values=value, aggfunc="mean")
    wide = wide.reindex(index=[w for w in WORDS if w in wide.index], columns=list(WORDS))
    sns.heatmap(
        wide if fill is None else wide.fillna(fill),
        ax=ax,
        annot=True,
        fmt=".2f" if value == "fraction" else ".0f",
        cmap=CMAP,
        vmin=0.0,
        vmax=1.0 if value == "fraction" else None,
        cbar=cbar,
        square=True,
        annot_kws=None if fontsize is None else {"fontsize": fontsize},
    )
    ax.set_xlabel("recognised word")
    ax.set_ylabel("behaviour")
