"""'pick' by reinforcement: the authors' actor-critic docking learner, and a scripted alternative.

The learner of Weber, Wermter & Zochios (2004, "Robot docking with neural vision and
reinforcement") with the authors' numbers, as their simulator has it (docs/authors_simulator.md,
'Docking'; ModelDB 83528, the docking script ``v/CortexDocking``). What it sees and meets
(state code, reward, world, starts) is :mod:`sim_bullet.docking_task`; its evaluation is
:mod:`sim_bullet.docking_evaluation`.

* **Learning**: critic ``v(s) = w . f(s)``, actor preferences ``q_k(s) = A_k . f(s)``, no
  bias; TD error ``delta = r + 0.9 v(s') - v(s)`` with ``v(s')`` always the critic's value of
  the state reached (never set to 0, not at a reward, a penalty or a re-placement); critic
  ``w += 0.1 delta f(s)``, actor ``A_k += 0.1 delta f(s)`` for the chosen action ``k`` only.
  Every weight starts uniform in [-0.01, 0.01]; weights, code and sums are float32.
* **Action**: greedy. The action with the largest preference, counted only if it is above 0;
  the first in ``ACTIONS`` order (forward, backward, right, left) wins a tie; forward when no
  preference is above 0. (The authors' script computes a softmax and overwrites it with this
  winner.)
* **Training**: one robot, 1,000,000 steps in the learner's world (a point robot without
  collisions, :func:`~sim_bullet.docking_task.learner_step`) from the authors' starts
  (:func:`~sim_bullet.docking_task.learner_starts`, none rejected); the robot is re-placed at
  the start of the next step after any non-zero reward (penalties too) or after 50 steps. The
  loop is compiled (numba) and seeded by a ``numpy.random.Generator`` from
  ``DockingConfig.seed``: the initial weights, then the starts in blocks.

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
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numba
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
    MAX_HEADING,
    N_HEADING,
    VIEW_COLS,
    VIEW_ROWS,
    DockingConfig,
    learner_starts,
    state_code,
)
from .geometry import DEFAULT_GEOMETRY, ArenaGeometry, target_polar
from .kinematics import NOMINAL_STEP, NOMINAL_TURN
from .vocabulary import ACTIONS, State

logger = logging.getLogger(__name__)

#: Bumped whenever the docking learner's training or state code changes meaning.
DOCKING_SCHEMA = 3
#: Units of the state code (7 heading bands x 16 x 24 view cells).
N_CODE = N_HEADING * VIEW_ROWS * VIEW_COLS
#: Starts drawn at a time for the training loop (the robot needs one per episode).
START_BLOCK = 65_536


def greedy(preferences: np.ndarray) -> np.ndarray:
    """The authors' action rule for rows of preferences ``(n, 4)``: the index of the largest
    preference if it is above 0 (the first of equal ones), else 0 (forward)."""
    q = np.atleast_2d(preferences)
    best = np.argmax(q, axis=1)
    return np.where(q[np.arange(len(q)), best] > 0.0, best, 0)


@dataclass
class DockingPolicy:
    """A trained actor-critic; its action is :func:`greedy` of the actor's preferences.

    ``actor`` is ``(4, 2688)`` and ``critic`` ``(2688,)``, float32, over the state code of
    :func:`~sim_bullet.docking_task.state_code` (positions from the target,
    ``x - geometry.target_x``).
    """

    config: DockingConfig
    actor: np.ndarray
    critic: np.ndarray
    geometry: ArenaGeometry = DEFAULT_GEOMETRY
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.actor = np.asarray(self.actor, dtype=np.float32)
        self.critic = np.asarray(self.critic, dtype=np.float32)
        if self.actor.shape != (len(ACTIONS), N_CODE):
            raise ValueError(f"actor shape {self.actor.shape}; expected (4, {N_CODE})")
        if self.critic.shape != (N_CODE,):
            raise ValueError(f"critic shape {self.critic.shape}; expected ({N_CODE},)")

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

    def _code(self, x: np.ndarray, y: np.ndarray, phi: np.ndarray) -> np.ndarray:
        x = np.atleast_1d(np.asarray(x, dtype=np.float64)) - self.geometry.target_x
        return state_code(x, np.atleast_1d(y), np.atleast_1d(phi), self.config)

    def preferences(self, x: np.ndarray, y: np.ndarray, phi: np.ndarray) -> np.ndarray:
        """Actor preferences ``(n, 4)`` (float32) for a batch of states."""
        return self._code(x, y, phi) @ self.actor.T

    def action_index(self, x: np.ndarray, y: np.ndarray, phi: np.ndarray) -> np.ndarray:
        """Greedy action indices (:func:`greedy`) for a batch of states."""
        return greedy(self.preferences(x, y, phi))

    def __call__(self, state: State) -> str:
        """Greedy action for one state."""
        return ACTIONS[int(self.action_index(state.x, state.y, state.phi)[0])]

    def value(self, state: State) -> float:
        """Critic's value of one state."""
        return float((self._code(state.x, state.y, state.phi) @ self.critic)[0])


