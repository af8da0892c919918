"""Ablation curves: both tests as growing fractions of the HM area are silenced in an order.

*Ablation curves* (Morcos, Barrett, Rabinowitz & Botvinick 2018) lesion growing fractions of
the HM area in a given *order* (a permutation of the units): random orders
(:func:`random_orders`) give the null band, targeted orders (e.g. by output-potent weight,
:func:`output_potency`, or by class selectivity, :func:`selectivity_index`, through
:func:`ranked_order` or :func:`class_first_order`) test whether some units matter more.
:func:`ablation_curves` measures the curves, :func:`curve_auc` their mean heights. Every curve
starts at the intact network and ends at chance
(:func:`~mirror_analysis.probing.lesions.scoring.chance_levels`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from mirror_analysis._validation import (
    as_float_array,
    as_units,
    check_int,
    check_rng,
    check_table,
    integer_array,
)
from mirror_analysis.probing.lesions.scoring import (
    SCORE_COLUMNS,
    Scorer,
    _check_named,
    _n_hidden,
    _stack,
)

CURVE_COLUMNS = ("order", "repeat", "fraction", "n_ablated", *SCORE_COLUMNS)


# -- validation ---------------------------------------------------------------------------
def check_fractions(fractions: Sequence[float] | np.ndarray) -> np.ndarray:
    """Fractions of units to ablate: a non-empty, strictly increasing sequence in [0, 1]."""
    arr = as_float_array(fractions, "fractions")
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"fractions must be a non-empty 1-D sequence, got shape {arr.shape}")
    outside = arr[(arr < 0.0) | (arr > 1.0)]
    if outside.size:
        raise ValueError(f"fractions must lie in [0, 1], got {float(outside[0])!r}")
    if np.any(np.diff(arr) <= 0):
        raise ValueError(f"fractions must be strictly increasing, got {arr.tolist()}")
    return arr


def check_order(order: Sequence[int] | np.ndarray, n_units: int, name: str = "order") -> np.ndarray:
    """Ablation orders as an ``(n_orders, n_units)`` array, each row a permutation of the units.

    A 1-D order is one row. Empty orders, unknown (out-of-range) units, repeated or missing
    units are refused: a curve must be able to reach the full ablation.
    """
    n_units = check_int(n_units, "n_units")
    arr = integer_array(order, name)
    if arr.size == 0:
        raise ValueError(f"{name} is empty: expected a permutation of the {n_units} units")
    arr = np.atleast_2d(arr)
    if arr.ndim != 2 or arr.shape[1] != n_units:
        raise ValueError(
            f"{name} must have shape ({n_units},) or (n_orders, {n_units}) (every unit once), "
            f"got {np.shape(order)}"
        )
    if arr.min() < 0 or arr.max() >= n_units:
        bad = int(arr.min()) if arr.min() < 0 else int(arr.max())
        raise ValueError(f"unknown unit {bad} in {name}: expected indices 0 .. {n_units - 1}")
    for k, row in enumerate(arr):
        counts = np.bincount(row, minlength=n_units)
        if np.any(counts != 1):
            dup = int(np.flatnonzero(counts > 1)[0])
            raise ValueError(
                f"{name} row {k} is not a permutation: unit {dup} appears "
                f"{int(counts[dup])} times and {int(np.sum(counts == 0))} units are missing"
            )
    return arr


def _check_orders(orders: Mapping[str, object], n_units: int) -> dict[str, np.ndarray]:
    return _check_named(
        orders, "orders", "order", "order", lambda o, lbl: check_order(o, n_units, lbl)
    )


# -- orders ---------------------------------------------------------------------------------
def n_ablated(fractions: Sequence[float] | np.ndarray, n_units: int) -> np.ndarray:
    """Units ablated at each fraction: ``round(fraction * n_units)`` (so 0 -> 0, 1 -> all)."""
    return np.rint(check_fractions(fractions) * check_int(n_units, "n_units")).astype(np.int64)


def random_orders(n_units: int, n_orders: int, rng: np.random.Generator) -> np.ndarray:
    """``(n_orders, n_units)`` independent uniform random permutations of the units."""
    n_units = check_int(n_units, "n_units")
    n_orders = check_int(n_orders, "n_orders")
    rng = check_rng(rng)
    return np.stack([rng.permutation(n_units) for _ in range(n_orders)]).astype(np.int64)


def ranked_order(scores: Sequence[float] | np.ndarray, *, descending: bool = True) -> np.ndarray:
    """The units ordered by ``scores`` (largest first by default; ties by index)."""
    s = as_float_array(scores, "scores")
    if s.ndim != 1 or s.size == 0:
        raise ValueError(f"scores must be a non-empty 1-D array, got shape {s.shape}")
    return np.argsort(-s if descending else s, kind="stable").astype(np.int64)


def class_first_order(
    first: Sequence[int] | np.ndarray,
    n_units: int,
    *,
    rng: np.random.Generator | None = None,
    scores: Sequence[float] | np.ndarray | None = None,
) -> np.ndarray:
    """An order that ablates the units ``first`` before all others.

    Within each part the units are ordered by ``scores`` (largest first) if given, else in a
    random order drawn from ``rng`` (so the curve isolates class membership from any other
    property of the units).
    """
    n_units = check_int(n_units, "n_units")
    head = as_units(first, n_units, "first")
    tail = np.setdiff1d(np.arange(n_units), head)
    if scores is not None:
        s = as_float_array(scores, "scores", shape=(n_units,))
        head = head[np.argsort(-s[head], kind="stable")]
        tail = tail[np.argsort(-s[tail], kind="stable")]
    else:
        if rng is None:
            raise ValueError("class_first_order needs rng= (random order) or scores=")
        rng = check_rng(rng)
        head, tail = rng.permutation(head), rng.permutation(tail)
    return np.concatenate([head, tail]).astype(np.int64)


def output_potency(net: Any) -> np.ndarray:
    """Each HM unit's output-potent weight: the L2 norm of its column of the motor rows of
    ``W_td`` (how strongly its activity drives the four motor units), ``(n_hidden,)``."""
    _n_hidden(net)
    w = np.asarray(net.hm.W_td, dtype=np.float64)[net.layout.motor]
    return np.linalg.norm(w, axis=0)


def selectivity_index(activity: np.ndarray, labels: Sequence[Any] | np.ndarray) -> np.ndarray:
    """Class selectivity of every unit (Morcos et al. 2018): ``(mu_max - mu_rest) /
    (mu_max + mu_rest)``.

    Parameters
    ----------
    activity
        ``(n_steps, n_units)`` non-negative activity (e.g. HM ``r2`` in execution).
    labels
        ``(n_steps,)`` class of every step (e.g. the action), at least two distinct ones.

    Returns
    -------
    numpy.ndarray
        ``(n_units,)``: ``mu_max`` is the largest class-mean activity of the unit and
        ``mu_rest`` the mean of its other class means; 0 for a unit silent in every class.
        0 means no selectivity, 1 activity in one class only.
    """
    a = as_float_array(activity, "activity")
    if a.ndim != 2 or a.shape[0] == 0 or a.shape[1] == 0:
        raise ValueError(f"activity must have shape (n_steps, n_units), got {a.shape}")
    lab = np.asarray(labels)
    if lab.shape != (a.shape[0],):
        raise ValueError(f"labels must have shape ({a.shape[0]},), got {lab.shape}")
    classes, inverse = np.unique(lab, return_inverse=True)
    if classes.size < 2:
        raise ValueError(f"labels must hold at least two classes, got {classes.tolist()}")
    sums = np.zeros((classes.size, a.shape[1]))
    np.add.at(sums, inverse, a)
    means = sums / np.bincount(inverse)[:, None]
    top = means.max(axis=0)
    rest = (means.sum(axis=0) - top) / (classes.size - 1)
    denom = top + rest
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(denom > 0, (top - rest) / np.where(denom > 0, denom, 1.0), 0.0)


# -- ablation curves -----------------------------------------------------------------------
def ablation_curves(
    net: Any,
    orders: Mapping[str, Sequence[int] | np.ndarray],
    fractions: Sequence[float] | np.ndarray,
    states: pd.DataFrame,
    demonstrations: pd.DataFrame,
) -> pd.DataFrame:
    """Scores of both tests as growing fractions of the HM units are ablated in each order.

    Parameters
    ----------
    net
        A trained :class:`~mirror_analysis.model.network.MirrorNetwork`.
    orders
        Order name -> one permutation of the HM units ``(n_hidden,)`` or several
        ``(n_repeats, n_hidden)`` (e.g. ``{'random': random_orders(...), 'output-potent':
        ranked_order(output_potency(net))}``).
    fractions
        Increasing fractions in [0, 1]; ``round(f * n_hidden)`` units are ablated at ``f``.
    states, demonstrations
        The tests, as in :func:`~mirror_analysis.probing.lesions.scoring.lesion_steps`.

    Returns
    -------
    pandas.DataFrame
        ``order, repeat, fraction, n_ablated, test, behaviour, metric, value, n``. A unit
        set reached by several orders (always the empty and the full set) is measured once,
        so at fraction 0 every curve is the intact network and at 1 the chance level.
    """
    n = _n_hidden(net)
    checked = _check_orders(orders, n)
    fr = check_fractions(fractions)
    ks = n_ablated(fr, n)
    scorer = Scorer(net, states, demonstrations)
    rows = []
    for name, perms in checked.items():
        for repeat, perm in enumerate(perms):
            for f, k in zip(fr, ks, strict=True):
                labels = {
                    "order": name,
                    "repeat": repeat,
                    "fraction": float(f),
                    "n_ablated": int(k),
                }
                rows.append((labels, scorer(perm[:k])))
    return _stack(rows, CURVE_COLUMNS)


def curve_auc(curves: pd.DataFrame) -> pd.DataFrame:
    """The mean height of each ablation curve: trapezoidal area over the fractions divided
    by their span (Morcos et al. compare curves this way), per ``order, repeat, test,
    behaviour, metric``."""
    need = ["order", "repeat", "fraction", "test", "behaviour", "metric", "value"]
    check_table(curves, need, "curves")
    extra = [c for c in curves.columns if c not in (*CURVE_COLUMNS,) and c != "kind"]
    keys = [*extra, "order", "repeat", "test", "behaviour", "metric"]
    rows = []
    for key, group in curves.groupby(keys, sort=False):
        g = group.sort_values("fraction")
        x, y = g["fraction"].to_numpy(float), g["value"].to_numpy(float)
        span = x[-1] - x[0]
        auc = float(np.trapezoid(y, x) / span) if span > 0 else float(y.mean())
        rows.append((*key, auc))
    return pd.DataFrame(rows, columns=[*keys, "auc"])
