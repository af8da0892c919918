"""The docking task of the authors' learner: configuration, state code, reward, world, starts.

What the actor-critic docking learner of :mod:`sim_bullet.docking` sees and meets, for a batch
of robots at once, as the authors' simulator has it (docs/authors_simulator.md, 'Docking';
ModelDB 83528, ``src/fun_special/reinforcement.c`` and the docking script ``v/CortexDocking``).
Positions are the learner's: x is the distance from the table (the target at the origin), y
the lateral offset, phi the heading.

* **View position** (:func:`learner_view_position`): the target at ``a = 16 - d cos th``,
  ``b = 12 + d sin th`` in the 16 x 24 view grid, ``d = sqrt(x^2 + y^2)``, ``th = atan(y / x)
  - phi`` (the arctangent of the ratio, as the authors write it), clipped onto the grid
  (``a`` to [0, 15], ``b`` to [0, 23]): a target outside the view is perceived on the edge.
* **State code** (:func:`state_code`): 7 heading bands x the 16 x 24 view grid (2,688 units).
  The heading, clipped to +-45 deg, is ``s = 3 clip(phi / 45 deg, -1, 1)`` band units; band
  ``k`` (0..6) has weight ``exp(-(s - (k - 3))^2 / (2 0.5^2))``, normalised to sum 1. The
  view cell ``(X, Y)`` (integers) has ``exp(-((X - a)^2 + (Y - b)^2) / (2 1.5^2))``, peak 1,
  over the whole grid. A unit's value is the product. About 14 units' worth of activity per
  state: a broad, overlapping code.
* **Reward** (:func:`docking_reward`, in the state reached): the strongest unit of the code
  (:func:`code_winner`: the nearest view cell and heading band; at an exact tie the lower
  index, the first in the authors' scan) gives +1 when its cell lies within 2 of row 15 and
  column 11 and its band is the centre one; otherwise -0.3 when the cell is an edge row or
  column, or when the turned robot's side intrudes on the table (``x < 8 |sin phi|``);
  otherwise 0.
* **World**: :func:`learner_step`, a point robot without collisions (forward / backward
  ``x -= 0.9 cos phi``, ``y -= 0.9 sin phi``; right / left ``phi +- 0.1``, wrapped to
  [-pi, pi]); starts :func:`learner_starts` (x ~ U[0, 16), y ~ U[-12, 12), phi = 0, none
  rejected). For a robot with a footprint, :func:`batch_step` (the kinematic twin's step,
  stopping at contact) and :func:`sample_docking_starts` (the same box, where a robot can
  stand).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from .geometry import DEFAULT_GEOMETRY, ArenaGeometry
from .kinematics import NOMINAL_STEP, NOMINAL_TURN

#: Heading bands of the state code and the heading of the outermost band (45 deg).
N_HEADING = 7
MAX_HEADING = math.pi / 4.0
#: The view grid (rows ``a``, columns ``b``).
VIEW_ROWS, VIEW_COLS = 16, 24
START_HEADINGS: tuple[str, ...] = ("zero", "uniform")
#: The authors' placement box of their docking experiment, from the target: x in [0, 16),
#: y in [-12, 12), phi = 0.
DOCKING_START_BOX: dict[str, tuple[float, float]] = {"x": (0.0, 16.0), "y": (-12.0, 12.0)}


def _check_positive(cls: str, name: str, v: object) -> None:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v <= 0:
        raise ValueError(f"{cls}.{name}={v!r}; expected a positive number")


@dataclass(frozen=True)
class DockingConfig:
    """The authors' docking learner and the teacher's 'pick' rules (all in the cache key).

    The defaults are the authors' numbers (docs/authors_simulator.md, 'Docking'; the
    'pick' timeout is a reading, see 'The pick timeout: a reading').

    Parameters
    ----------
    seed : int
        Seed of the training stream (initial weights and starts).
    n_steps : int
        Training steps, one robot (the authors: 1,000,000).
    gamma : float
        Discount factor (0.9).
    lr_critic, lr_actor : float
        Learning rates (0.1 and 0.1).
    init_range : float
        Every weight starts uniform in ``[-init_range, init_range]`` (0.01).
    episode_steps : int
        The robot is re-placed after this many steps (50), and at every non-zero reward.
    view_sigma, heading_sigma : float
        Widths of the view Gaussian (1.5 cells) and of the heading code (0.5 bands).
    reward_dock, reward_fail : float
        Reward (+1) and penalty (-0.3).
    reward_row, reward_col, reward_radius : int
        The rewarded view cells: within ``reward_radius`` (2) of row 15 and column 11.
    reward_heading_radius : int
        The rewarded heading bands: within this many (0) of the centre band.
    side_length : float
        Penalty when ``x < side_length |sin phi|`` (8: the turned robot's side on the table).
    start_heading : {'zero', 'uniform'}
        Heading of the training starts: 0 (the authors) or uniform on (-pi, pi] (this
        project's learner for continue mode, where 'pick' starts at whatever heading 'go'
        enters the pick zone with; docs/arena.md, section 7).
    timeout, turn_steps : int
        The teacher's 'pick': after ``timeout`` steps (50, the reading of 200 calls of the
        authors' behaviour routine at 4 calls per step) it stops docking and turns left
        until the target leaves the view, for at most ``turn_steps`` steps (5: their 220
        calls), then ends.
    success_x, success_y, success_x_any : float
        'pick' succeeds (docked) when x < success_x and |y| < success_y, or x < success_x_any.
    """

    seed: int = 2004
    n_steps: int = 1_000_000
    gamma: float = 0.9
    lr_critic: float = 0.1
    lr_actor: float = 0.1
    init_range: float = 0.01
    episode_steps: int = 50
    view_sigma: float = 1.5
    heading_sigma: float = 0.5
    reward_dock: float = 1.0
    reward_fail: float = -0.3
    reward_row: int = 15
    reward_col: int = 11
    reward_radius: int = 2
    reward_heading_radius: int = 0
    side_length: float = 8.0
    start_heading: str = "zero"
    timeout: int = 50
    turn_steps: int = 5
    success_x: float = 3.0
    success_y: float = 4.0
    success_x_any: float = 1.0

    def __post_init__(self) -> None:
        c = "DockingConfig"
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise ValueError(f"{c}.seed={self.seed!r}; expected an int")
        if self.start_heading not in START_HEADINGS:
            raise ValueError(
                f"{c}.start_heading={self.start_heading!r}; expected one of {START_HEADINGS}"
            )
        for name in ("n_steps", "episode_steps", "timeout"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"{c}.{name}={v!r}; expected an integer >= 1")
        for name in (
            "reward_row",
            "reward_col",
            "reward_radius",
            "reward_heading_radius",
            "turn_steps",
        ):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ValueError(f"{c}.{name}={v!r}; expected an integer >= 0")
        for name in (
            "lr_critic",
            "lr_actor",
            "view_sigma",
            "heading_sigma",
            "side_length",
            "success_x",
            "success_y",
        ):
            _check_positive(c, name, getattr(self, name))
        for name in ("reward_dock", "reward_fail", "init_range", "success_x_any"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise ValueError(f"{c}.{name}={v!r}; expected a finite number")
        if self.init_range < 0:
            raise ValueError(f"{c}.init_range={self.init_range!r}; expected >= 0")
        if not (0 < self.gamma < 1):
            raise ValueError(f"{c}.gamma={self.gamma!r}; expected in (0, 1)")

    def as_dict(self) -> dict[str, Any]:
        """JSON-serialisable description."""
        return asdict(self)


# ---------------------------------------------------------------------------- the code
def learner_view_position(
    x: np.ndarray, y: np.ndarray, phi: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The target's position ``(a, b)`` in the view grid, before clipping (the learner's
    frame: x from the target). ``th = atan(y / x) - phi``, the arctangent of the ratio as
    the authors write it (for x > 0 the bearing ``atan2``; at x = 0 the limit +-pi/2)."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(x != 0.0, y / np.where(x != 0.0, x, 1.0), np.sign(y) * np.inf)
    th = np.arctan(ratio) - phi
    d = np.hypot(x, y)
    return VIEW_ROWS - d * np.cos(th), VIEW_COLS / 2.0 + d * np.sin(th)


def code_factors(
    x: np.ndarray, y: np.ndarray, phi: np.ndarray, cfg: DockingConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The state code's three factors: heading band weights ``(n, 7)`` (sum 1), view rows
    ``(n, 16)`` and view columns ``(n, 24)`` (peak 1); the code is their outer product."""
    a, b = learner_view_position(x, y, phi)
    a = np.clip(a, 0.0, VIEW_ROWS - 1.0)
    b = np.clip(b, 0.0, VIEW_COLS - 1.0)
    s = np.clip(np.asarray(phi, dtype=np.float64) / MAX_HEADING, -1.0, 1.0) * (N_HEADING // 2)
    bands = np.arange(N_HEADING) - N_HEADING // 2
    h = np.exp(-0.5 * ((s[:, None] - bands) / cfg.heading_sigma) ** 2)
    h /= h.sum(axis=1, keepdims=True)
    ga = np.exp(-0.5 * ((np.arange(VIEW_ROWS) - a[:, None]) / cfg.view_sigma) ** 2)
    gb = np.exp(-0.5 * ((np.arange(VIEW_COLS) - b[:, None]) / cfg.view_sigma) ** 2)
    return h, ga, gb


def state_code(x: np.ndarray, y: np.ndarray, phi: np.ndarray, cfg: DockingConfig) -> np.ndarray:
    """The state code ``(n, 2688)`` in float32, units ordered (band, row, column)."""
    h, ga, gb = code_factors(np.atleast_1d(x), np.atleast_1d(y), np.atleast_1d(phi), cfg)
    code = h[:, :, None, None] * ga[:, None, :, None] * gb[:, None, None, :]
    return code.reshape(len(h), -1).astype(np.float32)


def code_winner(
    x: np.ndarray, y: np.ndarray, phi: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The strongest unit of the state code: ``(band, row, column)`` integer arrays.

    The code is a product of one Gaussian per factor, so its strongest unit is the nearest
    band to ``s`` and the nearest cell to the clipped ``(a, b)``; at an exact tie the lower
    index (the first found in the authors' scan, which keeps a maximum only when it is
    strictly larger).
    """
    a, b = learner_view_position(x, y, phi)
    a = np.clip(a, 0.0, VIEW_ROWS - 1.0)
    b = np.clip(b, 0.0, VIEW_COLS - 1.0)
    s = np.clip(np.asarray(phi, dtype=np.float64) / MAX_HEADING, -1.0, 1.0) * (N_HEADING // 2)
    nearest = lambda v: np.ceil(v - 0.5).astype(np.int64)  # noqa: E731 - halves go down
    return nearest(s) + N_HEADING // 2, nearest(a), nearest(b)


def docking_reward(
    x: np.ndarray, y: np.ndarray, phi: np.ndarray, cfg: DockingConfig | None = None
) -> np.ndarray:
    """The learner's reward in the states ``(x, y, phi)`` (the learner's frame).

    +1 where the code's strongest unit (:func:`code_winner`) is within ``reward_radius`` of
    (``reward_row``, ``reward_col``) and within ``reward_heading_radius`` of the centre band;
    else -0.3 where that unit is in an edge row or column, or ``x < side_length |sin phi|``;
    else 0.
    """
    cfg = cfg if cfg is not None else DockingConfig()
    band, row, col = code_winner(x, y, phi)
    rad = cfg.reward_radius
    rewarded = (
        (np.abs(row - cfg.reward_row) <= rad)
        & (np.abs(col - cfg.reward_col) <= rad)
        & (np.abs(band - N_HEADING // 2) <= cfg.reward_heading_radius)
    )
    edge = (row == 0) | (row == VIEW_ROWS - 1) | (col == 0) | (col == VIEW_COLS - 1)
    side = np.asarray(x, dtype=np.float64) < cfg.side_length * np.abs(np.sin(phi))
    return np.where(rewarded, cfg.reward_dock, np.where(edge | side, cfg.reward_fail, 0.0))


# ---------------------------------------------------------------------------- the worlds
def _wrap(a: np.ndarray) -> np.ndarray:
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


def learner_step(
    x: np.ndarray, y: np.ndarray, phi: np.ndarray, a: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The learner's world: a point robot without collisions. ``a`` holds action indices
    into ``ACTIONS`` (forward, backward, right, left)."""
    d = np.where(a == 0, NOMINAL_STEP, np.where(a == 1, -NOMINAL_STEP, 0.0))
    turn = np.where(a == 2, NOMINAL_TURN, np.where(a == 3, -NOMINAL_TURN, 0.0))
    return x - np.cos(phi) * d, y - np.sin(phi) * d, _wrap(phi + turn)


def learner_starts(
    n: int, rng: np.random.Generator, heading: str = "zero"
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``n`` starts of the authors' placement routine, none rejected: x ~ U[0, 16),
    y ~ U[-12, 12), phi = 0 (``heading='uniform'``: phi ~ U(-pi, pi])."""
    _check_starts(n, rng, heading)
    x = rng.uniform(*DOCKING_START_BOX["x"], n)
    y = rng.uniform(*DOCKING_START_BOX["y"], n)
    phi = np.zeros(n) if heading == "zero" else _wrap(rng.uniform(-np.pi, np.pi, n))
    return x, y, phi


def _check_starts(n: object, rng: object, heading: str) -> None:
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise ValueError(f"n={n!r}; expected an integer >= 1")
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng={rng!r}; expected a numpy.random.Generator")
    if heading not in START_HEADINGS:
        raise ValueError(f"heading={heading!r}; expected one of {START_HEADINGS}")


def view_position_batch(
    x: np.ndarray, y: np.ndarray, phi: np.ndarray, geometry: ArenaGeometry = DEFAULT_GEOMETRY
) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised :func:`~sim_bullet.geometry.view_position` (the arena's frame)."""
    g = geometry
    rx = np.asarray(x, dtype=float) - g.target_x
    ry = np.asarray(y, dtype=float)
    d = np.hypot(rx, ry)
    th = np.arctan2(ry, rx) - phi  # atan(y / x), defined at x = 0 too
    return g.view_depth - d * np.cos(th), g.view_width / 2.0 + d * np.sin(th)


def in_view_batch(
    a: np.ndarray, b: np.ndarray, geometry: ArenaGeometry = DEFAULT_GEOMETRY
) -> np.ndarray:
    """Vectorised :func:`~sim_bullet.geometry.in_view`: ``0 <= a < 16`` and ``0 <= b < 24``."""
    return (a >= 0.0) & (a < geometry.view_depth) & (b >= 0.0) & (b < geometry.view_width)


def _free(x: np.ndarray, y: np.ndarray, g: ArenaGeometry) -> np.ndarray:
    r = g.robot_radius
    eps = 1e-9
    ok = (x >= r - eps) & (x <= g.depth - r + eps) & (np.abs(y) <= g.half_width - r + eps)
    dx = np.maximum(x - g.table_depth, 0.0)
    dy = np.maximum(np.abs(y) - g.table_half_width, 0.0)
    return ok & (np.hypot(dx, dy) >= r - eps)


def batch_step(
    x: np.ndarray, y: np.ndarray, phi: np.ndarray, a: np.ndarray, g: ArenaGeometry
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Vectorised twin kinematics (same rules as :func:`sim_bullet.kinematics.kinematic_step`):
    the robot's footprint stops at contact with a wall or the table.

    ``a`` holds action indices into ``ACTIONS``. Returns the new ``(x, y, phi)`` and whether
    the move was cut short at contact.
    """
    nx, ny, nphi = learner_step(x, y, phi, a)
    hit = ~_free(nx, ny, g)
    if hit.any():
        lo = np.zeros(hit.sum())
        hi = np.ones_like(lo)
        xs, ys, ddx, ddy = x[hit], y[hit], (nx - x)[hit], (ny - y)[hit]
        for _ in range(30):
            mid = 0.5 * (lo + hi)
            ok = _free(xs + mid * ddx, ys + mid * ddy, g)
            lo = np.where(ok, mid, lo)
            hi = np.where(ok, hi, mid)
        nx = nx.copy()
        ny = ny.copy()
        nx[hit] = xs + lo * ddx
        ny[hit] = ys + lo * ddy
    return nx, ny, nphi, hit


def docked_batch(x: np.ndarray, y: np.ndarray, cfg: DockingConfig) -> np.ndarray:
    """'pick' success: x < 3 and |y| < 4, or x < 1 (x from the target)."""
    return ((x < cfg.success_x) & (np.abs(y) < cfg.success_y)) | (x < cfg.success_x_any)


def sample_docking_starts(
    n: int,
    rng: np.random.Generator,
    geometry: ArenaGeometry = DEFAULT_GEOMETRY,
    heading: str = "zero",
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``n`` starts of the authors' box where a robot with a footprint can stand.

    The authors' placement (:func:`learner_starts`), redrawn (in batches) where the robot is
    not free (:func:`~sim_bullet.geometry.is_free`: never against the front wall, x >= 1.5,
    nor within 1.5 units of the table, x >= 2.5 in front of it), where the target is not in
    view or where the robot is docked already (x < 3 and |y| < 4, or x < 1): the starts of a
    physical 'pick' (the PyBullet arena, the twin's footprint, the teacher in jump mode).
    """
    _check_starts(n, rng, heading)
    g = geometry
    dc = DockingConfig()
    xs: list[np.ndarray] = []
    ys: list[np.ndarray] = []
    ps: list[np.ndarray] = []
    need = int(n)
    while need > 0:
        m = 2 * need + 16
        x, y, phi = learner_starts(m, rng, heading)
        x = g.target_x + x
        a, b = view_position_batch(x, y, phi, g)
        ok = _free(x, y, g) & in_view_batch(a, b, g) & ~docked_batch(x - g.target_x, y, dc)
        xs.append(x[ok])
        ys.append(y[ok])
        ps.append(phi[ok])
        need -= int(ok.sum())
    return tuple(np.concatenate(v)[:n] for v in (xs, ys, ps))  # type: ignore[return-value]
