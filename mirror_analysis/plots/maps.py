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
#: Panel titles of the recording conditions: what the network receives in each.
CONDITION_TITLES = {
    "observation": "observation\n(vision + teacher's action)",
    "vision_only": "vision only\n(no action, no word)",
    "execution": "execution\n(vision + instruction)",
}


def _sheet_label(ax, shape: tuple[int, int]) -> None:
    ax.set_ylabel(f"{shape[0]} x {shape[1]} sheet", fontsize=8)


def _opacity_key(fig: Figure, colours: dict, strength: str) -> None:
    """The key of a colour-and-opacity map: one row per label, its colour from transparent
    (index 0) to opaque (index 1)."""
    key = fig.add_axes((0.87, 0.3, 0.1, 0.06 * len(colours) + 0.05))
    ramp = np.linspace(0.0, 1.0, 11)
    image = np.ones((len(colours), ramp.size, 4))
    for i, c in enumerate(colours.values()):
        image[i, :, :3] = c
        image[i, :, 3] = ramp
    key.imshow(image, aspect="auto", extent=(-0.05, 1.05, len(colours) - 0.5, -0.5))
    key.set_yticks(range(len(colours)), list(colours), fontsize=7)
    key.set_xticks([0, 0.5, 1], ["0", "0.5", "1"], fontsize=7)
    key.set_xlabel(f"{strength.replace('_', ' ')}\n(white: no preferred label)", fontsize=7)
    key.set_title("key", fontsize=8)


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
        ax.set_title(CONDITION_TITLES.get(str(value), str(value)), fontsize=8)
        ax.set_xticks([])
        ax.set_yticks([])
    _sheet_label(axes[0], shape)
    fig.suptitle(
        title or f"preferred {label} (colour) and {strength.replace('_', ' ')} (opacity)",
        fontsize=10,
    )
    fig.tight_layout(rect=(0, 0, 0.84, 1))
    _opacity_key(fig, colours, strength)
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
        ax.set_title(CONDITION_TITLES.get(str(f), str(f)), fontsize=8)
        ax.set_xticks([])
        ax.set_yticks([])
    _sheet_label(axes[0], shape)
    name = "eta squared" if value == "eta_squared" else value.replace("_", " ")
    bar = fig.colorbar(im, ax=list(axes), shrink=0.8)
    bar.set_label(f"{name} of {label}\n(share of variance between {label}s)", fontsize=8)
    fig.legend(
        handles=[Patch(color="0.8", label="grey: undefined (no variance)")],
        loc="lower right",
        fontsize=7,
        frameon=False,
    )
    unit = {"behaviour": "episode means", "action": "episode x action means"}.get(label)
    default = f"{name} of {label}" + (f" ({unit})" if value == "eta_squared" and unit else "")
    fig.suptitle(title or default, fontsize=10)
    return fig
