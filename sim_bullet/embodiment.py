"""The embodiment protocol and its two backends: the PyBullet arena and the kinematic twin.

:class:`BulletEmbodiment` drives the PyBullet :class:`~sim_bullet.arena.Arena`;
:class:`KinematicTwin` applies the authors' kinematics exactly
(:func:`~sim_bullet.kinematics.kinematic_step`, no physics). Both share the behaviour context
of their vision frame (:class:`BehaviourContext`).

The protocol (structural, used by ``mirror_analysis`` without importing this package):
``reset(state)``, ``apply(action)``, ``state``, ``vision_frame(state=None)``,
``teacher_action(behaviour, state=None)``. The behaviour context of the vision frame is set
with the constructor argument ``behaviour`` or :meth:`set_behaviour`.
"""

from __future__ import annotations

import math

from .arena import Arena, ArenaConfig
from .geometry import DEFAULT_GEOMETRY, ArenaGeometry, check_free, vision_frame
from .kinematics import NOMINAL_STEP, NOMINAL_TURN, kinematic_step
from .teacher import teacher_action
from .vocabulary import State, check_action, check_behaviour


class BehaviourContext:
    """The behaviour whose frame :meth:`vision_frame` uses (None = nearest wall, like 'go')."""

    def __init__(self, behaviour: str | None, geometry: ArenaGeometry = DEFAULT_GEOMETRY) -> None:
        self.geometry = geometry
        self.behaviour = check_behaviour(behaviour, allow_none=True)

    def set(self, behaviour: str | None) -> None:
        """Validate and set the behaviour."""
        self.behaviour = check_behaviour(behaviour, allow_none=True)

    def vision_frame(self, state: object) -> tuple[float, float, float]:
        """Vision frame of ``state`` for the current behaviour."""
        return vision_frame(state, self.behaviour, self.geometry)


class BulletEmbodiment:
    """Embodiment protocol over a PyBullet :class:`Arena` (owns it unless one is given).

    Parameters
    ----------
    behaviour : str or None
        Behaviour context of :meth:`vision_frame`.
    arena : Arena, optional
        An existing arena to drive (not closed by :meth:`close`); default: a new one.
    config : ArenaConfig, optional
        Configuration of the new arena.
    gui : bool
        Open the new arena with the PyBullet GUI.
    """

    def __init__(
        self,
        behaviour: str | None = None,
        *,
        arena: Arena | None = None,
        config: ArenaConfig | None = None,
        gui: bool = False,
    ) -> None:
        self._owns = arena is None
        self.arena = arena if arena is not None else Arena(config, gui=gui)
        self.geometry = self.arena.geometry
        self._ctx = BehaviourContext(behaviour, self.geometry)

    @property
    def behaviour(self) -> str | None:
        """Current behaviour context of the vision frame."""
        return self._ctx.behaviour

    def set_behaviour(self, behaviour: str | None) -> None:
        """Set the behaviour context (validated) used by :meth:`vision_frame`."""
        self._ctx.set(behaviour)

    def reset(self, state: object) -> State:
        """Place the robot exactly at ``state`` at rest."""
        return self.arena.reset(state)

    def apply(self, action: str) -> State:
        """One physics control step."""
        return self.arena.apply(action)

    @property
    def state(self) -> State:
        """Current state."""
        return self.arena.state

    def vision_frame(self, state: object | None = None) -> tuple[float, float, float]:
        """Vision frame of ``state`` (default: current) for the current behaviour."""
        return self._ctx.vision_frame(self.arena.state if state is None else state)

    def teacher_action(self, behaviour: str, state: object | None = None) -> str:
        """The teacher's action for ``behaviour`` in ``state`` (default: current state)."""
        return teacher_action(self.arena.state if state is None else state, behaviour)

    def close(self) -> None:
        """Close the arena if this object created it (idempotent)."""
        if self._owns:
            self.arena.close()

    def __enter__(self) -> BulletEmbodiment:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class KinematicTwin:
    """Embodiment protocol backed by the authors' exact kinematics (no physics).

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
