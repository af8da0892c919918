"""The arena seen from above, to scale (matplotlib): walls, table, robot, paths, an image.

Every plot here shows the arena from above, to scale, in paper units (1 unit = 3 cm): the
front wall (x = 0, with the table and its target at its middle) at the top and y < 0 (the
right wall) on the right, as the robot sees the arena when it faces the front wall.
:func:`plot_trajectories` draws any robot paths over it; the figures of the teacher's
and the student's episodes from the same starts are in :mod:`sim_bullet.episode_plots`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from .geometry import DEFAULT_GEOMETRY, ArenaGeometry

_COLOURS = {"go": "tab:blue", "pick": "tab:orange", "lift": "tab:green"}

UNIT_LABEL = "units; 1 unit = 3 cm"


def draw_arena(
    ax: Any,
    geometry: ArenaGeometry = DEFAULT_GEOMETRY,
    *,
    view: tuple[float, float, float, float] | None = None,
    annotate: bool = False,
) -> Any:
    """Draw walls, table and target in paper units (front wall at the top, y<0 on the right).

    Parameters
    ----------
    view : (x_min, x_max, y_min, y_max), optional
        The part of the arena shown (default: all of it, with a margin of 1.5 units).
    annotate : bool
        Name the walls and the table in the plot.
    """
    from matplotlib.patches import Circle, Rectangle

    g = geometry
    hw = g.half_width
    ax.add_patch(Rectangle((-hw, 0.0), g.width, g.depth, fill=False, lw=2.5, ec="0.3", zorder=2))
    ax.add_patch(
        Rectangle(
            (-g.table_half_width, 0.0),
            2 * g.table_half_width,
            g.table_depth,
            fc="sienna",
            ec="saddlebrown",
            zorder=2,
        )
    )
    ax.add_patch(Circle((0.0, g.target_x + 0.5), 0.7, fc="orange", ec="darkorange", zorder=2))
    x0, x1, y0, y1 = view if view is not None else (-1.5, g.depth + 1.5, -hw - 1.5, hw + 1.5)
    ax.set_xlim(y1, y0)  # y < 0 (right wall) drawn on the right
    ax.set_ylim(x1, x0)  # the front wall at the top
    ax.set_aspect("equal")
    ax.set_xlabel(f"y ({UNIT_LABEL}; < 0 toward the right wall)")
    ax.set_ylabel(f"x: distance from the front wall ({UNIT_LABEL})")
    if annotate:
        text = {"fontsize": 7, "color": "0.35", "clip_on": True}
        ax.text(hw - 1, 0.6, "front wall", ha="left", va="top", **text)
        ax.text(hw - 1, g.depth - 0.6, "back wall", ha="left", va="bottom", **text)
        ax.text(hw - 0.6, g.depth / 2, "left wall", rotation=90, ha="left", va="center", **text)
        ax.text(-hw + 0.6, g.depth / 2, "right wall", rotation=90, ha="right", va="center", **text)
        ax.text(
            g.table_half_width + 0.5, g.table_depth, "table, target", ha="right", va="top", **text
        )
    return ax


def draw_robot(
    ax: Any,
    x: float,
    y: float,
    phi: float,
    *,
    geometry: ArenaGeometry = DEFAULT_GEOMETRY,
    colour: Any = "k",
    ls: Any = "-",
    lw: float = 1.5,
    zorder: float = 6,
    gid: str | None = None,
) -> tuple[Any, Any]:
    """The robot's footprint (a circle of ``robot_radius``) at (x, y) and its heading (an arrow).

    The heading of ``phi`` is the direction (-cos phi, -sin phi) in (x, y): phi = 0 faces the
    front wall. Returns the circle and the arrow.
    """
    from matplotlib.patches import Circle

    r = geometry.robot_radius
    circle = Circle((y, x), r, fill=False, ec=colour, ls=ls, lw=lw, zorder=zorder, gid=gid)
    ax.add_patch(circle)
    length = 2.4 * r
    arrow = ax.annotate(
        "",
        xy=(y - length * math.sin(phi), x - length * math.cos(phi)),
        xytext=(y, x),
        arrowprops={"arrowstyle": "-|>", "color": colour, "lw": lw, "shrinkA": 0, "shrinkB": 0},
        zorder=zorder,
    )
    if gid is not None:
        arrow.set_gid(f"{gid} heading")
    return circle, arrow


def draw_docking_region(
    ax: Any, docking: Any = None, *, geometry: ArenaGeometry = DEFAULT_GEOMETRY, **style: Any
) -> Any:
    """Shade where 'pick' counts as docked: x < success_x and |y| < success_y, or x < success_x_any.

    ``docking`` is a :class:`~sim_bullet.docking_task.DockingConfig` (default: its defaults).
    Returns the patch.
    """
    from matplotlib.patches import Polygon

    from .docking_task import DockingConfig

    cfg = docking if docking is not None else DockingConfig()
    hw = geometry.half_width
    sx, sy, sa = cfg.success_x, cfg.success_y, cfg.success_x_any
    corners = [(hw, 0), (hw, sa), (sy, sa), (sy, sx), (-sy, sx), (-sy, sa), (-hw, sa), (-hw, 0)]
    kw = {"fc": "tab:green", "ec": "darkgreen", "alpha": 0.3, "hatch": "///", "lw": 0.8}
    patch = Polygon(corners, closed=True, zorder=1.5, gid="docking region", **{**kw, **style})
    ax.add_patch(patch)
    return patch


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
