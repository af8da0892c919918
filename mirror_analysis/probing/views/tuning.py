"""Each unit's mean response against what is shown: the robot's state, or the condition.

- :func:`tuning_curves`: mean activity per bin of the robot's x, y or phi, binned as
  :func:`numpy.histogram` bins (the toolkit's own tuning curve, checked against
  ``pynapple.compute_tuning_curves``); the recorded probe as it is;
- :func:`observation_execution`: each HM unit's mean response in execution, in observation
  (the observation increment) and to the scene, each against its matching reference.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from mirror_analysis._validation import (
    as_float_array,
    as_units,
    check_choice,
    check_int,
    check_table,
)
from mirror_analysis.probing.probes import Probe, Recording
from mirror_analysis.probing.units.modulation import CONDITION_TESTS, _check_recording, _grid
from mirror_analysis.probing.views.frames import _concat, _frame, unit_class_labels

#: Trial columns a tuning curve can be taken over (the robot's state and its vision frame).
TUNING_FEATURES = ("x", "y", "phi", "vision_x", "vision_y", "vision_phi")
TUNING_COLUMNS = (
    "seed",
    "area",
    "signal",
    "condition",
    "feature",
    "unit",
    "bin",
    "left",
    "right",
    "centre",
    "n",
    "value",
)
#: The condition tests of :func:`observation_execution`, named as in ``CONDITION_TESTS``.
RESPONSE_TESTS = ("execution", "observation_increment", "scene")


# -- tuning curves --------------------------------------------------------------------------
def bin_edges(values: np.ndarray, bins: int | Sequence[float] | np.ndarray) -> np.ndarray:
    """Bin edges as :func:`numpy.histogram_bin_edges`: ``bins`` equal bins over the range
    of ``values`` (an integer), or the given edges (increasing, at least two)."""
    if isinstance(bins, (int, np.integer)) and not isinstance(bins, bool):
        return np.histogram_bin_edges(values, bins=check_int(bins, "bins"))
    edges = as_float_array(bins, "bins")
    if edges.ndim != 1 or edges.size < 2 or np.any(np.diff(edges) <= 0):
        raise ValueError(
            f"bins must be an integer >= 1 or at least two strictly increasing edges, got {bins!r}"
        )
    return edges


def tuning_curves(
    recording: Recording,
    feature: str = "x",
    condition: str = "vision_only",
    probe: str = "HM.r",
    bins: int | Sequence[float] | np.ndarray = 10,
    units: Sequence[int] | np.ndarray | None = None,
) -> pd.DataFrame:
    """Mean activity of each unit per bin of a state feature: the toolkit's tuning curve.

    Parameters
    ----------
    recording
        A recording holding ``(condition, probe)`` and the trial column ``feature``.
    feature
        One of :data:`TUNING_FEATURES` (``x, y, phi``: the robot's state).
    condition, probe
        The recorded array, as recorded (e.g. ``'HM.r'`` in ``'vision_only'``, ``'HM.r2'``
        in ``'execution'``; a SOM distance stays a distance).
    bins
        An integer: that many equal bins over the recorded range of ``feature``
        (:func:`numpy.histogram_bin_edges`); or the bin edges.
    units
        Flat unit indices (default: every unit).

    Returns
    -------
    pandas.DataFrame
        :data:`TUNING_COLUMNS`, one row per unit and bin: ``left`` and ``right`` the bin's
        edges, ``centre`` their midpoint, ``n`` the steps in the bin, ``value`` the
        unweighted mean of the unit's values over those steps (NaN for an empty bin). Bins
        follow :func:`numpy.histogram` (and ``pynapple.compute_tuning_curves``): each bin
        holds ``left <= v < right`` except the last, which holds its right edge too; values
        outside the edges are left out.
    """
    if not isinstance(probe, str) or probe.count(".") != 1:
        raise ValueError(f"probe must be 'area.signal' (e.g. 'HM.r'), got {probe!r}")
    Probe(*probe.split(".")).check(condition)
    if not isinstance(recording, Recording):
        raise ValueError(f"recording must be a probes.Recording, got {type(recording)!r}")
    if (condition, probe) not in recording.arrays:
        have = sorted(f"{c}/{p}" for c, p in recording.arrays)
        raise ValueError(f"the recording lacks {condition}/{probe}; it holds {have}")
    check_choice(feature, "feature", TUNING_FEATURES)
    trials = check_table(recording.trials, [feature], "recording trials")
    v = as_float_array(trials[feature].to_numpy(), f"trials column {feature!r}")
    X = recording.arrays[(condition, probe)]
    if X.shape[0] != len(v):
        raise ValueError(f"{condition}/{probe} has {X.shape[0]} rows for {len(v)} trial steps")
    chosen = np.arange(X.shape[1]) if units is None else as_units(units, X.shape[1])
    edges = bin_edges(v, bins)
    n_bins = edges.size - 1
    index = np.searchsorted(edges, v, side="right") - 1
    index[v == edges[-1]] = n_bins - 1  # the last bin is closed
    inside = (v >= edges[0]) & (v <= edges[-1])
    onehot = np.zeros((int(inside.sum()), n_bins))
    onehot[np.arange(onehot.shape[0]), index[inside]] = 1.0
    counts = onehot.sum(axis=0)
    sums = onehot.T @ np.asarray(X[inside][:, chosen], dtype=np.float64)  # (bins, units)
    with np.errstate(invalid="ignore", divide="ignore"):
        means = np.where(counts[:, None] > 0, sums / counts[:, None], np.nan)
    area, signal = probe.split(".")
    n_u = chosen.size
    return _frame(
        {
            "seed": np.int64(recording.seed),
            "area": area,
            "signal": signal,
            "condition": condition,
            "feature": feature,
            "unit": np.repeat(chosen, n_bins),
            "bin": np.tile(np.arange(n_bins), n_u),
            "left": np.tile(edges[:-1], n_u),
            "right": np.tile(edges[1:], n_u),
            "centre": np.tile(edges[:-1] + np.diff(edges) / 2, n_u),
            "n": np.tile(counts.astype(np.int64), n_u),
            "value": means.T.ravel(),
        },
        n_bins * n_u,
    )


# -- observation against execution ----------------------------------------------------------
def observation_execution(
    recording: Recording, classes: pd.DataFrame | None = None
) -> pd.DataFrame:
    """Each HM unit's mean response in execution, in observation and to the scene.

    Each response is the mean over every trial step of the change from its matching
    reference on the same step (:data:`mirror_analysis.probing.units.modulation.CONDITION_TESTS`):

    - ``execution``: ``HM.r2`` in execution minus ``HM.r1`` with every input silent (the
      null baseline, f(0) = 1/65);
    - ``observation_increment``: ``HM.r`` in observation minus ``HM.r`` in vision only (the
      action-specific part of observation: the observed motor command added to the scene);
    - ``scene``: ``HM.r`` in vision only minus the null baseline (observation against the
      null baseline is ``observation_increment + scene``).

    Unlike the classification, which tests per behaviour x action cell on episode means,
    this pools every step, for a scatter of the whole population.

    Returns
    -------
    pandas.DataFrame
        One row per unit and test: ``seed, area, signal`` (of the tested array),
        ``condition``, ``reference`` (``'condition/probe'`` of the reference), ``test``
        (one of :data:`RESPONSE_TESTS`), ``unit, row, col, cls`` (None without
        ``classes``) and ``value``.
    """
    keys = sorted({k for t in RESPONSE_TESTS for k in CONDITION_TESTS[t]})
    _check_recording(recording, keys)
    n_units = recording.arrays[CONDITION_TESTS["execution"][0]].shape[1]
    cls = (
        np.full(n_units, None, dtype=object)
        if classes is None
        else unit_class_labels(classes, n_units, recording.seed)
    )
    _, cols = _grid(recording, n_units)
    unit = np.arange(n_units)
    parts = []
    for test in RESPONSE_TESTS:
        (condition, probe), ref = CONDITION_TESTS[test]
        a = np.asarray(recording.arrays[(condition, probe)], dtype=np.float64)
        b = np.asarray(recording.arrays[ref], dtype=np.float64)
        parts.append(
            _frame(
                {
                    "seed": np.int64(recording.seed),
                    "area": "HM",
                    "signal": probe.split(".")[1],
                    "condition": condition,
                    "reference": f"{ref[0]}/{ref[1]}",
                    "test": test,
                    "unit": unit,
                    "row": unit // cols,
                    "col": unit % cols,
                    "cls": cls,
                    "value": (a - b).mean(axis=0),
                },
                n_units,
            )
        )
    return _concat(parts)
