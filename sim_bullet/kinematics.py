"""Pure-numpy kinematic twin of the arena (same geometry, step sizes and collisions).

The twin applies the DESIGN kinematics exactly: forward / backward move ``step`` units along
the heading (x -= cos(phi) d, y -= sin(phi) d), a turn changes phi by ``turn`` rad in place.
Collisions are handled like the physical robot, whose wheels cannot slip sideways: a
translation that would make the circular footprint overlap a wall or the table is cut short
at the point of contact (the robot stops against the obstacle; it does not slide along it).
Turns never collide (the footprint is a circle around the state point).
"""

from __future__ import annotations

import math

from .geometry import (
    DEFAULT_GEOMETRY,
    ArenaGeometry,
    check_free,
    clearance,
    is_free,
    step_kinematics,
)
from .vocabulary import State, check_action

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


class KinematicTwin:
    """Embodiment protocol backed by the exact DESIGN kinematics (no physics).

    Parameters
    ----------
    behaviour : str or None
        Behaviour context of :meth:`vision_frame` (None or 'go': nearest wall; 'pick'/'lift':
        front wall). Change it with :meth:`set_behaviour`.
    geometry : ArenaGeometry
        The arena (shared with the PyBullet arena).
    state : State, optional
        Initial state (default: the middle of the arena facing the front wall).
    """

    def __init__(
        self,
        behaviour: str | None = None,
        geometry: ArenaGeometry = DEFAULT_GEOMETRY,
        state: object | None = None,
        step: float = NOMINAL_STEP,
        turn: float = NOMINAL_TURN,
    ) -> None:
        from .embodiment import BehaviourContext  # local: avoid an import cycle

        self.geometry = geometry
        self.step_size = float(step)
        self.turn_size = float(turn)
        self._ctx = BehaviourContext(behaviour, geometry)
        self._state = check_free(
            state if state is not None else State(geometry.depth / 2, 0.0, 0.0), geometry
        )
        self.collided = False

    @property
    def behaviour(self) -> str | None:
        """Current behaviour context of the vision frame."""
        return self._ctx.behaviour

    def set_behaviour(self, behaviour: str | None) -> None:
        """Set the behaviour context (validated) used by :meth:`vision_frame`."""
        self._ctx.set(behaviour)

    def reset(self, state: object) -> State:
        """Place the robot exactly at ``state`` (must be in the free space)."""
        self._state = check_free(state, self.geometry)
        self.collided = False
        return self._state

    def apply(self, action: str) -> State:
        """One control step; sets :attr:`collided` when the move was cut short."""
        check_action(action)
        self._state, self.collided = kinematic_step(
            self._state, action, self.geometry, self.step_size, self.turn_size
        )
        return self._state

    @property
    def state(self) -> State:
        """Current state."""
        return self._state

    def vision_frame(self, state: object | None = None) -> tuple[float, float, float]:
        """Vision frame of ``state`` (default: current) for the current behaviour."""
        return self._ctx.vision_frame(self._state if state is None else state)

    def teacher_action(self, behaviour: str, state: object | None = None) -> str:
        """The teacher's action for ``behaviour`` in ``state`` (default: current state)."""
        from .teacher import teacher_action

        return teacher_action(self._state if state is None else state, behaviour)

    def close(self) -> None:
        """No resources to free (symmetry with :class:`BulletEmbodiment`)."""

    def __enter__(self) -> KinematicTwin:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"KinematicTwin(state={tuple(self._state)!r}, behaviour={self.behaviour!r})"

    @staticmethod
    def distance(a: State, b: State) -> float:
        """Planar distance between two states (units)."""
        return math.hypot(a.x - b.x, a.y - b.y)
