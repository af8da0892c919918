"""Selectivity maps on the HM (F5, 32 x 32) and SOM (F6, 24 x 24) sheets.

Every function takes its long-form table as ``data`` (one row per unit, with ``row`` and
``col``; :func:`mirror_analysis.probing.maps.selectivity.unit_selectivity` or
:func:`~mirror_analysis.probing.maps.bindings.som_preferences`), draws one panel per value of
``facet`` and returns a :class:`matplotlib.figure.Figure` without showing it.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import seaborn as sns
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from mirror_analysis._validation import check_table
from mirror_analysis.model.encoding import ACTIONS, WORDS

#: One colour per behaviour and per action (colour-blind safe palettes).
BEHAVIOUR_COLOURS = dict(zip(WORDS, sns.color_palette("colorblind", 3), strict=True))
ACTION_COLOURS = dict(zip(ACTIONS, sns.color_palette("Set2", 4), strict=True))


def _one_seed(data: pd.DataFrame, seed: int | None) -> pd.DataFrame:
    if "seed" not in data.columns:
        return data
    seeds = sorted(data["seed"].unique())
    chosen = seeds[0] if seed is None else seed
    if chosen not in seeds:
        raise ValueError(f"seed {seed!r} is not in the data; it holds seeds {seeds}")
    return data[data["seed"] == chosen]


def _grid(part: pd.DataFrame, values: np.ndarray, shape: tuple[int, int], fill) -> np.ndarray:
    out = np.full(shape + values.shape[1:], fill, dtype=values.dtype)
    out[part["row"].to_numpy(int), part["col"].to_numpy(int)] = values
    return out


def _panels(n: int, size: float = 2.6) -> tuple[Figure, np.ndarray]:
    fig, axes = plt.subplots(1, n, figsize=(size * n + 0.8, size + 0.5), squeeze=False)
    return fig, axes[0]


def plot_preference_map(
    data: pd.DataFrame,
    *,
    label: str = "behaviour",
    preferred: str | None = None,
    strength: str | None = None,
    facet: str = "condition",
    seed: int | None = None,
    title: str | None = None,
) -> Figure:
    """Preferred label per unit as colour, its strength as opacity, one panel per facet.

    Parameters
    ----------
    data
        Long-form per-unit table of one area. With a ``label`` column (a
        :func:`~mirror_analysis.probing.maps.selectivity.unit_selectivity` table) the rows of
        ``label``
        are drawn with ``preferred='preferred'`` and ``strength='preference_index'``; for a
        :func:`~mirror_analysis.probing.maps.bindings.som_preferences` table the defaults are
        ``preferred_<label>`` and ``<label>_index``.
    label
        ``'behaviour'`` (colours of WORDS) or ``'action'`` (colours of ACTIONS).
    facet
        Column whose values become panels (default ``'condition'``).
    seed
        The seed to draw (default: the first in ``data``).

    Units without a preferred label (e.g. SOM units that never win) are left white.
    """
    if label not in ("behaviour", "action"):
        raise ValueError(f"unknown label {label!r}; expected 'behaviour' or 'action'")
    data = check_table(data, ["row", "col", facet])
    if "label" in data.columns:
        data = data[data["label"] == label]
        preferred, strength = preferred or "preferred", strength or "preference_index"
    else:
        preferred, strength = preferred or f"preferred_{label}", strength or f"{label}_index"
    data = _one_seed(check_table(data, [preferred, strength]), seed)
    colours = BEHAVIOUR_COLOURS if label == "behaviour" else ACTION_COLOURS
    shape = (int(data["row"].max()) + 1, int(data["col"].max()) + 1)
    facets = list(dict.fromkeys(data[facet]))
    fig, axes = _panels(len(facets))
    for ax, value in zip(axes, facets, strict=True):
        part = data[data[facet] == value]
        rgba = np.ones((len(part), 4))
        labels = part[preferred].to_numpy(object)
        alpha = np.clip(np.nan_to_num(part[strength].to_numpy(float), nan=0.0), 0.0, 1.0)
        for i, (lab, a) in enumerate(zip(labels, alpha, strict=True)):
            if isinstance(lab, str) and lab in colours:
                rgba[i, :3] = colours[lab]
                rgba[i, 3] = a
            else:
                rgba[i, 3] = 0.0
        ax.set_facecolor("white")
        ax.imshow(_grid(part, rgba, shape, 0.0), interpolation="nearest")
        ax.set_title(str(value), fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
    handles = [Patch(color=c, label=name) for name, c in colours.items()]
    fig.legend(handles=handles, loc="center right", fontsize=8, frameon=False)
    fig.suptitle(title or f"preferred {label} (opacity: {strength})", fontsize=10)
    fig.tight_layout(rect=(0, 0, 0.85, 1))
    return fig


def plot_eta_map(
    data: pd.DataFrame,
    *,
    label: str = "behaviour",
    value: str = "eta_squared",
    facet: str = "condition",
    seed: int | None = None,
    title: str | None = None,
) -> Figure:
    """Eta-squared (or any per-unit ``value`` in [0, 1]) on the sheet, one panel per facet.

    ``data`` is a :func:`~mirror_analysis.probing.maps.selectivity.unit_selectivity` table, whose
    eta-squared comes from a one-way ANOVA on trial means (episode means for the behaviour,
    episode x action means for the action); units with NaN (no variance) are grey.
    """
    data = check_table(data, ["row", "col", facet, value])
    if "label" in data.columns:
        data = data[data["label"] == label]
    data = _one_seed(check_table(data, [value]), seed)
    shape = (int(data["row"].max()) + 1, int(data["col"].max()) + 1)
    facets = list(dict.fromkeys(data[facet]))
    fig, axes = _panels(len(facets))
    cmap = plt.get_cmap("viridis").with_extremes(bad="0.8")
    im = None
    for ax, f in zip(axes, facets, strict=True):
        part = data[data[facet] == f]
        image = _grid(part, part[value].to_numpy(float), shape, np.nan)
        im = ax.imshow(np.ma.masked_invalid(image), cmap=cmap, vmin=0, vmax=1)
        ax.set_title(str(f), fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.colorbar(im, ax=list(axes), shrink=0.8, label=value)
    unit = {"behaviour": "episode means", "action": "episode x action means"}.get(label)
    default = f"{value} by {label}" + (f" ({unit})" if value == "eta_squared" and unit else "")
    fig.suptitle(title or default, fontsize=10)
    return fig
