"""Arena geometry in paper units and the frames the paper's high-level vision uses.

Units: 1 paper unit = 3 cm. The arena is 66 units deep (x from the front wall) by 54 units
wide (y from -27 to +27, y < 0 toward the right wall). The table stands at the middle of the
front wall (the origin) with the target object on it.

All functions here are pure (no physics); the PyBullet arena and the kinematic twin share them.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from .vocabulary import State, as_state, check_behaviour, wrap_angle

#: Names of the four walls, in the tie-breaking order of :func:`nearest_wall`.
WALLS: tuple[str, ...] = ("front", "back", "right", "left")


@dataclass(frozen=True)
class ArenaGeometry:
    """Geometry of the arena, robot footprint, table and camera, in paper units.

    Parameters
    ----------
    depth, width : float
        Inner size of the arena (x extent, y extent).
    unit_m : float
        Metres per paper unit.
    robot_radius : float
        Radius of the robot's circular footprint (the chassis); the state point is its centre.
    table_depth, table_half_width : float
        The table occupies x in [0, table_depth], |y| <= table_half_width.
    target_x : float
        x of the target object on the table (at y = 0).
    view_depth, view_width : float
        The robot's field of view (the authors' simulator): a rectangle in the robot's frame,
        ``view_depth`` units ahead of the robot (16, the rows of the view grid) by
        ``view_width`` units across (24, its columns), centred on the heading; see
        :func:`view_position`.
    """

    depth: float = 66.0
    width: float = 54.0
    unit_m: float = 0.03
    robot_radius: float = 1.5
    table_depth: float = 1.0
    table_half_width: float = 6.0
    target_x: float = 0.0
    view_depth: float = 16.0
    view_width: float = 24.0

    def __post_init__(self) -> None:
        for name in ("depth", "width", "unit_m", "robot_radius", "view_depth", "view_width"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"ArenaGeometry.{name}={v!r}; expected a positive finite number")
        if not 0 <= self.table_depth < self.depth / 2:
            raise ValueError(f"table_depth={self.table_depth!r}; expected in [0, depth/2)")
        if not 0 <= self.table_half_width < self.width / 2:
            raise ValueError(f"table_half_width={self.table_half_width!r}; expected < width/2")

    @property
    def half_width(self) -> float:
        """Half the arena width (27 units by default)."""
        return self.width / 2.0

    def as_dict(self) -> dict[str, float]:
        """JSON-serialisable description (used in cache keys and metadata)."""
        return {k: float(v) for k, v in asdict(self).items()}


DEFAULT_GEOMETRY = ArenaGeometry()


def check_in_arena(state: object, geometry: ArenaGeometry = DEFAULT_GEOMETRY) -> State:
    """Validate that a state lies inside the arena rectangle; return it as a ``State``.

    Raises
    ------
    ValueError
        If the state is not finite or lies outside x in [0, depth], |y| <= width / 2.
    """
    s = as_state(state)
    g = geometry
    if not (0.0 <= s.x <= g.depth):
        raise ValueError(f"state x={s.x!r} is outside the arena; expected 0 <= x <= {g.depth}")
    if not (-g.half_width <= s.y <= g.half_width):
        raise ValueError(
            f"state y={s.y!r} is outside the arena; expected {-g.half_width} <= y <= {g.half_width}"
        )
    return State(s.x, s.y, wrap_angle(s.phi))


def table_clearance(x: float, y: float, geometry: ArenaGeometry = DEFAULT_GEOMETRY) -> float:
    """Distance from the point (x, y) to the table's footprint (0 inside it)."""
    dx = max(x - geometry.table_depth, 0.0)
    dy = max(abs(y) - geometry.table_half_width, 0.0)
    return math.hypot(dx, dy)


#: States whose footprint overlaps a wall or the table by at most this much (units, 3 mm) are
#: accepted by :func:`check_free`: physical contacts penetrate slightly (at most 0.07 units
#: measured in 100,000 recorded steps), and recorded states must be valid reset targets.
FREE_TOLERANCE = 0.1


