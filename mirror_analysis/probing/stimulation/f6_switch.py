"""The SOM area (F6) as a switch: its winner margins and the units that belong to a behaviour.

The paper likens the SOM area to F6, which "acts as a switch": :func:`winner_margin` and
:func:`switch_margin` measure how far a state's winner is from being overtaken (in general,
and by a given unit set), :func:`exclusive_winners` finds the SOM units that win only in one
behaviour's states and :func:`preferring_units` the units most active in them.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mirror_analysis._validation import (
    as_float_array,
    as_units,
    check_int,
)
from mirror_analysis.probing.stimulation.electrode import Context


def winner_margin(ctx: Context) -> float:
    """The typical SOM winner margin: median over states of (runner-up - winner) distance."""
    d = np.sort(np.asarray(ctx.base.som_distance), axis=1)
    return float(np.median(d[:, 1] - d[:, 0]))


def switch_margin(ctx: Context, units: Sequence[int] | np.ndarray) -> float:
    """The distance a SOM unit set must make up: median over states of its gap to the winner.

    ``min_{k in units} d_k - d_winner`` per state (0 where one of ``units`` wins already):
    a dose of this size lets the set's best unit overtake the winner in half of the states.
    """
    d = np.asarray(ctx.base.som_distance)
    units = as_units(units, d.shape[1], allow_empty=False)
    return float(np.median(d[:, units].min(axis=1) - d.min(axis=1)))


def exclusive_winners(
    winners: Sequence[int] | np.ndarray, labels: Sequence[str] | np.ndarray, label: str
) -> np.ndarray:
    """SOM units that win in some state labelled ``label`` and in no state of another label.

    E.g. the 'go' SOM units: winners of the 'go' execution trials that never win during
    'pick' or 'lift'. Returns sorted unit indices (possibly empty).
    """
    w = np.asarray(winners).ravel()
    lab = np.asarray(labels, dtype=object).ravel()
    if w.shape != lab.shape:
        raise ValueError(
            f"winners and labels must have the same length, got {w.shape}, {lab.shape}"
        )
    if label not in set(lab):
        raise ValueError(
            f"label {label!r} labels no state; labels are {sorted(set(map(str, lab)))}"
        )
    own = np.unique(w[lab == label])
    other = np.unique(w[lab != label])
    return np.setdiff1d(own, other).astype(np.int64)


def preferring_units(
    activity: np.ndarray, labels: Sequence[str] | np.ndarray, label: str, n: int
) -> np.ndarray:
    """The ``n`` units most active in states labelled ``label`` relative to the other states.

    ``activity`` is ``(n_states, n_units)``; the score of a unit is its mean activity in the
    ``label`` states minus its mean in all other states. Returns sorted unit indices.
    """
    a = as_float_array(activity, "activity")
    if a.ndim != 2:
        raise ValueError(f"activity must be (n_states, n_units), got {a.shape}")
    lab = np.asarray(labels, dtype=object).ravel()
    if lab.shape != (len(a),):
        raise ValueError(f"labels must have one entry per state ({len(a)}), got {lab.shape}")
    mine = lab == label
    if not mine.any() or mine.all():
        raise ValueError(f"label {label!r} must label some but not all states")
    n = check_int(n, "n")
    if n > a.shape[1]:
        raise ValueError(f"n must be at most the number of units ({a.shape[1]}), got {n}")
    score = a[mine].mean(axis=0) - a[~mine].mean(axis=0)
    return np.sort(np.argsort(-score, kind="stable")[:n]).astype(np.int64)
