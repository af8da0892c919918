"""'pick' by reinforcement: the authors' actor-critic docking learner, and a scripted alternative.

The learner of Weber, Wermter & Zochios (2004, "Robot docking with neural vision and
reinforcement"), as the authors' simulator has it (DESIGN.md section 3, 'pick'):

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
* **Learning**: critic ``v(s) = w . f(s)``, actor preferences ``q_k(s) = A_k . f(s)``;
  TD error ``delta = r + gamma v(s') - v(s)``; critic ``w += lr_critic delta e``, actor
  ``A_k += lr_actor delta e_k`` for the chosen action ``k`` only (the authors' actor-critic
  rule), rates 0.1 per sample. Action selection is **greedy** (as the authors), ties broken at
  random during training (the trained teacher breaks them toward the first action).
  At a reward and when the target leaves the view the step is terminal (``v(s') = 0``) and the
  robot is re-placed; every ``episode_steps`` = 50 steps it is re-placed too, but that cut is a
  time limit, not an end of the task, so ``v(s')`` of the state reached is used.
* **Training**: on the kinematic twin's kinematics (:func:`batch_step`), ``batch`` robots in
  parallel, from the authors' placement (:func:`sample_docking_starts`: x ~ U[0, 16),
  y ~ U[-12, 12), phi = 0, redrawn where the robot is not free, the target is not visible or
  the robot is docked already), seeded by a ``numpy.random.Generator`` from
  ``DockingConfig.seed`` and deterministic.

Three documented departures from the authors' numbers make the greedy teacher dock from
>= 90 % of the authors' starts in this arena (measured, docs/arena.md section 7; the authors'
values are one ``DockingConfig`` away, :meth:`DockingConfig.authors`):

1. **Exploration**: pure greedy selection from zero weights never explores once a preference
   is nonzero (a state whose chosen action keeps ``delta = 0`` keeps it forever). The fix is
   an optimistic critic (``critic_init = 0.5``: every state starts with value 0.5, so an
   untried action looks worse after it has been tried, ``delta = gamma 0.5 - 0.5 < 0``, and
   the greedy choice moves on to the next one): systematic exploration by a greedy learner.
2. **Eligibility traces** (``trace_decay = lambda = 0.7``, truncated when ``(gamma lambda)^k``
   falls below 1 %): with an aliased code TD(0) bootstraps from states that lump situations
   with different futures; traces weigh the actual returns in (Singh, Jaakkola & Jordan 1994).
3. **Discount** ``gamma = 0.97`` instead of 0.9: from the far corners of the start box the
   shortest penalty-free docking path is 30 to 40 steps, worth ``0.9^35 = 0.025``, below what
   the critic resolves against the -0.3 penalties met while exploring.

The trained weights are cached as ``.npz`` (arrays only, loaded with ``allow_pickle=False``)
plus a JSON sidecar, keyed by a hash of the configuration; never pickled.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import time
import zipfile
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ._cache import (
    SCHEMA_VERSION,
    config_hash,
    package_version,
    read_entry,
    resolve_cache_dir,
    sidecar_path,
    write_entry,
)
from .geometry import DEFAULT_GEOMETRY, ArenaGeometry, target_polar, view_position
from .kinematics import NOMINAL_STEP, NOMINAL_TURN
from .vocabulary import ACTIONS, State

logger = logging.getLogger(__name__)

#: Bumped whenever the docking learner's training or state code changes meaning.
DOCKING_SCHEMA = 2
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
        Step limit of a 'pick' episode (DESIGN: 200): the teacher's and the evaluations'.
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


@dataclass
class DockingPolicy:
    """A trained actor-critic: greedy action = argmax of the actor's preferences.

    Ties (e.g. a state never visited in training, all preferences 0) go to the first action
    in ``ACTIONS`` ('forward').
    """

    config: DockingConfig
    actor: np.ndarray  # (4, n_features)
    critic: np.ndarray  # (n_features,)
    geometry: ArenaGeometry = DEFAULT_GEOMETRY
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.code = PlaceCode(self.config, self.geometry)
        if self.actor.shape != (len(ACTIONS), self.code.size):
            raise ValueError(f"actor shape {self.actor.shape}; expected (4, {self.code.size})")
        if self.critic.shape != (self.code.size,):
            raise ValueError(f"critic shape {self.critic.shape}; expected ({self.code.size},)")
        self._actor_t = np.ascontiguousarray(self.actor.T)  # (n_features, 4)
        # The same rows by (heading slice, view row, view column): a view, for __call__.
        self._actor_grid = self._actor_t.reshape(N_HEADING, self.code.rows, self.code.cols, -1)

    def content_key(self) -> str:
        """SHA-256 of what the policy computes from: configuration, geometry and weights.

        Everything recorded with this policy (the demonstrations) is keyed by it, so a
        retrained or replaced learner recomputes them.
        """
        h = hashlib.sha256()
        h.update(json.dumps(_cache_key(self.config, self.geometry), sort_keys=True).encode())
        for arr in (self.actor, self.critic):
            a = np.ascontiguousarray(arr)
            h.update(f"{a.dtype.str}{a.shape}".encode())
            h.update(a.tobytes())
        return h.hexdigest()

    def preferences(self, x: np.ndarray, y: np.ndarray, phi: np.ndarray) -> np.ndarray:
        """Actor preferences (n, 4) for a batch of states."""
        idx, w = self.code(np.atleast_1d(x), np.atleast_1d(y), np.atleast_1d(phi))
        return np.einsum("nkj,nk->nj", self._actor_t[idx], w)

    def action_index(self, x: np.ndarray, y: np.ndarray, phi: np.ndarray) -> np.ndarray:
        """Greedy action indices for a batch of states."""
        return np.argmax(self.preferences(x, y, phi), axis=1)

    def __call__(self, state: State) -> str:
        """Greedy action for one state (as :meth:`action_index`, without array overhead)."""
        c = self.code
        a, b = view_position(state, self.geometry)
        if not (0.0 <= a < c.rows and 0.0 <= b < c.cols):
            return ACTIONS[0]  # out of view: no unit active, all preferences 0
        k = min(max(math.floor(state.phi / SLICE_WIDTH + N_HEADING / 2.0), 0), N_HEADING - 1)
        ia, wa = c.axis1(a, c.rows)
        ib, wb = c.axis1(b, c.cols)
        # The active cells are consecutive along each axis, so their rows, in (row, column)
        # order, are one slice of the grid: the same matrix as indexing with their list.
        rows = self._actor_grid[k, ia[0] : ia[-1] + 1, ib[0] : ib[-1] + 1].reshape(-1, len(ACTIONS))
        w = np.array([u * v for u in wa for v in wb])
        return ACTIONS[(w @ rows).argmax()]

    def value(self, state: State) -> float:
        """Critic's value of one state."""
        idx, w = self.code(np.array([state.x]), np.array([state.y]), np.array([state.phi]))
        return float(self.critic[idx[0]] @ w[0])


