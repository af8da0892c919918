"""The kinematic twin's step: the authors' kinematics, stopping at contact (pure numpy).

:func:`kinematic_step` is the step of :class:`~sim_bullet.embodiment.KinematicTwin` (same
geometry, step sizes and collisions as the arena); :data:`NOMINAL_STEP` and
:data:`NOMINAL_TURN` are its step sizes.

The twin applies the authors' kinematics exactly: forward / backward move ``step`` units along
the heading (x -= cos(phi) d, y -= sin(phi) d), a turn changes phi by ``turn`` rad in place.
Collisions are handled like the physical robot, whose wheels cannot slip sideways: a
translation that would make the circular footprint overlap a wall or the table is cut short
at the point of contact (the robot stops against the obstacle; it does not slide along it).
Turns never collide (the footprint is a circle around the state point).
"""

from __future__ import annotations

from .geometry import DEFAULT_GEOMETRY, ArenaGeometry, clearance, is_free, step_kinematics
from .vocabulary import State

NOMINAL_STEP = 0.9
NOMINAL_TURN = 0.1


def kinematic_step(
    state: State,
    action: str,
    geometry: ArenaGeometry = DEFAULT_GEOMETRY,
    step: float = NOMINAL_STEP,
    turn: float = NOMINAL_TURN,
) -> tuple[State, bool]:
    """One control step of the twin; returns the new state and whether the robot collided."""
    new = step_kinematics(state, action, step, turn)
    if action in ("right", "left") or is_free(new.x, new.y, geometry):
        return new, False
    # A start that already overlaps slightly (a state recorded from the physics) may move as
    # long as it does not go deeper; otherwise the move stops at contact.
    floor = min(0.0, clearance(state.x, state.y, geometry))
    if clearance(new.x, new.y, geometry) >= floor:
        return new, False
    # Bisection for the largest admissible fraction of the move (the start is admissible).
    lo, hi = 0.0, 1.0
    dx, dy = new.x - state.x, new.y - state.y
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        if clearance(state.x + mid * dx, state.y + mid * dy, geometry) >= floor:
            lo = mid
        else:
            hi = mid
    return State(state.x + lo * dx, state.y + lo * dy, state.phi), True
