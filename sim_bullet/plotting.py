"""Figures for reports: the arena seen from above and trajectory plots (matplotlib)."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from .geometry import DEFAULT_GEOMETRY, ArenaGeometry

_COLOURS = {"go": "tab:blue", "pick": "tab:orange", "lift": "tab:green"}


def draw_arena(ax: Any, geometry: ArenaGeometry = DEFAULT_GEOMETRY) -> Any:
    """Draw walls, table and target in paper units (front wall at the top, y<0 on the right)."""
    from matplotlib.patches import Circle, Rectangle

    g = geometry
    hw = g.half_width
    ax.add_patch(Rectangle((-hw, 0.0), g.width, g.depth, fill=False, lw=2, ec="0.3"))
    ax.add_patch(
        Rectangle((-g.table_half_width, 0.0), 2 * g.table_half_width, g.table_depth, fc="sienna")
    )
    ax.add_patch(Circle((0.0, g.target_x + 0.5), 0.7, fc="orange", ec="darkorange"))
    ax.set_xlim(hw + 1, -hw - 1)  # y < 0 (right wall) drawn on the right
    ax.set_ylim(g.depth + 1, -1)  # the front wall at the top
    ax.set_aspect("equal")
    ax.set_xlabel("y (units, < 0 toward the right wall)")
    ax.set_ylabel("x (units from the front wall)")
    return ax


def _as_xyb(traj: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    if hasattr(traj, "columns"):
        b = traj["behaviour"].to_numpy() if "behaviour" in traj.columns else None
        return traj["x"].to_numpy(float), traj["y"].to_numpy(float), b
    arr = np.asarray(traj, dtype=float)
    if arr.ndim != 2 or arr.shape[1] < 2:
        raise ValueError(
            f"trajectory of shape {arr.shape}; expected (n, 2) or (n, 3) (x, y[, phi])"
        )
    return arr[:, 0], arr[:, 1], None


def plot_trajectories(
    trajectories: Any | Sequence[Any],
    ax: Any,
    *,
    geometry: ArenaGeometry = DEFAULT_GEOMETRY,
    labels: Iterable[str] | None = None,
    arrows: bool = True,
) -> Any:
    """Plot robot trajectories over the arena.

    Parameters
    ----------
    trajectories : DataFrame, array or sequence of them
        A DataFrame with columns x, y (and optionally behaviour, coloured by behaviour) or an
        (n, 2|3) array of (x, y[, phi]); or a list of such.
    ax : matplotlib.axes.Axes
        Where to draw.
    labels : iterable of str, optional
        Legend labels, one per trajectory.
    arrows : bool
        Mark each trajectory's start (circle) and end (arrow head).

    Returns
    -------
    matplotlib.axes.Axes
    """
    single = hasattr(trajectories, "columns") or (
        isinstance(trajectories, np.ndarray) and trajectories.ndim == 2
    )
    trajs = [trajectories] if single else list(trajectories)
    labels = list(labels) if labels is not None else [None] * len(trajs)
    draw_arena(ax, geometry)
    for traj, label in zip(trajs, labels, strict=False):
        x, y, b = _as_xyb(traj)
        if b is None:
            (line,) = ax.plot(y, x, lw=1.2, label=label)
            colour = line.get_color()
        else:
            for name, c in _COLOURS.items():
                m = np.where(b == name, 1.0, np.nan)
                ax.plot(y * m, x * m, lw=1.2, color=c, label=name)
            colour = "k"
        if arrows and len(x) > 1:
            ax.plot(y[0], x[0], "o", color=colour, ms=4)
            ax.annotate(
                "", (y[-1], x[-1]), (y[-2], x[-2]), arrowprops={"arrowstyle": "->", "color": colour}
            )
    if any(lbl is not None for lbl in labels) or any(_as_xyb(t)[2] is not None for t in trajs):
        handles, names = ax.get_legend_handles_labels()
        uniq = dict(zip(names, handles, strict=True))
        ax.legend(uniq.values(), uniq.keys(), loc="lower left", fontsize="small")
    return ax


def top_down_image(width: int = 320, arena: Any | None = None) -> np.ndarray:
    """RGB top-down image of the arena (TinyRenderer, headless); opens a temporary arena."""
    from .arena import Arena

    if arena is not None:
        return arena.top_down_image(width)
    with Arena() as a:
        return a.top_down_image(width)