def _trace_length(cfg: DockingConfig) -> int:
    """Steps an eligibility trace is kept: until ``(gamma lambda)^k`` is below 1 %."""
    gl = cfg.gamma * cfg.trace_decay
    if gl <= 0.0:
        return 1
    return 1 + math.ceil(math.log(0.01) / math.log(gl))


def train_docking(
    config: DockingConfig | None = None,
    geometry: ArenaGeometry = DEFAULT_GEOMETRY,
    *,
    progress: bool = False,
) -> DockingPolicy:
    """Train the actor-critic docking learner on the kinematic twin (deterministic per seed)."""
    cfg = config if config is not None else DockingConfig()
    g = geometry
    rng = np.random.default_rng(np.random.SeedSequence(cfg.seed))
    code = PlaceCode(cfg, g)
    nf, na = code.size, len(ACTIONS)
    critic = np.full(nf, float(cfg.critic_init))
    actor = np.zeros(nf * na)  # flat (feature, action)
    B = cfg.batch
    K = _trace_length(cfg)
    decay = cfg.gamma * cfg.trace_decay
    x, y, phi = sample_docking_starts(B, rng, g, cfg.start_heading)
    steps = np.zeros(B, dtype=np.int64)
    hist: list[list[np.ndarray]] = []  # newest first: [indices, weights, action, trace]
    n_episodes = n_rewarded = 0
    t0 = time.perf_counter()
    c0 = time.process_time()
    it = range(cfg.n_updates)
    if progress:
        from tqdm.auto import tqdm

        it = tqdm(it, desc="training docking", unit="it")
    for _ in it:
        idx, w = code(x, y, phi)
        v = np.einsum("nk,nk->n", critic[idx], w)
        q = np.einsum("nkj,nk->nj", actor.reshape(nf, na)[idx], w)
        best = q == q.max(axis=1, keepdims=True)
        a = np.argmax(best * rng.random((B, na)), axis=1)  # greedy, ties at random
        nx, ny, nphi, _ = batch_step(x, y, phi, a, g)
        r, rewarded, visible = docking_reward(nx, ny, nphi, cfg, g)
        terminal = rewarded | ~visible
        nidx, nw = code(nx, ny, nphi)
        v_next = np.where(terminal, 0.0, np.einsum("nk,nk->n", critic[nidx], nw))
        delta = r + cfg.gamma * v_next - v
        hist.insert(0, [idx, w, a, np.ones(B)])
        del hist[K:]
        ii, jj, ww = [], [], []
        for k, (hi, hw, ha, he) in enumerate(hist):
            if k:
                he *= decay
            cw = (delta * he)[:, None] * hw
            ii.append(hi.ravel())
            jj.append((hi * na + ha[:, None]).ravel())
            ww.append(cw.ravel())
        wcat = np.concatenate(ww)
        critic += cfg.lr_critic * np.bincount(np.concatenate(ii), wcat, minlength=nf)
        actor += cfg.lr_actor * np.bincount(np.concatenate(jj), wcat, minlength=nf * na)
        steps += 1
        replace_ = terminal | (steps >= cfg.episode_steps)
        n_rewarded += int(rewarded.sum())
        x, y, phi = nx, ny, nphi
        if replace_.any():
            k = int(replace_.sum())
            n_episodes += k
            for h in hist:
                h[3][replace_] = 0.0  # the trace ends with the episode
            sx, sy, sp = sample_docking_starts(k, rng, g, cfg.start_heading)
            x, y, phi = x.copy(), y.copy(), phi.copy()
            x[replace_], y[replace_], phi[replace_] = sx, sy, sp
            steps[replace_] = 0
    info = {
        "train_seconds": time.perf_counter() - t0,
        "train_cpu_seconds": time.process_time() - c0,
        "train_steps": cfg.n_steps,
        "train_episodes": n_episodes,
        "train_rewards": n_rewarded,
    }
    return DockingPolicy(cfg, actor.reshape(nf, na).T.copy(), critic, g, info)


