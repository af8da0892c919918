"""The motor units' receptive fields on the HM sheet, and where recognition differs from them.

A motor unit's receptive field is the set of HM units whose generative weights to it reach a
fraction of its largest weight (paper Fig. 4a; :func:`motor_receptive_fields`);
:func:`rf_columns` gives a classification's field columns, and :func:`rf_localisation` the
share of the difference between recognition and performance, step by step, that lies inside
the field of the teacher's active motor unit (the paper's claims about F5).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from mirror_analysis._validation import check_positive
from mirror_analysis.model.encoding import ACTIONS
from mirror_analysis.probing.units.modulation import _check_recording


def motor_receptive_fields(net: Any, level: float = 0.5) -> np.ndarray:
    """Each motor unit's receptive field on the HM sheet, as a mask ``(4, n_hidden)``.

    Unit ``j`` is in motor unit ``a``'s field when ``W_td[motor row a, j] >= level *
    max_j W_td[motor row a, j]`` (the generative weights of paper Fig. 4a).
    """
    lv = check_positive(level, "level")
    if lv > 1:
        raise ValueError(f"level must lie in (0, 1], got {level!r}")
    W = np.asarray(net.hm.W_td, dtype=np.float64)[net.layout.motor]
    top = W.max(axis=1, keepdims=True)
    return (W >= lv * top) & (top > 0)


def rf_columns(motor_rf: np.ndarray, n_units: int) -> dict[str, np.ndarray]:
    """Columns ``rf_<action>`` and ``in_motor_rf`` of a motor field mask."""
    rf = np.asarray(motor_rf)
    if rf.dtype != bool or rf.shape != (len(ACTIONS), n_units):
        raise ValueError(
            f"motor_rf must be a boolean mask of shape ({len(ACTIONS)}, {n_units}), got "
            f"{rf.dtype} {rf.shape}"
        )
    cols = {f"rf_{a}": rf[i] for i, a in enumerate(ACTIONS)}
    cols["in_motor_rf"] = rf.any(axis=0)
    return cols


def rf_localisation(recording: Any, motor_rf: np.ndarray) -> pd.DataFrame:
    """Where recognition and performance differ on the HM sheet, step by step.

    Per step, ``d = |r(observation) - r1(execution)|`` over the HM units (the two passes
    differ only by the teacher's motor input); ``share`` is the part of the mass ``sum d``
    inside the receptive field of the teacher's active motor unit, ``expected`` that
    field's share of the units, ``enrichment = share / expected``. ``other_share`` is the
    mass inside the other motor units' fields (outside the active one's).

    Returns columns ``seed, episode, step, behaviour, action, mass, share, expected,
    enrichment, other_share`` (``NaN`` shares on steps without any difference).
    """
    keys = [("observation", "HM.r"), ("execution", "HM.r1")]
    _check_recording(recording, keys)
    r = np.asarray(recording.arrays[keys[0]], dtype=np.float64)
    r1 = np.asarray(recording.arrays[keys[1]], dtype=np.float64)
    n_units = r.shape[1]
    rf = rf_columns(motor_rf, n_units)
    masks = np.stack([rf[f"rf_{a}"] for a in ACTIONS]).astype(np.float64)
    trials = recording.trials
    action = trials["action"].astype(str).to_numpy()
    unknown = sorted(set(action) - set(ACTIONS))
    if unknown:
        raise ValueError(f"unknown actions {unknown}; expected one of {ACTIONS}")
    idx = np.array([ACTIONS.index(x) for x in action])
    d = np.abs(r - r1)
    mass = d.sum(axis=1)
    inside = np.einsum("tu,tu->t", d, masks[idx])
    union = d @ rf["in_motor_rf"].astype(np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        share = np.where(mass > 0, inside / mass, np.nan)
        other = np.where(mass > 0, (union - inside) / mass, np.nan)
    expected = masks.sum(axis=1)[idx] / n_units
    with np.errstate(invalid="ignore", divide="ignore"):
        enrichment = share / expected
    return pd.DataFrame(
        {
            "seed": np.int64(getattr(recording, "seed", 0)),
            "episode": trials["episode"].to_numpy(),
            "step": trials["step"].to_numpy() if "step" in trials else np.arange(len(trials)),
            "behaviour": trials["behaviour"].astype(str).to_numpy(),
            "action": action,
            "mass": mass,
            "share": share,
            "expected": expected,
            "enrichment": enrichment,
            "other_share": other,
        }
    )
