"""Random placements of the robot for the Table 1 test (physics and arena only, no networks).

The paper's Table 1 holds the behaviour fixed and counts errors "in 1000 cases where the robot
has each time been placed in random start positions". Where the robot is placed is not
published; these are the readings of that sentence (docs/reproduce.md, "Table 1: the
readings of the paper's test"):

``teacher_visits``
    states the teacher visits while performing the behaviour (drawn from a held-out
    demonstration stream by ``analyses.table1.sample_states``, not here);
``episode_starts``
    the behaviour's episode start states (:meth:`Teacher.sample_start_state`);
``authors_box``
    the authors' placement routine with the values of their docking experiment (the
    imitation script's values are not published): x ~ U[0, 16), y ~ U[-12, 12), phi = 0;
``authors_box_any_heading``
    the same box with phi ~ U[-pi, pi);
``free_space``
    uniform over the robot's free space: (x, y) uniform where
    :func:`~sim_bullet.geometry.is_free`, phi ~ U[-pi, pi).

Every reading keeps only states where the robot can stand: a draw whose footprint overlaps a
wall or the table (:func:`~sim_bullet.geometry.is_free`, no tolerance) is rejected and drawn
again, so the box readings are the authors' box restricted to the free space (its corner
x < 2.5 in front of the table and the strip x < 1.5 are never used). Each placed robot is
fresh: the teacher starts a new episode of the behaviour (``reset_episode``) before its action
is read.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from .docking_task import DOCKING_START_BOX
from .geometry import DEFAULT_GEOMETRY, ArenaGeometry, is_free, vision_frame
from .vocabulary import BEHAVIOURS, SITUATION_COLUMNS, State, check_behaviour

#: The readings of "placed in random start positions", in the order they are reported.
PLACEMENTS: tuple[str, ...] = (
    "teacher_visits",
    "episode_starts",
    "authors_box",
    "authors_box_any_heading",
    "free_space",
)
#: The readings :func:`place` draws (``teacher_visits`` needs a demonstration stream).
PLACED: tuple[str, ...] = PLACEMENTS[1:]
#: The authors' placement box of their docking experiment: x in [0, 16), y in [-12, 12).
AUTHORS_BOX = DOCKING_START_BOX
COLUMNS: tuple[str, ...] = (*SITUATION_COLUMNS, "teacher_action")
#: Draws per requested state before :func:`place` gives up (a box outside the free space).
MAX_DRAWS_PER_STATE = 1000


def place(
    reading: str,
    behaviour: str,
    n: int,
    rng: np.random.Generator,
    teacher: object,
    geometry: ArenaGeometry = DEFAULT_GEOMETRY,
) -> pd.DataFrame:
    """``n`` random placements of the robot for ``behaviour`` under ``reading``.

    Parameters
    ----------
    reading
        One of :data:`PLACED` (``'teacher_visits'`` is drawn from demonstrations instead).
    behaviour
        The behaviour held fixed ('go', 'pick' or 'lift').
    n
        Number of states (>= 1).
    rng
        The only source of randomness.
    teacher
        A :class:`~sim_bullet.teacher.Teacher` (its action in each state, and the episode
        start distribution of ``episode_starts``).
    geometry
        The arena (default: the authors').

    Returns
    -------
    pandas.DataFrame
        ``behaviour, x, y, phi`` (the state), ``vision_x, vision_y, vision_phi`` (its
        vision frame for ``behaviour``) and ``teacher_action`` (the action of a teacher that
        has just started an episode of ``behaviour`` there), one row per state, in draw order.

    Raises
    ------
    ValueError
        An unknown reading or behaviour, ``n`` not an integer >= 1, ``rng`` not a
        ``numpy.random.Generator``, or a geometry whose free space the reading's box misses.
    """
    if reading == "teacher_visits":
        raise ValueError(
            "reading 'teacher_visits' draws from the states the teacher visits in a "
            "demonstration stream (the demonstration pool of analyses.table1.sample_states), "
            f"not from a placement; place() draws one of {PLACED}"
        )
    if reading not in PLACED:
        raise ValueError(f"unknown placement reading {reading!r}; expected one of {PLACEMENTS}")
    b = check_behaviour(behaviour)
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n must be an integer >= 1, got {n!r}")
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng={rng!r}; expected a numpy.random.Generator")
    if not isinstance(geometry, ArenaGeometry):
        raise ValueError(f"geometry={geometry!r}; expected an ArenaGeometry")
    states = _draw(reading, b, int(n), rng, teacher, geometry)
    rows = []
    for s in states:
        teacher.reset_episode(b)
        action = teacher.action(s, b)
        rows.append((b, s.x, s.y, s.phi, *vision_frame(s, b, geometry), action))
    return pd.DataFrame(rows, columns=list(COLUMNS))


def _draw(
    reading: str,
    behaviour: str,
    n: int,
    rng: np.random.Generator,
    teacher: object,
    geometry: ArenaGeometry,
) -> list[State]:
    """``n`` free states of ``reading``, rejecting every draw where the robot cannot stand."""
    g = geometry
    out: list[State] = []
    for _ in range(MAX_DRAWS_PER_STATE * n):
        if reading == "episode_starts":
            s = State(*teacher.sample_start_state(behaviour, rng))
        elif reading == "free_space":
            s = State(
                float(rng.uniform(0.0, g.depth)),
                float(rng.uniform(-g.half_width, g.half_width)),
                float(rng.uniform(-math.pi, math.pi)),
            )
        else:  # the authors' box
            x = float(rng.uniform(*AUTHORS_BOX["x"]))
            y = float(rng.uniform(*AUTHORS_BOX["y"]))
            phi = float(rng.uniform(-math.pi, math.pi)) if reading.endswith("any_heading") else 0.0
            s = State(x, y, phi)
        if is_free(s.x, s.y, g):
            out.append(s)
            if len(out) == n:
                return out
    raise ValueError(
        f"reading {reading!r} gave only {len(out)} free states of {n} in "
        f"{MAX_DRAWS_PER_STATE * n} draws; its placements miss the robot's free space in "
        f"this arena ({g.as_dict()})"
    )


__all__ = ["AUTHORS_BOX", "BEHAVIOURS", "COLUMNS", "PLACED", "PLACEMENTS", "place"]
