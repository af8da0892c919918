"""'pick' by reinforcement: the authors' actor-critic docking learner, and a scripted alternative.

The learner of Weber, Wermter & Zochios (2004, "Robot docking with neural vision and
reinforcement"), after the authors' simulator (docs/authors_simulator.md, 'Docking'). What it sees
and meets (visual field, state code, reward, kinematics, starts) is
:mod:`sim_bullet.docking_task`; its evaluation is :mod:`sim_bullet.docking_evaluation`.

* **Learning**: critic ``v(s) = w . f(s)``, actor preferences ``q_k(s) = A_k . f(s)``;
  TD error ``delta = r + gamma v(s') - v(s)``; critic ``w += lr_critic delta e``, actor
  ``A_k += lr_actor delta e_k`` for the chosen action ``k`` only (the authors' actor-critic
  rule), rates 0.1 per sample. Action selection is **greedy** (as the authors), ties broken at
  random during training (the trained teacher breaks them toward the first action).
  At a reward and when the target leaves the view the step is terminal (``v(s') = 0``) and the
  robot is re-placed; every ``episode_steps`` = 50 steps it is re-placed too, but that cut is a
  time limit, not an end of the task, so ``v(s')`` of the state reached is used.
* **Training**: on the kinematic twin's kinematics
  (:func:`~sim_bullet.docking_task.batch_step`), ``batch`` robots in parallel, from the
  authors' placement (:func:`~sim_bullet.docking_task.sample_docking_starts`: x ~ U[0, 16),
  y ~ U[-12, 12), phi = 0, redrawn where the robot is not free, the target is not visible or
  the robot is docked already), seeded by a ``numpy.random.Generator`` from
  ``DockingConfig.seed`` and deterministic.

Three documented departures from the authors' numbers make the greedy teacher dock from
>= 90 % of the authors' starts in this arena (measured, docs/arena.md section 7; the authors'
values are one ``DockingConfig`` away, :meth:`~sim_bullet.docking_task.DockingConfig.authors`):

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
from dataclasses import dataclass, field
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
from .docking_task import (
    N_HEADING,
    SLICE_WIDTH,
    DockingConfig,
    PlaceCode,
    batch_step,
    docking_reward,
    sample_docking_starts,
)
from .geometry import DEFAULT_GEOMETRY, ArenaGeometry, target_polar, view_position
from .vocabulary import ACTIONS, State

logger = logging.getLogger(__name__)

#: Bumped whenever the docking learner's training or state code changes meaning.
DOCKING_SCHEMA = 2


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
        from tqdm import tqdm

        it = tqdm(it, desc="teacher: docking learner ('pick')", unit="update")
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