# ---------------------------------------------------------------------------- training
@numba.njit(nogil=True, cache=False)
def _code_into(out, x, y, phi, sigma_view, sigma_heading):  # pragma: no cover - compiled
    """The state code of one state into ``out`` (float32, 2688); returns its strongest unit
    (band, row, column), as :func:`~sim_bullet.docking_task.state_code` and
    :func:`~sim_bullet.docking_task.code_winner`."""
    if x != 0.0:
        base = math.atan(y / x)
    else:
        base = 0.0 if y == 0.0 else math.copysign(0.5 * math.pi, y)
    th = base - phi
    d = math.sqrt(x * x + y * y)
    a = min(max(VIEW_ROWS - d * math.cos(th), 0.0), VIEW_ROWS - 1.0)
    b = min(max(VIEW_COLS / 2.0 + d * math.sin(th), 0.0), VIEW_COLS - 1.0)
    s = min(max(phi / MAX_HEADING, -1.0), 1.0) * (N_HEADING // 2)
    h = np.empty(N_HEADING)
    total = 0.0
    for k in range(N_HEADING):
        u = (s - (k - N_HEADING // 2)) / sigma_heading
        h[k] = math.exp(-0.5 * u * u)
        total += h[k]
    ga = np.empty(VIEW_ROWS)
    for i in range(VIEW_ROWS):
        u = (i - a) / sigma_view
        ga[i] = math.exp(-0.5 * u * u)
    gb = np.empty(VIEW_COLS)
    for j in range(VIEW_COLS):
        u = (j - b) / sigma_view
        gb[j] = math.exp(-0.5 * u * u)
    n = 0
    for k in range(N_HEADING):
        hk = h[k] / total
        for i in range(VIEW_ROWS):
            hi = hk * ga[i]
            for j in range(VIEW_COLS):
                out[n] = np.float32(hi * gb[j])
                n += 1
    half = N_HEADING // 2
    # the nearest band and cell, halves going down (the first maximum of the authors' scan)
    return int(math.ceil(s - 0.5)) + half, int(math.ceil(a - 0.5)), int(math.ceil(b - 0.5))  # noqa: RUF046


@numba.njit(nogil=True, cache=False)
def _dot(w, f):  # pragma: no cover - compiled
    total = np.float32(0.0)
    for i in range(f.size):
        total += w[i] * f[i]
    return total


@numba.njit(nogil=True, cache=False)
def _train_steps(
    critic, actor, state, starts, n_steps, params, counts
):  # pragma: no cover - compiled
    """Up to ``n_steps`` steps of the learner from ``state``; returns the steps done.

    ``state`` = [x, y, phi, steps in the episode, next start, re-place] (float64, updated in
    place); ``starts`` (m, 3) the unused starts; ``params`` = [gamma, lr_critic, lr_actor,
    episode_steps, sigma_view, sigma_heading, reward_dock, reward_fail, reward_row,
    reward_col, reward_radius, reward_heading_radius, side_length]; ``counts`` +=
    [episodes, rewards, penalties]. Stops early when a re-placement finds no start left.
    """
    gamma, lr_c, lr_a = np.float32(params[0]), np.float32(params[1]), np.float32(params[2])
    episode_steps = int(params[3])
    sv, sh = params[4], params[5]
    r_dock, r_fail = np.float32(params[6]), np.float32(params[7])
    row0, col0, rad, hrad = int(params[8]), int(params[9]), int(params[10]), int(params[11])
    side = params[12]
    f = np.empty(N_CODE, dtype=np.float32)
    f2 = np.empty(N_CODE, dtype=np.float32)
    q = np.empty(4, dtype=np.float32)
    x, y, phi = state[0], state[1], state[2]
    steps, k = int(state[3]), int(state[4])
    replace = state[5] != 0.0
    if not replace:
        _code_into(f, x, y, phi, sv, sh)
    done = 0
    for _ in range(n_steps):
        if replace:
            if k >= starts.shape[0]:
                break
            x, y, phi = starts[k, 0], starts[k, 1], starts[k, 2]
            k += 1
            steps = 0
            counts[0] += 1
            _code_into(f, x, y, phi, sv, sh)
        v = _dot(critic, f)
        act = 0
        best = np.float32(0.0)
        for j in range(4):
            q[j] = _dot(actor[j], f)
            if q[j] > best:
                best = q[j]
                act = j
        dist = NOMINAL_STEP if act == 0 else (-NOMINAL_STEP if act == 1 else 0.0)
        x2 = x - math.cos(phi) * dist
        y2 = y - math.sin(phi) * dist
        phi2 = phi + (NOMINAL_TURN if act == 2 else (-NOMINAL_TURN if act == 3 else 0.0))
        if phi2 > math.pi:
            phi2 -= 2.0 * math.pi
        elif phi2 < -math.pi:
            phi2 += 2.0 * math.pi
        band, row, col = _code_into(f2, x2, y2, phi2, sv, sh)
        if abs(row - row0) <= rad and abs(col - col0) <= rad and abs(band - N_HEADING // 2) <= hrad:
            r = r_dock
            counts[1] += 1
        elif (
            row == 0
            or row == VIEW_ROWS - 1
            or col == 0
            or col == VIEW_COLS - 1
            or x2 < side * abs(math.sin(phi2))
        ):
            r = r_fail
            counts[2] += 1
        else:
            r = np.float32(0.0)
        delta = r + gamma * _dot(critic, f2) - v
        dc, da = lr_c * delta, lr_a * delta
        for i in range(N_CODE):
            critic[i] += dc * f[i]
            actor[act, i] += da * f[i]
        steps += 1
        replace = r != 0.0 or steps >= episode_steps
        x, y, phi = x2, y2, phi2
        f, f2 = f2, f
        done += 1
    state[0], state[1], state[2] = x, y, phi
    state[3], state[4], state[5] = steps, k, 1.0 if replace else 0.0
    return done


def _params(cfg: DockingConfig) -> np.ndarray:
    return np.array(
        [
            cfg.gamma,
            cfg.lr_critic,
            cfg.lr_actor,
            cfg.episode_steps,
            cfg.view_sigma,
            cfg.heading_sigma,
            cfg.reward_dock,
            cfg.reward_fail,
            cfg.reward_row,
            cfg.reward_col,
            cfg.reward_radius,
            cfg.reward_heading_radius,
            cfg.side_length,
        ],
        dtype=np.float64,
    )


def training_stages(
    config: DockingConfig | None = None,
    geometry: ArenaGeometry = DEFAULT_GEOMETRY,
    *,
    stops: Sequence[int] = (),
    progress: bool = False,
) -> Iterator[tuple[int, DockingPolicy]]:
    """Train the learner (deterministic per seed), yielding ``(steps, policy)`` at every
    step count of ``stops`` (below ``config.n_steps``) and at the end: a learning curve.

    Each yielded policy holds copies of the weights at that point.
    """
    cfg = config if config is not None else DockingConfig()
    rng = np.random.default_rng(np.random.SeedSequence(cfg.seed))
    r = cfg.init_range
    critic = rng.uniform(-r, r, N_CODE).astype(np.float32)
    actor = rng.uniform(-r, r, (len(ACTIONS), N_CODE)).astype(np.float32)
    state = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 1.0])
    counts = np.zeros(3, dtype=np.int64)
    starts = np.empty((0, 3))
    params = _params(cfg)
    ends = sorted({int(s) for s in stops if 0 < int(s) < cfg.n_steps} | {cfg.n_steps})
    done = 0
    t0, c0 = time.perf_counter(), time.process_time()
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=cfg.n_steps, desc="teacher: docking learner ('pick')", unit="step")
    try:
        for end in ends:
            while done < end:
                if int(state[4]) >= len(starts):  # every start used: draw the next block
                    starts = np.stack(learner_starts(START_BLOCK, rng, cfg.start_heading), 1)
                    state[4] = 0.0
                ran = _train_steps(critic, actor, state, starts, end - done, params, counts)
                done += ran
                if bar is not None:
                    bar.update(ran)
            info = {
                "train_seconds": time.perf_counter() - t0,
                "train_cpu_seconds": time.process_time() - c0,
                "train_steps": done,
                "train_episodes": int(counts[0]),
                "train_rewards": int(counts[1]),
                "train_penalties": int(counts[2]),
            }
            yield done, DockingPolicy(cfg, actor.copy(), critic.copy(), geometry, info)
    finally:
        if bar is not None:
            bar.close()


def train_docking(
    config: DockingConfig | None = None,
    geometry: ArenaGeometry = DEFAULT_GEOMETRY,
    *,
    progress: bool = False,
) -> DockingPolicy:
    """Train the authors' docking learner (deterministic per seed); the trained policy."""
    return list(training_stages(config, geometry, progress=progress))[-1][1]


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