# ---------------------------------------------------------------------------- evaluation
def _outcomes(x, y, phi, cfg: DockingConfig, g: ArenaGeometry) -> tuple[np.ndarray, np.ndarray]:
    """(docked, lost): 'pick' succeeded, or was abandoned because the target left the view."""
    docked = docked_batch(np.asarray(x, dtype=float) - g.target_x, y, cfg)
    a, b = view_position_batch(x, y, phi, g)
    return docked, ~docked & ~in_view_batch(a, b, g)


def _summary(n: int, steps_ok: list[int], outcomes: dict[str, int], counts) -> dict[str, Any]:
    total = max(int(sum(counts)), 1)
    return {
        "n": n,
        "success_rate": outcomes["docked"] / n,
        "lost_rate": outcomes["lost"] / n,
        "timeout_rate": outcomes["timeout"] / n,
        "mean_steps": float(np.mean(steps_ok)) if steps_ok else float("nan"),
        "std_steps": float(np.std(steps_ok)) if steps_ok else float("nan"),
        "action_mix": {a: int(c) / total for a, c in zip(ACTIONS, counts, strict=True)},
    }


def _batch_policy(policy, x, y, phi) -> np.ndarray:
    if isinstance(policy, DockingPolicy):
        return policy.action_index(x, y, phi)
    return np.array(
        [
            ACTIONS.index(policy(State(float(a), float(b), float(c))))
            for a, b, c in zip(x, y, phi, strict=True)
        ],
        dtype=np.int64,
    )


