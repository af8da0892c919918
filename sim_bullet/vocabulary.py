"""Shared vocabulary of the arena: actions, behaviours and the robot state.

These names are the data contract with ``mirror_analysis`` (docs/arena.md section 8).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

ACTIONS: tuple[str, ...] = ("forward", "backward", "right", "left")
BEHAVIOURS: tuple[str, ...] = ("go", "pick", "lift")

ACTION_INDEX: dict[str, int] = {a: i for i, a in enumerate(ACTIONS)}
#: A robot in a behaviour: the behaviour, the state and that state's vision frame (the
#: leading columns of a demonstration table and of a Table 1 placement).
SITUATION_COLUMNS: tuple[str, ...] = (
    "behaviour",
    "x",
    "y",
    "phi",
    "vision_x",
    "vision_y",
    "vision_phi",
)


class State(NamedTuple):
    """Robot state in paper units (1 unit = 3 cm).

    Attributes
    ----------
    x : float
        Distance of the robot's axle midpoint from the front wall, in [0, 66].
    y : float
        Lateral offset from the arena's midline, in [-27, 27]; y < 0 toward the right wall.
    phi : float
        Heading, 0 = facing the front wall, positive = rotated right, wrapped to (-pi, pi].
    """

    x: float
    y: float
    phi: float


def wrap_angle(a: float) -> float:
    """Wrap an angle to (-pi, pi]."""
    w = math.fmod(a + math.pi, 2.0 * math.pi)
    if w < 0.0:
        w += 2.0 * math.pi
    w -= math.pi
    # fmod maps +pi to -pi: the interval is half-open at -pi.
    if w <= -math.pi:
        w += 2.0 * math.pi
    return w


def check_action(action: Any) -> str:
    """Return ``action`` if it is one of :data:`ACTIONS`, else raise ``ValueError``."""
    if not isinstance(action, str) or action not in ACTION_INDEX:
        raise ValueError(f"unknown action {action!r}; expected one of {ACTIONS}")
    return action


def check_behaviour(behaviour: Any, *, allow_none: bool = False) -> str | None:
    """Return ``behaviour`` if it is one of :data:`BEHAVIOURS`, else raise ``ValueError``."""
    if behaviour is None and allow_none:
        return None
    if not isinstance(behaviour, str) or behaviour not in BEHAVIOURS:
        extra = " or None" if allow_none else ""
        raise ValueError(f"unknown behaviour {behaviour!r}; expected one of {BEHAVIOURS}{extra}")
    return behaviour


def as_state(state: Any) -> State:
    """Convert anything with x, y, phi (attributes or a length-3 sequence) to a finite ``State``.

    Raises
    ------
    ValueError
        If a component is missing, not a real number, or not finite (NaN or inf).
    """
    try:
        if hasattr(state, "x") and hasattr(state, "y") and hasattr(state, "phi"):
            vals = (state.x, state.y, state.phi)
        else:
            vals = tuple(state)
            if len(vals) != 3:
                raise ValueError
        x, y, phi = (float(v) for v in vals)
    except (TypeError, ValueError):
        raise ValueError(
            f"state {state!r} is not a state; expected (x, y, phi) as three real numbers"
        ) from None
    for name, v in (("x", x), ("y", y), ("phi", phi)):
        if not math.isfinite(v):
            raise ValueError(f"state {name}={v!r} is not finite; expected a real number")
    return State(x, y, phi)
