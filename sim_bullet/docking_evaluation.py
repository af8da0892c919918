"""How well a docking controller docks from the authors' starts: in the twin and in PyBullet.

Every evaluation runs the teacher's 'pick' (docs/authors_simulator.md, 'The pick timeout'):
the controller acts for ``timeout`` steps (50), then the robot turns left until the target
leaves the view, for at most ``turn_steps`` more (5); an episode succeeds when docked (x < 3
and |y| < 4, or x < 1) and fails when the target leaves the view or the turning ends.

:func:`evaluate_twin` runs every start at once in the kinematic world (vectorised): the
authors' point robot without collisions from their starts (none rejected), optionally with the
drift of the authors' teacher's world, or a robot with a footprint that stops at contact, from
the starts where it can stand. :func:`evaluate_docking` runs the starts one at a time in the
PyBullet arena or the :class:`~sim_bullet.embodiment.KinematicTwin`. Both take the trained
learner (:class:`~sim_bullet.docking.DockingPolicy`) or any controller from state to action
(e.g. :class:`~sim_bullet.docking.ScriptedDocking`), and give the same keys in the result.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .arena import Arena
from .docking import DockingPolicy
from .docking_task import (
    DockingConfig,
    batch_step,
    docked_batch,
    in_view_batch,
    learner_starts,
    learner_step,
    learner_view_position,
    sample_docking_starts,
)
from .embodiment import KinematicTwin
from .geometry import DEFAULT_GEOMETRY, ArenaGeometry
from .vocabulary import ACTIONS, State

#: The turn of the 'pick' timeout ('left': phi decreases; the authors' motor unit 3).
TIMEOUT_TURN = ACTIONS.index("left")
#: The drift of the authors' teacher's world: before every move, x and y each decrease by
#: U[0, 0.005) units (docs/authors_simulator.md, 'Docking').
AUTHORS_DRIFT = 0.005


def _config(controller: object) -> DockingConfig:
    return controller.config if isinstance(controller, DockingPolicy) else DockingConfig()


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


def _outcomes(x, y, phi, cfg: DockingConfig, g: ArenaGeometry) -> tuple[np.ndarray, np.ndarray]:
    """(docked, lost): 'pick' succeeded, or ended because the target left the view."""
    rx = np.asarray(x, dtype=float) - g.target_x
    docked = docked_batch(rx, y, cfg)
    a, b = learner_view_position(rx, y, phi)
    return docked, ~docked & ~in_view_batch(a, b, g)


def evaluate_twin(
    policy,
    n: int = 1000,
    seed: int = 0,
    geometry: ArenaGeometry = DEFAULT_GEOMETRY,
    *,
    footprint: bool = False,
    drift: float = 0.0,
) -> dict[str, Any]:
    """Docking in the kinematic world from ``n`` docking starts (vectorised, all at once).

    ``footprint=False`` (default): the authors' point robot without collisions, from their
    starts (:func:`~sim_bullet.docking_task.learner_starts`, none rejected). ``True``: the
    twin's robot, a 1.5-unit circle that stops at contact with a wall or the table, from the
    starts where it can stand (:func:`~sim_bullet.docking_task.sample_docking_starts`).
    ``drift``: before every move x and y each decrease by ``U[0, drift)`` (the authors'
    teacher's world: :data:`AUTHORS_DRIFT`). The starts (and the drift) are drawn from
    ``seed``. Same end rules and result keys as :func:`evaluate_docking`.
    """
    g = geometry
    cfg = _config(policy)
    rng = np.random.default_rng(seed)
    if footprint:
        x, y, phi = sample_docking_starts(n, rng, g, cfg.start_heading)
    else:
        x, y, phi = learner_starts(n, rng, cfg.start_heading)
        x = x + g.target_x
    active = np.ones(n, dtype=bool)
    docked_at = np.full(n, -1)
    lost = np.zeros(n, dtype=bool)
    counts = np.zeros(len(ACTIONS), dtype=np.int64)
    for t in range(cfg.timeout + cfg.turn_steps):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        xs, ys, ps = x[idx], y[idx], phi[idx]
        if t < cfg.timeout:
            a = _batch_policy(policy, xs, ys, ps)
        else:
            a = np.full(idx.size, TIMEOUT_TURN)
        counts += np.bincount(a, minlength=len(ACTIONS))
        if drift:
            xs = xs - drift * rng.random(idx.size)
            ys = ys - drift * rng.random(idx.size)
        if footprint:
            nx, ny, nphi, _ = batch_step(xs, ys, ps, a, g)
        else:
            nx, ny, nphi = learner_step(xs, ys, ps, a)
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
) -> dict[str, Any]:
    """Docking from ``n`` docking starts where the robot can stand, one at a time.

    The starts are :func:`~sim_bullet.docking_task.sample_docking_starts`, drawn from
    ``seed``. ``backend='bullet'`` runs every episode in the PyBullet arena (one client,
    reset between starts); ``'twin'`` in the kinematic twin (a footprint that stops at
    contact). The end rules are the teacher's 'pick' (module docstring).
    Returns the success, lost and timeout rates, the mean and standard deviation of the steps
    to dock, and ``action_mix``: the share of each action over all the episodes' steps.
    """
    if backend not in ("bullet", "twin"):
        raise ValueError(f"backend={backend!r}; expected 'bullet' or 'twin'")
    cfg = _config(controller)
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
            for k in range(1, cfg.timeout + cfg.turn_steps + 1):
                action = controller(s) if k <= cfg.timeout else ACTIONS[TIMEOUT_TURN]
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