def evaluate_twin(
    policy,
    n: int = 500,
    seed: int = 0,
    geometry: ArenaGeometry = DEFAULT_GEOMETRY,
    *,
    timeout: int | None = None,
) -> dict[str, Any]:
    """Docking in the kinematic twin from ``n`` docking starts (vectorised, all at once).

    Same rules as :func:`evaluate_docking` (docked: success; target out of view: lost;
    ``timeout`` steps, by default the configuration's 200), same keys in the result.
    """
    g = geometry
    cfg = policy.config if isinstance(policy, DockingPolicy) else DockingConfig()
    timeout = cfg.timeout if timeout is None else timeout
    x, y, phi = sample_docking_starts(n, np.random.default_rng(seed), g, cfg.start_heading)
    active = np.ones(n, dtype=bool)
    docked_at = np.full(n, -1)
    lost = np.zeros(n, dtype=bool)
    counts = np.zeros(len(ACTIONS), dtype=np.int64)
    for t in range(timeout):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        a = _batch_policy(policy, x[idx], y[idx], phi[idx])
        counts += np.bincount(a, minlength=len(ACTIONS))
        nx, ny, nphi, _ = batch_step(x[idx], y[idx], phi[idx], a, g)
        docked, gone = _outcomes(nx, ny, nphi, cfg, g)
        x[idx], y[idx], phi[idx] = nx, ny, nphi
        docked_at[idx[docked]] = t + 1
        lost[idx[gone]] = True
        active[idx[docked | gone]] = False
    ok = docked_at > 0
    outcomes = {"docked": int(ok.sum()), "lost": int(lost.sum())}
    outcomes["timeout"] = n - outcomes["docked"] - outcomes["lost"]
    return _summary(n, docked_at[ok].tolist(), outcomes, counts)


def evaluate_docking(
    controller,
    n: int = 200,
    seed: int = 0,
    *,
    backend: str = "bullet",
    geometry: ArenaGeometry = DEFAULT_GEOMETRY,
    timeout: int | None = None,
) -> dict[str, Any]:
    """Docking from ``n`` docking starts (:func:`sample_docking_starts`), one at a time.

    ``backend='bullet'`` runs every episode in the PyBullet arena (one client, reset between
    starts); ``'twin'`` in the kinematic twin. An episode succeeds when docked (x < 3 and
    |y| < 4, or x < 1) and fails when the target leaves the view or after ``timeout`` steps
    (default: ``DockingConfig.timeout``, 200).
    Returns the success, lost and timeout rates, the mean and standard deviation of the steps
    to dock, and ``action_mix``: the share of each action over all the episodes' steps.
    """
    from .arena import Arena
    from .kinematics import KinematicTwin

    if backend not in ("bullet", "twin"):
        raise ValueError(f"backend={backend!r}; expected 'bullet' or 'twin'")
    cfg = controller.config if isinstance(controller, DockingPolicy) else DockingConfig()
    timeout = cfg.timeout if timeout is None else timeout
    rng = np.random.default_rng(seed)
    xs, ys, ps = sample_docking_starts(n, rng, geometry, cfg.start_heading)
    emb = Arena() if backend == "bullet" else KinematicTwin(geometry=geometry)
    steps_ok: list[int] = []
    outcomes = {"docked": 0, "lost": 0, "timeout": 0}
    counts = np.zeros(len(ACTIONS), dtype=np.int64)
    try:
        for x0, y0, p0 in zip(xs, ys, ps, strict=True):
            s = emb.reset(State(float(x0), float(y0), float(p0)))
            result = "timeout"
            for k in range(1, timeout + 1):
                action = controller(s)
                counts[ACTIONS.index(action)] += 1
                s = emb.apply(action)
                docked, lost = _outcomes(
                    np.array([s.x]), np.array([s.y]), np.array([s.phi]), cfg, geometry
                )
                if docked[0]:
                    result = "docked"
                    steps_ok.append(k)
                    break
                if lost[0]:
                    result = "lost"
                    break
            outcomes[result] += 1
    finally:
        emb.close()
    return _summary(n, steps_ok, outcomes, counts)


