"""sim_bullet: the PyBullet arena of the mirror-neuron model (knows nothing of networks).

A differential-drive robot in the authors' arena (66 x 54 units, 1 unit = 3 cm), the teacher's
'go', 'pick' (actor-critic docking) and 'lift' behaviours, demonstration recording, and the
embodiment protocol (:class:`BulletEmbodiment`, :class:`KinematicTwin`) that the model drives.
See docs/arena.md.
"""

from ._cache import default_cache_dir, resolve_cache_dir
from .arena import Arena, ArenaConfig, robot_urdf_path
from .demonstrations import (
    COLUMNS,
    DemonstrationConfig,
    record_demonstrations,
    write_demonstrations,
)
from .docking import DockingPolicy, ScriptedDocking, load_or_train_docking, train_docking
from .docking_task import DockingConfig
from .embodiment import BulletEmbodiment, KinematicTwin
from .geometry import (
    DEFAULT_GEOMETRY,
    WALLS,
    ArenaGeometry,
    nearest_wall,
    target_polar,
    vision_frame,
    wall_frame,
)
from .plotting import plot_trajectories
from .teacher import Teacher, TeacherConfig, sample_start_state, teacher_action
from .vocabulary import ACTIONS, BEHAVIOURS, State, wrap_angle

__all__ = [
    "ACTIONS",
    "BEHAVIOURS",
    "COLUMNS",
    "DEFAULT_GEOMETRY",
    "WALLS",
    "Arena",
    "ArenaConfig",
    "ArenaGeometry",
    "BulletEmbodiment",
    "DemonstrationConfig",
    "DockingConfig",
    "DockingPolicy",
    "KinematicTwin",
    "ScriptedDocking",
    "State",
    "Teacher",
    "TeacherConfig",
    "default_cache_dir",
    "load_or_train_docking",
    "nearest_wall",
    "plot_trajectories",
    "record_demonstrations",
    "resolve_cache_dir",
    "robot_urdf_path",
    "sample_start_state",
    "target_polar",
    "teacher_action",
    "train_docking",
    "vision_frame",
    "wall_frame",
    "wrap_angle",
    "write_demonstrations",
]