def clearance(x: float, y: float, geometry: ArenaGeometry = DEFAULT_GEOMETRY) -> float:
    """Signed gap between the robot's footprint at (x, y) and the nearest wall or the table."""
    g = geometry
    r = g.robot_radius
    return min(
        x - r,
        g.depth - r - x,
        g.half_width - r - abs(y),
        table_clearance(x, y, g) - r,
    )


def is_free(
    x: float, y: float, geometry: ArenaGeometry = DEFAULT_GEOMETRY, tolerance: float = 0.0
) -> bool:
    """Whether the footprint at (x, y) overlaps no wall and no table (by more than tolerance)."""
    return clearance(x, y, geometry) >= -tolerance - 1e-9


def check_free(state: object, geometry: ArenaGeometry = DEFAULT_GEOMETRY) -> State:
    """Validate that the robot can stand at ``state`` (inside the arena, clear of the table).

    Raises
    ------
    ValueError
        If the state is not finite, outside the arena, or the robot's footprint would overlap
        a wall or the table.
    """
    s = check_in_arena(state, geometry)
    if not is_free(s.x, s.y, geometry, FREE_TOLERANCE):
        g = geometry
        r = g.robot_radius
        raise ValueError(
            f"state {tuple(s)!r} is outside the robot's free space; expected "
            f"{r} <= x <= {g.depth - r}, |y| <= {g.half_width - r} and at least {r} units "
            f"from the table (x <= {g.table_depth}, |y| <= {g.table_half_width}), "
            f"up to {FREE_TOLERANCE} units of overlap tolerated"
        )
    return s


def wall_distances(state: State, geometry: ArenaGeometry = DEFAULT_GEOMETRY) -> tuple[float, ...]:
    """Distances to the (front, back, right, left) walls."""
    g = geometry
    return (state.x, g.depth - state.x, g.half_width + state.y, g.half_width - state.y)


def nearest_wall(state: State, geometry: ArenaGeometry = DEFAULT_GEOMETRY) -> int:
    """Index into :data:`WALLS` of the nearest wall; ties go to the earlier wall in ``WALLS``."""
    d = wall_distances(state, geometry)
    best = 0
    for i in range(1, 4):
        if d[i] < d[best]:
            best = i
    return best


def wall_frame(
    state: State, wall: int, geometry: ArenaGeometry = DEFAULT_GEOMETRY
) -> tuple[float, float, float]:
    """The state seen with ``wall`` playing the front wall (the arena rotated, not mirrored).

    Returns ``(vx, vy, vphi)``: distance to that wall, lateral position along it from its
    midpoint (negative = to the right when facing the wall, as y for the front wall), and the
    heading relative to facing that wall, wrapped to (-pi, pi].
    """
    g = geometry
    x, y, phi = state
    mid = g.depth / 2.0
    if wall == 0:  # front
        return (x, y, wrap_angle(phi))
    if wall == 1:  # back: facing it is phi = pi; its right-hand side is y > 0
        return (g.depth - x, -y, wrap_angle(phi - math.pi))
    if wall == 2:  # right wall (y = -W/2): facing it is phi = +pi/2; its right is x > mid
        return (g.half_width + y, mid - x, wrap_angle(phi - math.pi / 2))
    if wall == 3:  # left wall (y = +W/2): facing it is phi = -pi/2; its right is x < mid
        return (g.half_width - y, x - mid, wrap_angle(phi + math.pi / 2))
    raise ValueError(f"wall index {wall!r}; expected 0..3")


def vision_frame(
    state: object,
    behaviour: str | None = None,
    geometry: ArenaGeometry = DEFAULT_GEOMETRY,
) -> tuple[float, float, float]:
    """The paper's high-level vision: the state relative to the nearest wall.

    For ``behaviour`` None or 'go' the arena is folded (rotated) so that the nearest wall plays
    the front wall (:func:`wall_frame` of :func:`nearest_wall`). For 'pick' and 'lift' the frame
    is the front wall's, i.e. the raw state, with x clipped to [0, depth / 2] (these behaviours
    never leave the front half; the clip only guards the encoder range).

    Guarantees ``0 <= vx <= depth/2`` (33), ``|vy| <= depth/2`` (33), ``-pi < vphi <= pi``.
    """
    s = check_in_arena(state, geometry)
    b = check_behaviour(behaviour, allow_none=True)
    if b in ("pick", "lift"):
        return (min(s.x, geometry.depth / 2.0), s.y, s.phi)
    return wall_frame(s, nearest_wall(s, geometry), geometry)