class ScriptedDocking:
    """Hand-written docking controller: the documented alternative and a test oracle.

    Beside the table (closer to the front wall than the waypoint below) it backs off first.
    Then it steers toward a waypoint on the table's centre line, ``2.5 + slope * |y|`` units
    from the front wall (so the final approach is nearly straight), then toward the target
    itself once within half a unit of the waypoint's x or within one unit of the centre line.
    It turns when the waypoint's bearing exceeds ``tol``; it always keeps the target at least
    ``margin`` units inside the view's side edges (turning toward it first) and drives forward
    first while the target is within ``margin`` of the far edge (where a turn would lose it).
    """

    def __init__(
        self,
        geometry: ArenaGeometry = DEFAULT_GEOMETRY,
        slope: float = 0.6,
        tol: float = 0.12,
        margin: float = 2.0,
    ) -> None:
        self.g = geometry
        self.slope = slope
        self.tol = tol
        self.margin = margin

    def __call__(self, state: State) -> str:
        """Action for one state."""
        g = self.g
        dist, tb = target_polar(state, g)
        side = dist * math.sin(tb)  # the target's offset to the robot's right
        x = state.x - g.target_x
        wx = g.table_depth + g.robot_radius + self.slope * abs(state.y)
        if abs(state.y) > g.table_half_width - 1.0 and x < wx - 0.5 and abs(state.phi) < 0.5:
            return "backward"
        if dist * math.cos(tb) > g.view_depth - self.margin:
            return "forward"  # a turn would swing the target past the view's far edge
        if x <= wx + 0.5 or abs(state.y) < 1.0:
            wx = 0.0
        wb = math.remainder(math.atan2(-state.y, wx - x) - (state.phi - math.pi), 2.0 * math.pi)
        limit = g.view_width / 2.0 - self.margin
        if side > limit:
            return "right"
        if side < -limit:
            return "left"
        if wb > self.tol:
            return "right"
        if wb < -self.tol:
            return "left"
        return "forward"


# ---------------------------------------------------------------------------- caching
def _cache_key(cfg: DockingConfig, g: ArenaGeometry) -> dict[str, Any]:
    return {
        "kind": "docking-actor-critic",
        "schemas": {"sim_bullet": SCHEMA_VERSION, "docking": DOCKING_SCHEMA},
        "version": package_version(),
        "config": cfg.as_dict(),
        "geometry": g.as_dict(),
    }


def docking_cache_paths(cfg: DockingConfig, g: ArenaGeometry, cache_dir=None) -> tuple[Path, Path]:
    """(npz, json) paths of the cached learner for this configuration."""
    key = config_hash(_cache_key(cfg, g))
    base = resolve_cache_dir(cache_dir) / "docking"
    return base / f"docking-{key}.npz", base / f"docking-{key}.json"


def load_or_train_docking(
    config: DockingConfig | None = None,
    geometry: ArenaGeometry = DEFAULT_GEOMETRY,
    *,
    cache_dir=None,
    cache: bool = True,
    progress: bool = False,
) -> DockingPolicy:
    """The trained docking learner for ``config``: from the cache if valid, else trained.

    A cache entry whose sidecar, key or checksum does not match, or whose arrays cannot be
    read, is logged as a warning and rebuilt (never silently used).
    """
    cfg = config if config is not None else DockingConfig()
    if not cache:
        return train_docking(cfg, geometry, progress=progress)
    npz, _ = docking_cache_paths(cfg, geometry, cache_dir)
    key = config_hash(_cache_key(cfg, geometry))
    if npz.exists() or sidecar_path(npz).exists():
        try:
            expected = json.loads(json.dumps(_cache_key(cfg, geometry)))
            record = read_entry(npz, key, {**expected, "kind": "docking"})
            with np.load(npz, allow_pickle=False) as z:
                return DockingPolicy(cfg, z["actor"], z["critic"], geometry, record.get("info", {}))
        except (OSError, ValueError, KeyError, zipfile.BadZipFile) as exc:
            logger.warning("docking cache %s is invalid (%s); retraining", npz, exc)
    pol = train_docking(cfg, geometry, progress=progress)
    record = {**_cache_key(cfg, geometry), "kind": "docking", "key": key, "info": pol.info}
    write_entry(npz, lambda p: _save_npz(p, pol), record)
    return pol


def _save_npz(path: Path, pol: DockingPolicy) -> None:
    with open(path, "wb") as fh:
        np.savez(fh, actor=pol.actor, critic=pol.critic)
