"""How well a docking controller docks from the authors' starts, in the twin and in PyBullet.

:func:`evaluate_twin` runs every start at once in the kinematic twin (vectorised);
:func:`evaluate_docking` runs them one at a time in the PyBullet arena or the
:class:`~sim_bullet.embodiment.KinematicTwin`. Both take the trained learner
(:class:`~sim_bullet.docking.DockingPolicy`) or any controller from state to action (e.g.
:class:`~sim_bullet.docking.ScriptedDocking`), and give the same keys in the result.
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
    sample_docking_starts,
    view_position_batch,
)
from .embodiment import KinematicTwin
from .geometry import DEFAULT_GEOMETRY, ArenaGeometry
from .vocabulary import ACTIONS, State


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
    """Docking from ``n`` docking starts, one at a time.

    The starts are :func:`~sim_bullet.docking_task.sample_docking_starts`, drawn from ``seed``.

    ``backend='bullet'`` runs every episode in the PyBullet arena (one client, reset between
    starts); ``'twin'`` in the kinematic twin. An episode succeeds when docked (x < 3 and
    |y| < 4, or x < 1) and fails when the target leaves the view or after ``timeout`` steps
    (default: ``DockingConfig.timeout``, 200).
    Returns the success, lost and timeout rates, the mean and standard deviation of the steps
    to dock, and ``action_mix``: the share of each action over all the episodes' steps.
    """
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
