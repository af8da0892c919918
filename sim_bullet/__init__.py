"""sim_bullet: the PyBullet arena of the mirror-neuron model (knows nothing of networks).

A differential-drive robot in the authors' arena (66 x 54 units, 1 unit = 3 cm), the teacher's
'go', 'pick' (actor-critic docking) and 'lift' behaviours, demonstration recording, and the
embodiment protocol (:class:`BulletEmbodiment`, :class:`KinematicTwin`) that the model drives.
See docs/arena.md.
"""

from __future__ import annotations

import importlib
from typing import Any

#: The module of each public name, imported on first use: importing ``sim_bullet`` (or one of
#: its light modules, e.g. ``sim_bullet.workers`` for a command's ``--help``) does not load the
#: physics engine until a name that needs it is used.
_LAZY: dict[str, str] = {
    **dict.fromkeys(("default_cache_dir", "resolve_cache_dir"), "._cache"),
    **dict.fromkeys(("Arena", "ArenaConfig", "robot_urdf_path"), ".arena"),
    **dict.fromkeys(
        ("COLUMNS", "DemonstrationConfig", "record_demonstrations", "write_demonstrations"),
        ".demonstrations",
    ),
    **dict.fromkeys(
        ("DockingPolicy", "ScriptedDocking", "load_or_train_docking", "train_docking"),
        ".docking",
    ),
    "DockingConfig": ".docking_task",
    **dict.fromkeys(("BulletEmbodiment", "KinematicTwin"), ".embodiment"),
    **dict.fromkeys(
        (
            "DEFAULT_GEOMETRY",
            "WALLS",
            "ArenaGeometry",
            "nearest_wall",
            "target_polar",
            "vision_frame",
            "wall_frame",
        ),
        ".geometry",
    ),
    "plot_trajectories": ".plotting",
    **dict.fromkeys(
        ("Teacher", "TeacherConfig", "sample_start_state", "teacher_action"), ".teacher"
    ),
    **dict.fromkeys(("ACTIONS", "BEHAVIOURS", "State", "wrap_angle"), ".vocabulary"),
}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    """A public name, imported from its module on first use (then kept)."""
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(_LAZY[name], __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