def vision_frame_unchecked(
    state: State, behaviour: str | None, geometry: ArenaGeometry = DEFAULT_GEOMETRY
) -> tuple[float, float, float]:
    """:func:`vision_frame` without input validation (for trusted states in hot loops)."""
    if behaviour == "pick" or behaviour == "lift":
        return (min(state.x, geometry.depth / 2.0), state.y, state.phi)
    return wall_frame(state, nearest_wall(state, geometry), geometry)


def target_polar(state: State, geometry: ArenaGeometry = DEFAULT_GEOMETRY) -> tuple[float, float]:
    """Distance to the target and its bearing in the robot's view (positive = to the right)."""
    dx = geometry.target_x - state.x
    dy = -state.y
    dist = math.hypot(dx, dy)
    # Heading direction in (x, y) is (-cos phi, -sin phi); angles in the (x, y) plane grow
    # toward the robot's right, so the bearing is the target angle minus the heading angle.
    bearing = wrap_angle(math.atan2(dy, dx) - (state.phi - math.pi))
    return dist, bearing


def view_position(state: State, geometry: ArenaGeometry = DEFAULT_GEOMETRY) -> tuple[float, float]:
    """Where the target sits in the robot's view: ``(a, b)`` in view-grid units.

    The authors' formula, with the target at the origin (the middle of the front wall):
    ``d = sqrt(x^2 + y^2)``, ``th = atan(y / x) - phi``, ``a = 16 - d cos(th)``,
    ``b = 12 + d sin(th)`` (with the defaults ``view_depth = 16``, ``view_width = 24``).
    ``th`` is the target's bearing, positive to the robot's right (the same angle as
    :func:`target_polar`'s bearing), so ``d cos(th)`` is the target's distance ahead of the
    robot and ``d sin(th)`` its offset to the right. Row ``a`` counts from the far edge of the
    view (``a = 15`` is the nearest row, a target 0 to 1 unit ahead); column ``b`` grows to the
    robot's right (``b = 12`` is straight ahead). ``atan(y / x)`` is computed as
    ``atan2(y, x)``: equal for x > 0 and defined at x = 0 (a robot against the front wall),
    where ``y / x`` is not.
    """
    x = state.x - geometry.target_x
    y = state.y
    d = math.hypot(x, y)
    th = math.atan2(y, x) - state.phi
    return (geometry.view_depth - d * math.cos(th), geometry.view_width / 2.0 + d * math.sin(th))


def in_view(a: float, b: float, geometry: ArenaGeometry = DEFAULT_GEOMETRY) -> bool:
    """Whether the view position ``(a, b)`` lies in the view: ``0 <= a < 16``, ``0 <= b < 24``."""
    return 0.0 <= a < geometry.view_depth and 0.0 <= b < geometry.view_width


def target_in_view(state: State, geometry: ArenaGeometry = DEFAULT_GEOMETRY) -> bool:
    """Whether the target is in the robot's field of view, the authors' 16 x 24 rectangle.

    Visible iff ``0 <= a < 16`` and ``0 <= b < 24`` for ``(a, b) =``
    :func:`view_position`: at most 16 units ahead (and not behind), at most 12 to either side.
    """
    return in_view(*view_position(state, geometry), geometry)


def step_kinematics(state: State, action: str, step: float = 0.9, turn: float = 0.1) -> State:
    """The authors' step without collisions: forward/backward 0.9 along the heading, turn 0.1."""
    x, y, phi = state
    if action == "forward":
        return State(x - math.cos(phi) * step, y - math.sin(phi) * step, phi)
    if action == "backward":
        return State(x + math.cos(phi) * step, y + math.sin(phi) * step, phi)
    if action == "right":
        return State(x, y, wrap_angle(phi + turn))
    if action == "left":
        return State(x, y, wrap_angle(phi - turn))
    raise ValueError(f"unknown action {action!r}; expected one of forward, backward, right, left")
