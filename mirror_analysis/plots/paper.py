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
from mirror_analysis.reproduction.table1 import PAPER_TABLE1
from mirror_analysis.stats.summary import summarise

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
    fig = plt.figure(figsize=(10, 4.5))
    grid = fig.add_gridspec(3, 3, width_ratios=[1.3, 1, 1])
    for row, (name, code) in enumerate(parts.items()):
        ax = fig.add_subplot(grid[row, 0])
        ax.bar(np.arange(len(code)), code, color="0.3", width=0.9)
        ax.set_ylim(0, codes.vision_peak * 1.1)
        ax.set_ylabel(name)
        ax.set_xticks([])
    ax.set_xlabel("unit")
    fig.axes[0].set_title(
        f"vision: x={example[0]:g}, y={example[1]:g}, phi={example[2]:g}", fontsize=9
    )
    patterns = word_patterns(codes)
    vmax = float(patterns.max())
    for k, word in enumerate(WORDS):
        ax = fig.add_subplot(grid[k, 1])
        sheet(ax, patterns[k].reshape(N_PHONEME_ROWS, N_PHONEME_FEATURES), f"'{word}'", vmax)
    ax = fig.add_subplot(grid[:, 2])
    sheet(ax, encode_motor(list(ACTIONS), codes), "motor units", codes.motor_value)
    ax.set_yticks(range(len(ACTIONS)))
    ax.set_yticklabels(ACTIONS, fontsize=8)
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
    fig, axes = plt.subplots(1, len(ACTIONS), figsize=(2.4 * len(ACTIONS), 2.6))
    for ax, unit, field in zip(axes, ACTIONS, fields, strict=True):
        sheet(ax, field, unit)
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
    fig, axes = plt.subplots(1, len(units), figsize=(2.6 * len(units), 2.9), squeeze=False)
    for ax, u in zip(axes[0], units, strict=True):
        w = np.asarray(net.som.W[u, net.layout.hidden], dtype=np.float64)
        sheet(ax, w.reshape(net.hm.grid_shape), f"SOM unit {u}")
        for unit, field in zip(ACTIONS, fields, strict=True):
            top = field.max()
            if top > 0 and np.ptp(field) > 0:
                ax.contour(field, levels=[contour_level * top], colors=colours[unit], linewidths=1)
    handles = [plt.Line2D([], [], color=c, label=a) for a, c in colours.items()]
    fig.legend(handles=handles, loc="lower center", ncol=4, fontsize=8, frameon=False)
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
        Column titles (default ``t=0, t=1, ...``).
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
    fig, axes = plt.subplots(
        len(arrays), n, figsize=(1.3 * n + 0.8, 1.4 * len(arrays) + 0.6), squeeze=False
    )
    for r, (name, a) in enumerate(arrays.items()):
        vmax = float(a.max()) if a.max() > 0 else None
        for t in range(n):
            sheet(axes[r, t], a[t], labels[t] if r == 0 else "", vmax)
        axes[r, 0].set_ylabel(name, fontsize=8)
    fig.suptitle(title)
    return fig


# -- Table 1 and recognition --------------------------------------------------------------
def plot_table1(
    data: pd.DataFrame,
    paper: Mapping[str, tuple[int, str, str, int]] = PAPER_TABLE1,
    *,
    value: str = "errors",
    per_steps: float | None = 1000.0,
) -> Figure:
    """Table 1 across seeds: mean errors per behaviour, 95 % t interval, paper as markers.

    ``data`` is long form with ``behaviour`` and ``value`` (one row per seed, e.g.
    :func:`~mirror_analysis.reproduction.table1.table1_counts` with ``by=['seed']``). If it
    has a
    ``steps`` column and ``per_steps`` is set, errors are rescaled to that many steps,
    the paper's unit. Single-seed behaviours get no error bar.
    """
    check_table(data, ("behaviour", value))
    frame = data.copy()
    if per_steps is not None and "steps" in frame.columns:
        frame[value] = frame[value] / frame["steps"] * per_steps
    summary = summarise(frame, value, ["behaviour"])
    order = [w for w in WORDS if w in set(summary["behaviour"])]
    summary = summary.set_index("behaviour").loc[order]
    fig, ax = plt.subplots(figsize=(4.5, 3.4))
    x = np.arange(len(order))
    low = (summary["mean"] - summary["ci_low"]).fillna(0.0).to_numpy()
    high = (summary["ci_high"] - summary["mean"]).fillna(0.0).to_numpy()
    ax.bar(x, summary["mean"], color="0.6", label=f"this model (n={summary['n'].max()} seeds)")
    ax.errorbar(x, summary["mean"], yerr=[low, high], fmt="none", ecolor="k", capsize=4)
    ref = [paper[w][0] if w in paper else np.nan for w in order]
    ax.plot(x, ref, "D", color="tab:red", label="paper", markersize=7)
    ax.set_xticks(x)
    ax.set_xticklabels([f"'{w}'" for w in order])
    unit = f" per {per_steps:g} steps" if per_steps is not None and "steps" in data else ""
    ax.set_ylabel(f"{value}{unit}")
    ax.set_title("Performance errors (cf. Table 1), mean and 95 % CI")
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
