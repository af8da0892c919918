"""The docking task, vectorised: configuration, view, twin step, reward, starts, state code.

What the actor-critic docking learner of :mod:`sim_bullet.docking` sees and meets, for a
batch of robots at once (the authors' task: docs/authors_simulator.md, 'Docking'):

* **Visual field**: the target's position in the robot's 16 x 24 view rectangle,
  ``(a, b) =`` :func:`~sim_bullet.geometry.view_position` (``a = 16 - d cos th`` from the far
  edge, ``b = 12 + d sin th`` growing to the robot's right; visible iff ``0 <= a < 16`` and
  ``0 <= b < 24``). :func:`view_position_batch` is its vectorised twin.
* **State code**: a place-cell code of 7 heading slices x the 16 x 24 view grid (2,688 units).
  The heading code has one slice active: slice ``k = clip(floor(phi / 15 deg + 3.5), 0, 6)``,
  so the centre slice 3 holds ``-7.5 <= phi < 7.5`` deg, the slices are 15 deg wide, and
  headings beyond +-52.5 deg fall in the end slices 0 and 6. **The view code is a Gaussian
  blob** (``view_code='blob'``, the default): the cells around the target's position ``(a, b)``
  are active with weights ``exp(-((a - a_i)^2 + (b - b_j)^2) / (2 sigma^2))`` over the cell
  centres ``(a_i, b_j) = (i + 0.5, j + 0.5)``, ``sigma = 0.7`` cells, truncated to the 3 x 3
  cells nearest to ``(a, b)`` (a cell further out would weigh at most 10 % of the peak) and
  normalised to sum 1.
  *Why a blob*: the authors' visual input was a localised activity blob in the 16 x 24
  "where" map, and the blob keeps what a one-hot cell code (``view_code='onehot'``, the
  tabular reading, also offered) throws away, the target's position within a cell. With the
  one-hot code a deterministic greedy policy cannot tell apart states of the same cell and
  heading slice, whose best actions differ; it then locks into right-left or forward-backward
  cycles, and the learner docked from fewer starts (measured in docs/arena.md section 7).
* **Reward** (:func:`docking_reward`, on the state reached by a step): +1 when the target sits
  at view cell (15, 11) +- 2, i.e. row ``floor(a)`` in 13..15 (13..17 clipped to the grid)
  and column ``floor(b)`` in 9..13, **and** the heading is aligned (``|phi| < 7.5 deg``, the
  centre slice); otherwise -0.3 when the target is at the edge of the view (row 0 or 15,
  column 0 or 23) or out of view, or when the turned robot's side intrudes on the table
  (``x < 8 |sin phi|``); otherwise 0. The reward takes precedence over the penalties.
* **Step and starts**: :func:`batch_step` is the kinematic twin's step (the rules of
  :func:`~sim_bullet.kinematics.kinematic_step`) for a batch of robots;
  :func:`sample_docking_starts` draws the authors' placement of docking starts.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np

from .geometry import DEFAULT_GEOMETRY, ArenaGeometry
from .kinematics import NOMINAL_STEP, NOMINAL_TURN

#: Heading slices of the state code and their width (the centre slice is |phi| < 7.5 deg).
N_HEADING = 7
SLICE_WIDTH = math.radians(15.0)
VIEW_CODES: tuple[str, ...] = ("blob", "onehot")
START_HEADINGS: tuple[str, ...] = ("zero", "uniform")
#: The authors' placement box of their docking experiment, from the target: x in [0, 16),
#: y in [-12, 12) (the starts of :func:`sample_docking_starts`).
DOCKING_START_BOX: dict[str, tuple[float, float]] = {"x": (0.0, 16.0), "y": (-12.0, 12.0)}


def _check_positive(cls: str, name: str, v: object) -> None:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v <= 0:
        raise ValueError(f"{cls}.{name}={v!r}; expected a positive number")


@dataclass(frozen=True)
class DockingConfig:
    """Configuration of the actor-critic docking learner (all of it enters the cache key).

    Parameters
    ----------
    seed : int
        Seed of the training stream (start states and tie-breaking).
    view_code : {'blob', 'onehot'}
        The view part of the state code: a Gaussian blob (default) or one cell active.
    blob_sigma : float
        Width of the blob, in view cells.
    gamma : float
        Discount factor (the authors: 0.9).
    lr_critic, lr_actor : float
        Learning rates per sample (the authors: 0.1 and 0.1).
    trace_decay : float
        Eligibility-trace decay lambda in [0, 1) (0: TD(0), the authors).
    critic_init : float
        Initial value of every state (0: the authors' zero weights; > 0: optimistic).
    batch : int
        Robots trained in parallel.
    n_updates : int
        Training iterations; each advances every robot by one step (``batch * n_updates``
        steps in all).
    episode_steps : int
        A robot is re-placed after this many steps without reward (the authors: 50).
    reward_dock, reward_fail : float
        Reward at the docking position (+1) and the penalty (-0.3).
    reward_row, reward_col, reward_radius : int
        The rewarded view cells: rows ``reward_row +- reward_radius`` (clipped to the grid),
        columns ``reward_col +- reward_radius``.
    align_half_angle : float
        The reward needs ``|phi| <`` this (rad; 7.5 deg, the centre heading slice).
    side_length : float
        Penalty when ``x < side_length |sin phi|`` (the turned robot's side on the table).
    start_heading : {'zero', 'uniform'}
        Heading of the training starts: 0 (the authors) or uniform on (-pi, pi] (for a
        'pick' that starts wherever 'go' enters the pick zone, as in continue mode).
    timeout : int
        Step limit of the teacher's and the evaluations' 'pick' episodes (docs/arena.md section 6).
    success_x, success_y, success_x_any : float
        'pick' succeeds (docked) when x < success_x and |y| < success_y, or x < success_x_any.
    """

    seed: int = 2004
    view_code: str = "blob"
    blob_sigma: float = 0.7
    gamma: float = 0.97
    lr_critic: float = 0.1
    lr_actor: float = 0.1
    trace_decay: float = 0.7
    critic_init: float = 0.5
    batch: int = 256
    n_updates: int = 4000
    episode_steps: int = 50
    reward_dock: float = 1.0
    reward_fail: float = -0.3
    reward_row: int = 15
    reward_col: int = 11
    reward_radius: int = 2
    align_half_angle: float = math.radians(7.5)
    side_length: float = 8.0
    start_heading: str = "zero"
    timeout: int = 200
    success_x: float = 3.0
    success_y: float = 4.0
    success_x_any: float = 1.0

    def __post_init__(self) -> None:
        c = "DockingConfig"
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise ValueError(f"{c}.seed={self.seed!r}; expected an int")
        if self.view_code not in VIEW_CODES:
            raise ValueError(f"{c}.view_code={self.view_code!r}; expected one of {VIEW_CODES}")
        if self.start_heading not in START_HEADINGS:
            raise ValueError(
                f"{c}.start_heading={self.start_heading!r}; expected one of {START_HEADINGS}"
            )
        for name in ("batch", "n_updates", "episode_steps", "timeout"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"{c}.{name}={v!r}; expected an integer >= 1")
        for name in ("reward_row", "reward_col", "reward_radius"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ValueError(f"{c}.{name}={v!r}; expected an integer >= 0")
        for name in (
            "blob_sigma",
            "lr_critic",
            "lr_actor",
            "align_half_angle",
            "side_length",
            "success_x",
            "success_y",
        ):
            _check_positive(c, name, getattr(self, name))
        for name in ("reward_dock", "reward_fail", "critic_init", "success_x_any"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise ValueError(f"{c}.{name}={v!r}; expected a finite number")
        if not (0 < self.gamma < 1):
            raise ValueError(f"{c}.gamma={self.gamma!r}; expected in (0, 1)")
        if not (0 <= self.trace_decay < 1):
            raise ValueError(f"{c}.trace_decay={self.trace_decay!r}; expected in [0, 1)")

    @classmethod
    def authors(cls, **changes: Any) -> DockingConfig:
        """The authors' numbers: one-hot view code, gamma 0.9, TD(0), zero initial weights.

        Pure greedy selection from zero weights; ties are still broken at random, without
        which a greedy learner from zero weights only ever tries the first action.
        """
        base = cls(view_code="onehot", gamma=0.9, trace_decay=0.0, critic_init=0.0)
        return replace(base, **changes)

    @property
    def n_steps(self) -> int:
        """Training steps in all (``batch * n_updates``)."""
        return self.batch * self.n_updates

    def as_dict(self) -> dict[str, Any]:
        """JSON-serialisable description."""
        return asdict(self)


# ---------------------------------------------------------------------------- vector geometry
def _wrap(a: np.ndarray) -> np.ndarray:
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


def view_position_batch(
    x: np.ndarray, y: np.ndarray, phi: np.ndarray, geometry: ArenaGeometry = DEFAULT_GEOMETRY
) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised :func:`~sim_bullet.geometry.view_position`: the view position ``(a, b)``."""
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


def heading_slice(phi: np.ndarray) -> np.ndarray:
    """Heading slice 0..6 of the state code: ``clip(floor(phi / 15 deg + 3.5), 0, 6)``."""
    k = np.floor(np.asarray(phi, dtype=float) / SLICE_WIDTH + N_HEADING / 2.0)
    return np.clip(k, 0, N_HEADING - 1).astype(np.int64)


def _grid(g: ArenaGeometry) -> tuple[int, int]:
    return round(g.view_depth), round(g.view_width)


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
    """Vectorised twin kinematics (same rules as :func:`sim_bullet.kinematics.kinematic_step`).

    ``a`` holds action indices into ``ACTIONS``. Returns the new ``(x, y, phi)`` and whether
    the move was cut short at contact.
    """
    d = np.where(a == 0, NOMINAL_STEP, np.where(a == 1, -NOMINAL_STEP, 0.0))
    nx = x - np.cos(phi) * d
    ny = y - np.sin(phi) * d
    nphi = _wrap(phi + np.where(a == 2, NOMINAL_TURN, np.where(a == 3, -NOMINAL_TURN, 0.0)))
    free = _free(nx, ny, g)
    hit = ~free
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
    """'pick' success: x < 3 and |y| < 4, or x < 1."""
    return ((x < cfg.success_x) & (np.abs(y) < cfg.success_y)) | (x < cfg.success_x_any)


def docking_reward(
    x: np.ndarray,
    y: np.ndarray,
    phi: np.ndarray,
    cfg: DockingConfig | None = None,
    geometry: ArenaGeometry = DEFAULT_GEOMETRY,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The learner's reward in the states ``(x, y, phi)``: ``(r, rewarded, visible)``.

    ``r`` is ``reward_dock`` (+1) where the target's view cell ``(floor(a), floor(b))`` is in
    rows 13..15 and columns 9..13 (cell (15, 11) +- 2, clipped to the grid) and
    ``|phi| < 7.5 deg``; else ``reward_fail`` (-0.3) where the target is out of view, in the
    first or last row or column of the view grid, or where ``x < 8 |sin phi|``; else 0.
    """
    cfg = cfg if cfg is not None else DockingConfig()
    g = geometry
    rows, cols = _grid(g)
    a, b = view_position_batch(x, y, phi, g)
    visible = in_view_batch(a, b, g)
    ia, ib = np.floor(a), np.floor(b)
    rad = cfg.reward_radius
    rewarded = (
        visible
        & (ia >= cfg.reward_row - rad)
        & (ia <= cfg.reward_row + rad)
        & (ib >= cfg.reward_col - rad)
        & (ib <= cfg.reward_col + rad)
        & (np.abs(_wrap(np.asarray(phi, dtype=float))) < cfg.align_half_angle)
    )
    edge = ~visible | (ia == 0) | (ia == rows - 1) | (ib == 0) | (ib == cols - 1)
    side = (np.asarray(x, dtype=float) - g.target_x) < cfg.side_length * np.abs(np.sin(phi))
    r = np.where(rewarded, cfg.reward_dock, np.where(edge | side, cfg.reward_fail, 0.0))
    return r, rewarded, visible


def sample_docking_starts(
    n: int,
    rng: np.random.Generator,
    geometry: ArenaGeometry = DEFAULT_GEOMETRY,
    heading: str = "zero",
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``n`` starts of 'pick' by the authors' placement: ``(x, y, phi)`` arrays.

    x ~ U[0, 16), y ~ U[-12, 12), phi = 0 (``heading='zero'``, the authors) or phi ~ U(-pi,
    pi] (``'uniform'``), redrawn (rejection sampling, in batches) where the robot is not free
    (:func:`~sim_bullet.geometry.is_free`, no tolerance: never against the front wall,
    x >= 1.5, nor within 1.5 units of the table, x >= 2.5 in front of it), where the target is
    not in view or where the robot is docked already (x < 3 and |y| < 4, or x < 1).
    """
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise ValueError(f"n={n!r}; expected an integer >= 1")
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng={rng!r}; expected a numpy.random.Generator")
    if heading not in START_HEADINGS:
        raise ValueError(f"heading={heading!r}; expected one of {START_HEADINGS}")
    g = geometry
    dc = DockingConfig()
    xs: list[np.ndarray] = []
    ys: list[np.ndarray] = []
    ps: list[np.ndarray] = []
    need = int(n)
    while need > 0:
        m = 2 * need + 16
        x = g.target_x + rng.uniform(*DOCKING_START_BOX["x"], m)
        y = rng.uniform(*DOCKING_START_BOX["y"], m)
        phi = np.zeros(m) if heading == "zero" else _wrap(rng.uniform(-np.pi, np.pi, m))
        a, b = view_position_batch(x, y, phi, g)
        ok = _free(x, y, g) & in_view_batch(a, b, g) & ~docked_batch(x - g.target_x, y, dc)
        xs.append(x[ok])
        ys.append(y[ok])
        ps.append(phi[ok])
        need -= int(ok.sum())
    return tuple(np.concatenate(v)[:n] for v in (xs, ys, ps))  # type: ignore[return-value]


# ---------------------------------------------------------------------------- the state code
class PlaceCode:
    """The state code: heading slice (one of 7 active) x view grid (a blob or one cell).

    Sparse: :meth:`__call__` gives, per state, the indices of its active units and their
    weights (summing to 1; all zero when the target is out of view).
    """

    def __init__(self, cfg: DockingConfig, geometry: ArenaGeometry = DEFAULT_GEOMETRY) -> None:
        self.g = geometry
        self.rows, self.cols = _grid(geometry)
        self.size = N_HEADING * self.rows * self.cols
        self.blob = cfg.view_code == "blob"
        self.sigma = float(cfg.blob_sigma)
        self._off = np.arange(-1, 2) if self.blob else np.zeros(1, dtype=np.int64)

    def _axis(self, v: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
        c = np.floor(v).astype(np.int64)[:, None] + self._off
        if self.blob:
            w = np.exp(-0.5 * ((v[:, None] - (c + 0.5)) / self.sigma) ** 2)
        else:
            w = np.ones(c.shape)
        w = w * ((c >= 0) & (c < n))
        s = w.sum(axis=1, keepdims=True)
        return np.clip(c, 0, n - 1), np.divide(w, s, out=np.zeros_like(w), where=s > 0)

    def axis1(self, v: float, n: int) -> tuple[list[int], list[float]]:
        """One state's active cells along one axis of the grid and their weights (sum 1)."""
        i0 = math.floor(v)
        if not self.blob:
            return [min(max(i0, 0), n - 1)], [1.0]
        cells = [i for i in (i0 - 1, i0, i0 + 1) if 0 <= i < n]
        w = [math.exp(-0.5 * ((v - (i + 0.5)) / self.sigma) ** 2) for i in cells]
        s = sum(w)
        return cells, [u / s for u in w]

    def __call__(
        self, x: np.ndarray, y: np.ndarray, phi: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(indices, weights), both of shape (n, k): k = 9 for the blob, 1 for one-hot."""
        a, b = view_position_batch(x, y, phi, self.g)
        vis = in_view_batch(a, b, self.g)
        ca, wa = self._axis(a, self.rows)
        cb, wb = self._axis(b, self.cols)
        n = len(a)
        cell = (ca[:, :, None] * self.cols + cb[:, None, :]).reshape(n, -1)
        w = (wa[:, :, None] * wb[:, None, :]).reshape(n, -1) * vis[:, None]
        h = heading_slice(phi)
        return h[:, None] * (self.rows * self.cols) + cell, w
