"""Embodiment protocol backed by the PyBullet arena (see also :class:`KinematicTwin`).

The protocol (structural, used by ``mirror_analysis`` without importing this package):
``reset(state)``, ``apply(action)``, ``state``, ``vision_frame(state=None)``,
``teacher_action(behaviour, state=None)``. The behaviour context of the vision frame is set
with the constructor argument ``behaviour`` or :meth:`set_behaviour`.
"""

from __future__ import annotations

from .arena import Arena, ArenaConfig
from .geometry import DEFAULT_GEOMETRY, ArenaGeometry, vision_frame
from .vocabulary import State, check_behaviour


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
        from .teacher import teacher_action

        return teacher_action(self.arena.state if state is None else state, behaviour)

    def close(self) -> None:
        """Close the arena if this object created it (idempotent)."""
        if self._owns:
            self.arena.close()

    def __enter__(self) -> BulletEmbodiment:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
