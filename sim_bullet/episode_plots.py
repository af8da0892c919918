"""Figures of closed-loop episodes: the teacher's and the student's paths from the same starts.

Drawn over the arena of :mod:`sim_bullet.plotting` (from above, to scale, in paper units).
Trajectory frames are long form, one row per step of an episode, as the closed-loop
experiment stores them: ``behaviour, episode, agent, step, x, y`` (and ``phi`` where a pose is
drawn, ``seed`` optionally). The module knows nothing of networks: an *agent* is a label,
'teacher' or 'student'.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
import pandas as pd

from .geometry import DEFAULT_GEOMETRY, ArenaGeometry
from .plotting import draw_arena, draw_docking_region, draw_robot
from .vocabulary import BEHAVIOURS

#: Columns a trajectories frame must have (one row per step of an episode).
TRAJECTORY_COLUMNS: tuple[str, ...] = ("behaviour", "episode", "agent", "step", "x", "y")
#: The agents of a trajectories frame, drawn in this order (the teacher underneath).
AGENTS: tuple[str, ...] = ("teacher", "student")
#: Line style of each agent's path: the teacher dashed, wide and pale underneath, the student
#: solid and narrow on top, so that neither hides the other where they coincide.
AGENT_STYLES: dict[str, dict[str, Any]] = {
    "teacher": {"ls": (0, (3, 1.5)), "lw": 3.4, "alpha": 0.55, "zorder": 3},
    "student": {"ls": "-", "lw": 1.3, "alpha": 1.0, "zorder": 4},
}
#: Markers at each step: the teacher's large and open, the student's small and filled.
AGENT_MARKERS: dict[str, dict[str, Any]] = {
    "teacher": {"marker": "o", "ms": 7.0, "mfc": "white", "mew": 1.2},
    "student": {"marker": "o", "ms": 3.2, "mew": 0.0},
}
#: Colours of the agents in a figure of one episode.
AGENT_COLOURS: dict[str, str] = {"teacher": "tab:orange", "student": "tab:blue"}


def check_trajectories(data: Any, columns: Sequence[str] = TRAJECTORY_COLUMNS) -> pd.DataFrame:
    """Validate a long-form trajectories frame; return it.

    Raises
    ------
    ValueError
        Not a DataFrame, a missing column, no rows, an unknown behaviour or agent, or a
        non-finite position.
    """
    if not isinstance(data, pd.DataFrame):
        raise ValueError(
            f"trajectories must be a pandas DataFrame (one row per step), got {type(data).__name__}"
        )
    missing = [c for c in columns if c not in data.columns]
    if missing:
        raise ValueError(
            f"the trajectories frame lacks columns {missing}; expected {list(columns)} "
            f"(one row per step of an episode), got {list(data.columns)}"
        )
    if data.empty:
        raise ValueError("the trajectories frame has no rows")
    if "behaviour" in columns:
        bad = sorted(set(map(str, data["behaviour"])) - set(BEHAVIOURS))
        if bad:
            raise ValueError(f"unknown behaviour(s) {bad}; expected some of {BEHAVIOURS}")
    if "agent" in columns:
        bad = sorted(set(map(str, data["agent"])) - set(AGENTS))
        if bad:
            raise ValueError(f"unknown agent(s) {bad}; expected some of {AGENTS}")
    for c in ("x", "y", "phi"):
        if c in columns and not np.isfinite(data[c].to_numpy(float)).all():
            raise ValueError(f"the trajectories frame has non-finite values in column {c!r}")
    return data


def plot_episode_paths(
    ax: Any,
    rows: pd.DataFrame,
    *,
    colours: dict[str, Any] | Any = None,
    markers: bool = True,
    last_step: int | None = None,
    step_numbers: Iterable[int] = (),
    end_markers: bool = False,
) -> dict[str, Any]:
    """The teacher's and the student's paths of one episode (rows of one start) on ``ax``.

    The teacher is drawn first (underneath, dashed, wide, pale), the student on top (solid,
    narrow), each with a marker at every step if ``markers``. With ``last_step`` only steps
    up to it are drawn in full and the rest of the episode as a thin line. ``step_numbers``
    writes those step numbers beside both paths (the teacher's on one side, the student's
    on the other). ``colours``: one colour for both agents, or a mapping agent -> colour.
    Returns the path lines by agent (their ``gid`` is ``'<agent> path'``).
    """
    rows = check_trajectories(rows, ("agent", "step", "x", "y"))
    wanted = set(step_numbers)
    lines = {}
    for k, agent in enumerate(AGENTS):
        path = rows[rows["agent"] == agent].sort_values("step")
        if path.empty:
            continue
        colour = colours.get(agent) if isinstance(colours, dict) else colours
        colour = colour if colour is not None else AGENT_COLOURS[agent]
        steps = path["step"].to_numpy()
        x, y = path["x"].to_numpy(float), path["y"].to_numpy(float)
        main = steps <= last_step if last_step is not None else np.ones(len(steps), bool)
        style = {**AGENT_STYLES[agent], **(AGENT_MARKERS[agent] if markers else {})}
        if markers:
            style["mec"] = colour
        (line,) = ax.plot(y[main], x[main], color=colour, gid=f"{agent} path", **style)
        lines[agent] = line
        if last_step is not None and (~main).any():
            rest = np.flatnonzero(main)[-1:].tolist() + np.flatnonzero(~main).tolist()
            rest_style = {**AGENT_STYLES[agent], "lw": AGENT_STYLES[agent]["lw"] * 0.5}
            ax.plot(y[rest], x[rest], color=colour, gid=f"{agent} rest", **rest_style)
        if end_markers:
            ax.plot(
                y[-1],
                x[-1],
                "s",
                ms=5.5,
                mec=colour,
                mfc=colour if agent == "student" else "white",
                zorder=9,  # above the start marker: an agent that never moved still shows
                gid=f"{agent} end",
            )
        side = (-1, 1)[k]  # the teacher's numbers on the left, the student's on the right
        for s, xs, ys in zip(steps, x, y, strict=True):
            if s in wanted:
                ax.annotate(
                    str(int(s)),
                    (ys, xs),
                    xytext=(11 * side, 0),
                    textcoords="offset points",
                    fontsize=8.5,
                    color=colour,
                    fontweight="bold",
                    ha="center",
                    va="center",
                    zorder=7,
                    gid=f"{agent} step {int(s)}",
                    bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8},
                )
    return lines


def _agent_handles(colours: dict[str, Any] | Any = None, markers: bool = True) -> list[Any]:
    from matplotlib.lines import Line2D

    handles = []
    for agent in AGENTS:
        colour = colours.get(agent) if isinstance(colours, dict) else colours
        colour = colour if colour is not None else AGENT_COLOURS[agent]
        style = {**AGENT_STYLES[agent], **(AGENT_MARKERS[agent] if markers else {})}
        style.pop("zorder")
        if markers:
            style["mec"] = colour
        handles.append(Line2D([], [], color=colour, label=agent, **style))
    return handles


def _episode_rows(data: pd.DataFrame, behaviour: str) -> pd.DataFrame:
    rows = data[data["behaviour"] == behaviour]
    keys = rows[["seed", "episode"]].drop_duplicates() if "seed" in rows else None
    if keys is not None and len(keys) != rows["episode"].nunique():
        raise ValueError("the trajectories frame has several seeds; select one (seed=...)")
    return rows


def _outcome(row: pd.Series) -> str:
    if bool(row["success"]):
        return "succeeded"
    status = row.get("status")
    return f"failed ({status})" if status not in (None, "done") else "failed"


def _zoom_bounds(values: pd.Series, low: float, high: float, radius: float) -> tuple[float, float]:
    """A zoom's range along one axis: the values padded by the robot and 3 units, out to a
    wall (and 1.5 units beyond it) if that wall is within 4 units of the padded range."""
    lo, hi = values.min() - radius - 3.0, values.max() + radius + 3.0
    lo = low - 1.5 if lo < low + 4.0 else lo
    hi = high + 1.5 if hi > high - 4.0 else hi
    return float(lo), float(hi)


def plot_go_episode(
    data: pd.DataFrame,
    *,
    highlight_step: int = 10,
    geometry: ArenaGeometry = DEFAULT_GEOMETRY,
    wall_margin: float | None = 5.0,
    title: str | None = None,
) -> Any:
    """Fig. 1: one 'go' episode of the teacher and the student from the same start.

    ``data``: the trajectories of one episode (columns of :data:`TRAJECTORY_COLUMNS` and
    ``phi``; both agents, one start). Left: the whole arena to scale with both paths (the
    part after ``highlight_step`` thin) and the robot at ``highlight_step``; right: a zoom on
    the steps up to a few after ``highlight_step``, with a marker at each step, the step
    numbers 0, 5 and ``highlight_step``, each agent's pose at ``highlight_step`` (the
    student's solid, the teacher's dashed) and the wall margin within which 'go' turns.
    """
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch, Rectangle

    data = check_trajectories(data, (*TRAJECTORY_COLUMNS, "phi"))
    keys = [c for c in ("seed", "behaviour", "episode") if c in data]
    if len(data[keys].drop_duplicates()) != 1:
        raise ValueError(f"plot_go_episode draws one episode; the frame holds several ({keys})")
    if set(data["behaviour"]) != {"go"}:
        raise ValueError(f"plot_go_episode draws a 'go' episode, got {set(data['behaviour'])}")
    if not (isinstance(highlight_step, int | np.integer) and highlight_step >= 0):
        raise ValueError(f"highlight_step must be an integer >= 0, got {highlight_step!r}")
    poses = {}
    for agent in AGENTS:
        path = data[data["agent"] == agent].sort_values("step")
        if not path.empty:
            at = path[path["step"] <= highlight_step].iloc[-1]
            poses[agent] = (int(at["step"]), float(at["x"]), float(at["y"]), float(at["phi"]))
    near = data[data["step"] <= highlight_step + 4]
    g = geometry
    xs = _zoom_bounds(near["x"], 0.0, g.depth, g.robot_radius)
    ys = _zoom_bounds(near["y"], -g.half_width, g.half_width, g.robot_radius)
    half = max(8.0, (xs[1] - xs[0]) / 2, (ys[1] - ys[0]) / 2)
    cx = min(max(sum(xs) / 2, half - 1.5), g.depth + 1.5 - half)  # the zoom in the arena
    cy = min(max(sum(ys) / 2, half - g.half_width - 1.5), g.half_width + 1.5 - half)
    view = (cx - half, cx + half, cy - half, cy + half)

    whole = (geometry.width + 3.0) / (geometry.depth + 3.0)
    fig, axes = plt.subplots(1, 2, figsize=(12.0, 6.8), gridspec_kw={"width_ratios": [whole, 1]})
    for ax, zoom in zip(axes, (False, True), strict=True):
        draw_arena(ax, geometry, view=view if zoom else None, annotate=True)
        if wall_margin is not None:
            m = wall_margin
            g = geometry
            ax.add_patch(
                Rectangle(
                    (-g.half_width + m, m),
                    g.width - 2 * m,
                    g.depth - 2 * m,
                    fill=False,
                    ls=":",
                    lw=1.0,
                    ec="0.45",
                    zorder=1,
                    gid="wall margin",
                )
            )
        plot_episode_paths(
            ax,
            data,
            markers=zoom,
            last_step=highlight_step + 4 if zoom else None,
            step_numbers=(0, 5, highlight_step) if zoom else (),
        )
        for agent, (_, x, y, phi) in poses.items():
            draw_robot(
                ax,
                x,
                y,
                phi,
                geometry=geometry,
                colour=AGENT_COLOURS[agent],
                ls="-" if agent == "student" else "--",
                lw=1.6 if agent == "student" else 1.2,
                zorder=6 if agent == "student" else 5,
                gid=f"{agent} robot",
            )
        start = data.sort_values("step").iloc[0]
        ax.plot(start["y"], start["x"], "k*", ms=9, zorder=8, gid="start")
    axes[0].add_patch(
        Rectangle(
            (view[2], view[0]),
            view[3] - view[2],
            view[1] - view[0],
            fill=False,
            ec="0.5",
            lw=0.8,
            ls="-",
            zorder=1,
        )
    )
    axes[0].text(view[3], view[1], "(b) ", ha="left", va="bottom", fontsize=8, color="0.4")
    axes[0].set_title("(a) the whole arena", fontsize=10)
    axes[1].set_title(f"(b) zoom: steps 0-{highlight_step + 4}, a marker at each step", fontsize=10)
    handles = [
        *_agent_handles(),
        Line2D([], [], color="k", marker="*", ls="none", ms=9, label="start (both)"),
        *(
            Line2D(
                [],
                [],
                color=AGENT_COLOURS[agent],
                marker="o",
                mfc="none",
                ls="none",
                ms=12,
                label=f"{agent} at step {step}"
                + (" (footprint, heading)" if step == highlight_step else " (its end)"),
            )
            for agent, (step, *_) in poses.items()
        ),
    ]
    if wall_margin is not None:
        handles.append(
            Line2D([], [], color="0.45", ls=":", label=f"'go' wall margin ({wall_margin:g} units)")
        )
    handles += [
        Patch(fc="sienna", ec="saddlebrown", label="table (middle of the front wall)"),
        Line2D([], [], color="orange", marker="o", ls="none", ms=8, label="target object"),
    ]
    fig.legend(handles=handles, loc="lower center", ncol=4, fontsize=9, frameon=False)
    fig.suptitle(
        title or f"'go' from one start: the robot after {highlight_step} steps", fontsize=11
    )
    fig.tight_layout(rect=(0, 0.09, 1, 0.97))
    return fig


def plot_behaviour_trajectories(
    data: pd.DataFrame,
    *,
    behaviours: Sequence[str] = BEHAVIOURS,
    episodes: int | Sequence[int] = 4,
    outcomes: pd.DataFrame | None = None,
    geometry: ArenaGeometry = DEFAULT_GEOMETRY,
    docking: Any = None,
    lift_back_x: float | None = 14.0,
) -> Any:
    """One panel per behaviour: the teacher's and the student's paths from several starts.

    Parameters
    ----------
    data
        Long-form trajectories (:data:`TRAJECTORY_COLUMNS`) of one seed.
    behaviours
        The panels, in order.
    episodes
        The first ``episodes`` episodes of each behaviour, or a list of episode ids.
    outcomes
        Optional frame ``behaviour, episode, agent, success[, status]`` (the closed-loop
        episodes table): each start's legend entry says whether the student succeeded (and
        how its episode ended if it failed: 'timeout', 'abandoned').
    docking
        The :class:`~sim_bullet.docking_task.DockingConfig` whose success region is shaded in
        the 'pick' panel.
    lift_back_x
        Where 'lift' has backed off the table (the teacher's ``lift_back_x``), a dotted line
        in the 'lift' panel (None: not drawn).

    Each start has its own colour, shared by its teacher (dashed, wide, pale, underneath) and
    student (solid, on top) paths; the start is a circle, each path's end a square (the
    teacher's open, the student's filled). 'go' is shown in the whole arena, 'pick' and
    'lift' in the front part that their episodes reach.
    """
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    data = check_trajectories(data)
    behaviours = list(behaviours)
    bad = [b for b in behaviours if b not in BEHAVIOURS]
    if bad or not behaviours:
        raise ValueError(f"unknown behaviour(s) {bad}; expected some of {BEHAVIOURS}")
    if outcomes is not None:
        check_trajectories(outcomes, ("behaviour", "episode", "agent", "success"))
    palette = plt.get_cmap("tab10").colors
    g = geometry
    widths = []
    views = {}
    selected = {}
    for b in behaviours:
        rows = _episode_rows(data, b)
        ids = sorted(rows["episode"].unique())
        ids = ids[:episodes] if isinstance(episodes, int | np.integer) else list(episodes)
        rows = rows[rows["episode"].isin(ids)]
        selected[b] = (ids, rows)
        if b == "go" or rows.empty:
            views[b] = (-1.5, g.depth + 1.5, -g.half_width - 1.5, g.half_width + 1.5)
        else:
            x1 = min(g.depth + 1.5, max(rows["x"].max() + 4.0, 16.0))
            yh = min(g.half_width + 1.5, max(rows["y"].abs().max() + 4.0, 10.0))
            views[b] = (-1.5, x1, -yh, yh)
        v = views[b]
        widths.append((v[3] - v[2]) / (v[1] - v[0]))
    fig, axes = plt.subplots(
        1,
        len(behaviours),
        figsize=(1.0 + 5.2 * sum(widths), 6.4),
        gridspec_kw={"width_ratios": widths},
        squeeze=False,
    )
    for ax, b in zip(axes[0], behaviours, strict=True):
        ids, rows = selected[b]
        draw_arena(ax, g, view=views[b], annotate=b == "go")
        if b == "pick":
            draw_docking_region(ax, docking, geometry=g)
        if b == "lift" and lift_back_x is not None:
            ax.axhline(lift_back_x, color="0.3", ls=":", lw=1.2, zorder=1, gid="lift back")
            ax.text(
                views[b][2] + 0.3,
                lift_back_x - 0.2,
                f"backed off the table: x \u2265 {lift_back_x:g}",
                ha="right",
                va="bottom",
                fontsize=8,
                color="0.3",
            )
        handles = []
        for k, e in enumerate(ids):
            ep = rows[rows["episode"] == e]
            colour = palette[k % len(palette)]
            if ep.empty:
                continue
            plot_episode_paths(ax, ep, colours=colour, markers=False, end_markers=True)
            first = ep.sort_values("step").iloc[0]
            ax.plot(first["y"], first["x"], "o", ms=7, mfc=colour, mec="k", zorder=8, gid="start")
            label = f"start {k + 1}"
            if outcomes is not None:
                o = outcomes[
                    (outcomes["behaviour"] == b)
                    & (outcomes["episode"] == e)
                    & (outcomes["agent"] == "student")
                ]
                if len(o):
                    label += ": student " + _outcome(o.iloc[0])
            handles.append(Patch(color=colour, label=label))
        if rows.empty:
            ax.text(0.5, 0.5, "no episodes", transform=ax.transAxes, ha="center")
        ax.set_title(f"'{b}': {len(handles)} starts", fontsize=10)
        if b != behaviours[0]:
            ax.set_ylabel("")
        if handles:
            ax.legend(handles=handles, loc="lower left", fontsize=7.5, framealpha=0.9)
    common = [
        *_agent_handles("0.3", markers=False),
        Line2D([], [], color="0.3", marker="o", mec="k", ls="none", ms=7, label="start"),
        Line2D(
            [], [], color="0.3", marker="s", mfc="white", ls="none", ms=6, label="teacher's end"
        ),
        Line2D([], [], color="0.3", marker="s", ls="none", ms=6, label="student's end"),
    ]
    if "pick" in behaviours:
        common.append(
            Patch(fc="tab:green", ec="darkgreen", alpha=0.3, hatch="///", label="docked region")
        )
    fig.legend(handles=common, loc="lower center", ncol=len(common), fontsize=8.5, frameon=False)
    fig.suptitle("Closed loop: the teacher's and the student's paths from the same starts")
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    return fig
