"""The embodiment protocol: what the model needs from a body in a world.

``mirror_analysis`` never imports a physics engine. Where it must act (closed-loop
performance, the Table 1 protocol), it talks to any object with this shape; ``sim_bullet``
implements it with PyBullet and with a pure-numpy kinematic twin.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable


@runtime_checkable
class StateLike(Protocol):
    """A robot state in paper units (x from the front wall, y lateral, phi heading)."""

    @property
    def x(self) -> float: ...

    @property
    def y(self) -> float: ...

    @property
    def phi(self) -> float: ...


@runtime_checkable
class Embodiment(Protocol):
    """Reset to a state, apply an action, read the state, ask the teacher.

    ``vision_frame`` returns the (x, y, phi) the network sees, i.e. the state measured
    from the nearest wall as the paper's high-level vision does (docs/arena.md section 2).
    """

    def reset(self, state: StateLike) -> StateLike: ...

    def apply(self, action: str) -> StateLike: ...

    @property
    def state(self) -> StateLike: ...

    def vision_frame(self, state: StateLike | None = None) -> tuple[float, float, float]: ...

    def teacher_action(self, behaviour: str, state: StateLike | None = None) -> str: ...
