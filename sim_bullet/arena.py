"""The PyBullet arena: walls, table, target and a differential-drive robot.

One :class:`Arena` owns one ``BulletClient`` (DIRECT by default, GUI on request); every
PyBullet call goes through it. World frame: X = x * unit (into the arena from the front wall),
Y = -y * unit (so the right wall, y = -27, is at Y = +0.81 m), Z up. The robot's yaw in the
world is ``pi - phi``.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from importlib import resources
from typing import Any, ClassVar

import numpy as np

from ._pybullet import BulletClient, pybullet, quiet_c_output
from .geometry import DEFAULT_GEOMETRY, ArenaGeometry, check_free
from .vocabulary import ACTIONS, State, check_action, wrap_angle

WHEEL_RADIUS_M = 0.02
AXLE_TRACK_M = 0.05  # distance between the wheel centres (URDF: y = +-0.025)
BASE_HEIGHT_M = WHEEL_RADIUS_M  # the base frame sits on the axle
#: Largest width or height (pixels) of :meth:`Arena.top_down_image`. TinyRenderer allocates
#: the whole frame at once (about 0.3 GB at 2048 x 2048, 1.2 GB at 4096 x 4096), so larger
#: sides exhaust memory, and zero or negative ones crash the renderer.
MAX_IMAGE_SIDE = 4096
#: ``changeDynamics`` activation state of the bodies that never move (see :meth:`Arena._build`).
STATIC_ACTIVATION = pybullet.ACTIVATION_STATE_ENABLE_SLEEPING | pybullet.ACTIVATION_STATE_SLEEP
_VELOCITY = pybullet.VELOCITY_CONTROL
_REST = (0.0, 0.0)  # wheel velocities of the braking substeps


def _check_image_side(value: object, name: str, note: str = "") -> None:
    """Refuse an image side that is not an integer in 1 .. :data:`MAX_IMAGE_SIDE`.

    ``note`` follows the value in the message (e.g. where the value came from).
    """
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, np.integer))
        or not 1 <= value <= MAX_IMAGE_SIDE
    ):
        raise ValueError(
            f"top_down_image {name}={value!r}{note}; expected an integer in 1 .. {MAX_IMAGE_SIDE}"
        )


@dataclass(frozen=True)
class ArenaConfig:
    """Physics and control settings of the arena.

    Parameters
    ----------
    time_step : float
        Physics time step (s).
    substeps : int
        Physics steps per control step (the control step lasts ``substeps * time_step``).
    drive_substeps : int
        Of those, the first ``drive_substeps`` drive the wheels; the rest brake to rest, so
        every control step starts and ends (nearly) at rest and steps do not bleed into each
        other.
    step_units, turn_rad : float
        The nominal step (the authors': 0.9 units, 0.1 rad); used for the wheel velocities.
    forward_gain, turn_gain : float
        Calibration factors multiplying the nominal wheel velocities (measured with
        ``python -m sim_bullet.calibration``, see docs/arena.md).
    max_wheel_force : float
        Maximum motor torque (N m) of the velocity-controlled wheels.
    wheel_friction : float
        Lateral friction of the wheels (the caster and the chassis are frictionless).
    """

    time_step: float = 0.02
    substeps: int = 8
    drive_substeps: int = 5
    step_units: float = 0.9
    turn_rad: float = 0.1
    forward_gain: float = 1.0099
    turn_gain: float = 1.018
    max_wheel_force: float = 0.03
    wheel_friction: float = 2.0
    solver_iterations: int = 20
    geometry: ArenaGeometry = field(default_factory=lambda: DEFAULT_GEOMETRY)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.time_step) and 0 < self.time_step <= 0.05):
            raise ValueError(f"time_step={self.time_step!r}; expected in (0, 0.05] s")
        if not (isinstance(self.substeps, int) and self.substeps >= 1):
            raise ValueError(f"substeps={self.substeps!r}; expected an integer >= 1")
        if not (isinstance(self.drive_substeps, int) and 1 <= self.drive_substeps <= self.substeps):
            raise ValueError(f"drive_substeps={self.drive_substeps!r}; expected 1..substeps")
        for name in ("step_units", "turn_rad", "forward_gain", "turn_gain", "max_wheel_force"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"ArenaConfig.{name}={v!r}; expected a positive finite number")
        if not (isinstance(self.solver_iterations, int) and self.solver_iterations >= 1):
            raise ValueError(f"solver_iterations={self.solver_iterations!r}; expected int >= 1")
        if not (math.isfinite(self.wheel_friction) and self.wheel_friction >= 0):
            raise ValueError(f"wheel_friction={self.wheel_friction!r}; expected >= 0")

    def as_dict(self) -> dict[str, Any]:
        """JSON-serialisable description."""
        d = asdict(self)
        d["geometry"] = self.geometry.as_dict()
        return d

    def wheel_velocities(self, action: str) -> tuple[float, float]:
        """(left, right) wheel angular velocities (rad/s) while driving for ``action``."""
        t_drive = self.drive_substeps * self.time_step
        # Integral of a first-order-free ramp: distance = v * t_drive (velocity control is stiff).
        v = self.forward_gain * self.step_units * self.geometry.unit_m / t_drive / WHEEL_RADIUS_M
        w = self.turn_gain * self.turn_rad / t_drive * (AXLE_TRACK_M / 2.0) / WHEEL_RADIUS_M
        if action == "forward":
            return (v, v)
        if action == "backward":
            return (-v, -v)
        if action == "right":  # clockwise from above: left wheel forward
            return (w, -w)
        if action == "left":
            return (-w, w)
        raise ValueError(f"unknown action {action!r}; expected one of {ACTIONS}")


class PhysicsTimer:
    """Opt-in, process-wide accounting of the time spent in the physics calls of ``apply``.

    Used by ``benchmarks/bench_arena.py`` to split a demonstration run into bare PyBullet time
    (motor commands and ``stepSimulation``) and everything else, in the same run.
    """

    enabled: bool = False
    seconds: float = 0.0
    steps: int = 0

    @classmethod
    def reset(cls, enabled: bool = True) -> None:
        """Zero the counters and switch accounting on (or off)."""
        cls.enabled = enabled
        cls.seconds = 0.0
        cls.steps = 0


def robot_urdf_path() -> str:
    """Filesystem path of the robot URDF shipped as package data."""
    return str(resources.files("sim_bullet").joinpath("data/robot.urdf"))


class Arena:
    """A PyBullet world with the arena and the robot; owns one physics client.

    Parameters
    ----------
    config : ArenaConfig, optional
        Physics and control settings.
    gui : bool
        Open the PyBullet GUI instead of a headless DIRECT client.

    Examples
    --------
    >>> with Arena() as arena:
    ...     arena.reset(State(20.0, 0.0, 0.0))
    ...     s = arena.apply("forward")
    """

    #: The arena of :meth:`shared` (one per process), if any.
    _shared: ClassVar[Arena | None] = None

    def __init__(self, config: ArenaConfig | None = None, *, gui: bool = False) -> None:
        self.config = config if config is not None else ArenaConfig()
        self.geometry = self.config.geometry
        mode = pybullet.GUI if gui else pybullet.DIRECT
        with quiet_c_output():  # the C library's "argv[0]=" on connect, on fd 1
            self._client: BulletClient | None = BulletClient(connection_mode=mode)
        self.client_id: int = self._client._client
        self._velocities = {a: self.config.wheel_velocities(a) for a in ACTIONS}
        cfg = self.config
        self._forces = (cfg.max_wheel_force, cfg.max_wheel_force)
        self._drive_steps = range(cfg.drive_substeps)
        self._brake_steps = range(cfg.substeps - cfg.drive_substeps)
        self.rebuild()

    @classmethod
    def shared(cls, config: ArenaConfig | None = None) -> Arena:
        """This process's shared headless arena for ``config``, rebuilt as new (:meth:`rebuild`).

        For arenas made one after another (each demonstration segment starts a fresh world):
        they share one physics client and skip its connection (about 20 ms, a few per cent of
        a 2000-step segment). A call with another configuration closes the shared arena and
        makes a new one; so does a call after it was closed. Its users do not close it
        (except after a failure); it lasts as long as the process.
        """
        config = config if config is not None else ArenaConfig()
        arena = Arena._shared
        if arena is not None and type(arena) is cls and not arena.closed and arena.config == config:
            arena.rebuild()
            return arena
        if arena is not None:
            arena.close()
        Arena._shared = arena = cls(config)
        return arena

    # ------------------------------------------------------------------ construction
    @property
    def client(self) -> BulletClient:
        """The physics client (raises if the arena is closed)."""
        if self._client is None:
            raise RuntimeError("the arena is closed")
        return self._client

    def rebuild(self) -> None:
        """Discard the world and build it anew in the same client, as a new ``Arena(config)``.

        ``resetSimulation`` deletes the whole simulation, so the rebuilt world (bodies, ids,
        the robot at rest mid-arena) runs bit for bit as in a new client.
        """
        self._build()
        self.reset(State(self.geometry.depth / 2.0, 0.0, 0.0))

    def _build(self) -> None:
        p = self.client
        g = self.geometry
        u = g.unit_m
        p.resetSimulation()
        p.setGravity(0.0, 0.0, -9.81)
        p.setTimeStep(self.config.time_step)
        p.setPhysicsEngineParameter(
            deterministicOverlappingPairs=1, numSolverIterations=self.config.solver_iterations
        )
        plane = p.createCollisionShape(pybullet.GEOM_PLANE)
        self.floor_id = p.createMultiBody(0, plane)
        p.changeDynamics(self.floor_id, -1, lateralFriction=1.0)
        depth, hw = g.depth * u, g.half_width * u
        t, h = 0.02, 0.15  # wall thickness and height (m)
        walls = [  # (centre X, centre Y, half extents)
            ((-t / 2, 0.0), (t / 2, hw + t, h / 2)),  # front
            ((depth + t / 2, 0.0), (t / 2, hw + t, h / 2)),  # back
            ((depth / 2, hw + t / 2), (depth / 2, t / 2, h / 2)),  # right (Y = +hw)
            ((depth / 2, -hw - t / 2), (depth / 2, t / 2, h / 2)),  # left
        ]
        self.wall_ids = []
        for (cx, cy), half in walls:
            col = p.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half)
            vis = p.createVisualShape(
                pybullet.GEOM_BOX, halfExtents=half, rgbaColor=[0.7] * 3 + [1]
            )
            self.wall_ids.append(p.createMultiBody(0, col, vis, [cx, cy, h / 2]))
        th = 0.10
        half = (g.table_depth * u / 2, g.table_half_width * u, th / 2)
        col = p.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half)
        vis = p.createVisualShape(
            pybullet.GEOM_BOX, halfExtents=half, rgbaColor=[0.55, 0.35, 0.2, 1]
        )
        self.table_id = p.createMultiBody(0, col, vis, [half[0], 0.0, th / 2])
        rt = 0.02
        vis = p.createVisualShape(pybullet.GEOM_SPHERE, radius=rt, rgbaColor=[1.0, 0.55, 0.0, 1])
        self.target_id = p.createMultiBody(0, -1, vis, [max(g.target_x * u, rt), 0.0, th + rt])
        for body in (*self.wall_ids, self.table_id):
            p.changeDynamics(body, -1, lateralFriction=0.0)
        # The floor, walls, table and target never move. Asleep, these fixed bodies without
        # links drop out of each physics step's dynamics and bounding-box updates; the robot
        # collides with them bit for bit as with them awake (docs/arena.md, section 10).
        self.static_ids = (self.floor_id, *self.wall_ids, self.table_id, self.target_id)
        for body in self.static_ids:
            p.changeDynamics(body, -1, activationState=STATIC_ACTIVATION)
        self.robot_id = p.loadURDF(robot_urdf_path(), [depth / 2, 0.0, BASE_HEIGHT_M])
        joints = {
            p.getJointInfo(self.robot_id, j)[1].decode(): j
            for j in range(p.getNumJoints(self.robot_id))
        }
        self.wheel_joints = [joints["left_wheel_joint"], joints["right_wheel_joint"]]
        p.changeDynamics(self.robot_id, -1, lateralFriction=0.0)
        for caster in (joints["front_caster_joint"], joints["rear_caster_joint"]):
            p.changeDynamics(
                self.robot_id,
                caster,
                lateralFriction=0.0,
                rollingFriction=0.0,
                spinningFriction=0.0,
            )
        for j in self.wheel_joints:
            p.changeDynamics(self.robot_id, j, lateralFriction=self.config.wheel_friction)
        # Disable the default velocity motors so only our commands drive the wheels.
        p.setJointMotorControlArray(
            self.robot_id, self.wheel_joints, pybullet.VELOCITY_CONTROL, forces=[0.0, 0.0]
        )
        # PyBullet reports and places the base by its centre of mass; the state point is the
        # URDF link origin (the axle midpoint), offset from the COM by the inertial origin.
        self._com_offset = tuple(p.getDynamicsInfo(self.robot_id, -1)[3])

    # ------------------------------------------------------------------ protocol
    def reset(self, state: object) -> State:
        """Place the robot exactly at ``state`` at rest (wheels at rest too).

        Raises
        ------
        ValueError
            If the state is not finite or outside the robot's free space.
        """
        s = check_free(state, self.geometry)
        p = self.client
        u = self.geometry.unit_m
        yaw = math.pi - s.phi
        quat = (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))
        ox, oy, oz = self._com_offset
        c, sn = math.cos(yaw), math.sin(yaw)
        com = (s.x * u + c * ox - sn * oy, -s.y * u + sn * ox + c * oy, BASE_HEIGHT_M + oz)
        p.resetBasePositionAndOrientation(self.robot_id, com, quat)
        p.resetBaseVelocity(self.robot_id, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        for j in self.wheel_joints:
            p.resetJointState(self.robot_id, j, 0.0, 0.0)
        return self.state

    def apply(self, action: str) -> State:
        """Execute one control step of ``action`` and return the new state."""
        vl, vr = self._velocities[check_action(action)]
        if self._client is None:
            raise RuntimeError("the arena is closed")
        # Module functions with the client id: BulletClient's wrappers cost a call each.
        cid, rid, joints, forces = self.client_id, self.robot_id, self.wheel_joints, self._forces
        motors, step, ctrl = pybullet.setJointMotorControlArray, pybullet.stepSimulation, _VELOCITY
        timed = PhysicsTimer.enabled
        if timed:
            t0 = time.perf_counter()
        motors(rid, joints, ctrl, targetVelocities=(vl, vr), forces=forces, physicsClientId=cid)
        for _ in self._drive_steps:
            step(cid)
        if self._brake_steps:
            motors(rid, joints, ctrl, targetVelocities=_REST, forces=forces, physicsClientId=cid)
            for _ in self._brake_steps:
                step(cid)
        if timed:
            PhysicsTimer.seconds += time.perf_counter() - t0
            PhysicsTimer.steps += 1
        return self.state

    @property
    def state(self) -> State:
        """Current state in paper units."""
        if self._client is None:
            raise RuntimeError("the arena is closed")
        pos, quat = pybullet.getBasePositionAndOrientation(self.robot_id, self.client_id)
        qx, qy, qz, qw = quat
        yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        u = self.geometry.unit_m
        ox, oy, _ = self._com_offset  # planar correction (tilt is negligible, see tests)
        c, sn = math.cos(yaw), math.sin(yaw)
        px = pos[0] - (c * ox - sn * oy)
        py = pos[1] - (sn * ox + c * oy)
        return State(px / u, -py / u, wrap_angle(math.pi - yaw))

    def pose3d(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """Raw base position (m) and orientation quaternion (for tilt checks)."""
        return self.client.getBasePositionAndOrientation(self.robot_id)

    # ------------------------------------------------------------------ rendering
    def top_down_image(self, width: int = 320, height: int | None = None) -> np.ndarray:
        """RGB image (height x width x 3, uint8) of the arena seen from above (TinyRenderer).

        The front wall is at the top of the image, the right wall (y < 0) at the right.

        Parameters
        ----------
        width : int
            Image width in pixels, 1 .. :data:`MAX_IMAGE_SIDE` (4096).
        height : int, optional
            Image height in pixels, 1 .. 4096; by default the arena's aspect ratio
            (``width * depth / width_of_arena``, which must then also be at most 4096).

        Raises
        ------
        ValueError
            If ``width`` or ``height`` is not an integer in 1 .. 4096.
        """
        g = self.geometry
        u = g.unit_m
        depth, wid = g.depth * u, g.width * u
        _check_image_side(width, "width")
        if height is None:
            height = max(1, round(width * depth / wid))
            _check_image_side(height, "height", f" (from width={width} and the arena's aspect)")
        else:
            _check_image_side(height, "height")
        width, height = int(width), int(height)
        p = self.client
        cx = depth / 2
        eye_h = 6.0
        view = p.computeViewMatrix([cx, 0.0, eye_h], [cx, 0.0, 0.0], [-1.0, 0.0, 0.0])
        fov = 2 * math.degrees(math.atan((depth / 2 + 0.05) / eye_h))
        proj = p.computeProjectionMatrixFOV(fov, width / height, 0.1, eye_h + 1.0)
        _, _, rgba, _, _ = p.getCameraImage(
            width, height, view, proj, renderer=pybullet.ER_TINY_RENDERER
        )
        img = np.reshape(np.asarray(rgba, dtype=np.uint8), (height, width, 4))
        return img[:, :, :3].copy()

    # ------------------------------------------------------------------ lifetime
    def close(self) -> None:
        """Disconnect the physics client (idempotent)."""
        if self._client is not None:
            try:
                self._client.disconnect()
            finally:
                self._client = None

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` has been called."""
        return self._client is None

    def __enter__(self) -> Arena:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:  # pragma: no cover - best effort at interpreter exit
        try:
            self.close()
        except Exception:
            pass
