"""HM ("F5") units classified as the field classifies recorded neurons (docs/probe_units.md).

Every unit is tested per behaviour x action cell in each condition against its reference
(:mod:`mirror_analysis.probing.units.modulation`). The classes (:func:`classes_from_cells`), with
E = execution, D = execution without vision, S = scene, I = observation increment:

- a unit is *motor-related* when it is modulated without vision (D), or in execution with
  neither a scene response nor an observation increment that could explain it
  (E and not S and not I). A unit whose execution response is gone without vision and which
  answers the scene or the observed action is visual: its discharge in execution is the
  sight of the scene, as for the field's visual neurons recorded in the light only;
- ``mirror``: motor-related and I;
- ``canonical``: motor-related and S, without I (it answers the object, not the observed
  action; Murata et al. 1997, Rizzolatti & Luppino 2001);
- ``purely_motor``: motor-related, neither S nor I;
- ``visual`` (observation-only): not motor-related, S or I;
- ``unmodulated``: the rest.

The previous definitions (one test per condition on the median over all episodes of all
behaviours pooled, vision only against execution) are kept as :func:`classify_pooled` so
that reports can show what changed. Tables over a classification are in
:mod:`mirror_analysis.probing.units.tables`, the congruence of mirror units in
:mod:`mirror_analysis.probing.units.congruence`. Everything returns long-form pandas DataFrames.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from mirror_analysis._validation import check_positive, check_table
from mirror_analysis.model.encoding import ACTIONS, WORDS
from mirror_analysis.probing.units.modulation import (
    BASELINE,
    CELL_COLUMNS,
    CONDITION_TESTS,
    EXECUTION,
    EXECUTION_MOTOR,
    OBSERVATION,
    VISION_ONLY,
    _check_recording,
    _grid,
    cell_modulation,
    episode_means,
    label_tuning,
    modulation,
    overlap_index,
    produced_actions,
)
from mirror_analysis.probing.units.motor_fields import rf_columns
from mirror_analysis.stats.summary import benjamini_hochberg

#: Unit classes of the field's definitions, in the order used in tables and plots.
CLASSES = ("mirror", "canonical", "purely_motor", "visual", "unmodulated")
#: Classes of the previous definitions (pooled median, vision only vs execution).
PREVIOUS_CLASSES = ("mirror", "execution_only", "observation_only", "unmodulated")
#: The two definitions a classification frame can hold (column ``definition``).
DEFINITIONS = ("field", "previous")


# -- input checks -------------------------------------------------------------------------------
def _check_alpha(alpha: float) -> float:
    a = float(alpha)
    if not 0.0 < a < 1.0:
        raise ValueError(f"alpha must lie strictly between 0 and 1, got {alpha!r}")
    return a


def _check_classes(classes: Any, needs: Sequence[str]) -> pd.DataFrame:
    return check_table(classes, needs, "classes")


def _units_frame(recording: Any, n_units: int, definition: str) -> pd.DataFrame:
    _, cols = _grid(recording, n_units)
    unit = np.arange(n_units)
    return pd.DataFrame(
        {
            "seed": np.int64(getattr(recording, "seed", 0)),
            "definition": definition,
            "unit": unit,
            "row": unit // cols,
            "col": unit % cols,
        }
    )


# -- the field's classification --------------------------------------------------------------
def _class_rule(mod: dict[str, np.ndarray]) -> np.ndarray:
    """The field's classes from per-condition modulation flags (see the module docstring)."""
    e, d, s, i = (mod[k] for k in ("execution", "execution_dark", "scene", "observation_increment"))
    motor = d | (e & ~s & ~i)
    return np.select(
        [motor & i, motor & s & ~i, motor & ~s & ~i, ~motor & (s | i)],
        list(CLASSES[:4]),
        "unmodulated",
    )


def classes_from_cells(
    cells: pd.DataFrame, *, alpha: float = 0.05, min_effect: float = 0.05
) -> pd.DataFrame:
    """The field's class of every unit from its cell tests.

    ``cells`` is a :func:`~mirror_analysis.probing.units.modulation.cell_modulation` frame. Returns
    one row per (seed, unit): ``cls`` and, per condition ``c`` of the cells,
    ``c_modulated`` (any cell with ``q < alpha`` and ``|change| >= min_effect``),
    ``c_cells`` (how many cells are), ``c_best`` (the ``'behaviour:action'`` cell of the
    largest ``|change|`` among the modulated cells, or among all when none is) and
    ``c_change`` / ``c_effect`` (that cell's median change and rank-biserial effect).
    """
    a = _check_alpha(alpha)
    effect = check_positive(min_effect, "min_effect", allow_zero=True)
    c = check_table(cells, CELL_COLUMNS, "cells")
    have = set(c["condition"].unique())
    need = ("execution", "execution_dark", "scene", "observation_increment")
    lacking = [k for k in need if k not in have]
    if lacking:
        raise ValueError(f"cells lack the conditions {lacking} that the classes need")
    present = [k for k in CONDITION_TESTS if k in have]
    parts = []
    for seed, g in c.groupby("seed", sort=True):
        units = np.unique(g["unit"].to_numpy(np.int64))
        out = pd.DataFrame({"seed": seed, "unit": units})
        mod = {}
        for cond in present:
            h = g[g["condition"] == cond]
            col = np.searchsorted(units, h["unit"].to_numpy(np.int64))
            label = (h["behaviour"].astype(str) + ":" + h["action"].astype(str)).to_numpy()
            names, row = np.unique(label, return_inverse=True)
            shape = (len(names), len(units))
            change, eff = np.full(shape, np.nan), np.full(shape, np.nan)
            change[row, col] = h["change"].to_numpy(np.float64)
            eff[row, col] = h["effect"].to_numpy(np.float64)
            hit = np.zeros(shape, bool)
            hit[row, col] = ((h["q"] < a) & (h["change"].abs() >= effect)).to_numpy()
            size = np.where(hit, 1e6, 0.0) + np.nan_to_num(np.abs(change), nan=-1.0)
            best = np.argmax(size, axis=0)
            pick = (best, np.arange(len(units)))
            mod[cond] = hit.any(axis=0)
            out[f"{cond}_modulated"] = mod[cond]
            out[f"{cond}_cells"] = hit.sum(axis=0)
            out[f"{cond}_best"] = names[best].astype(object)
            out[f"{cond}_change"] = change[pick]
            out[f"{cond}_effect"] = eff[pick]
        out.insert(2, "cls", _class_rule(mod))
        parts.append(out)
    return pd.concat(parts, ignore_index=True)


def _preferences(recording: Any, out: pd.DataFrame, signs: dict[str, np.ndarray]) -> None:
    """Columns ``obs_/exe_preferred_action`` and ``_behaviour`` (signed tuning vs baseline)."""
    trials = recording.trials
    base = np.asarray(recording.arrays[BASELINE], np.float64).mean(axis=0)
    step_actions = {
        "obs": trials["action"].astype(str).to_numpy(),
        "exe": produced_actions(recording),
    }
    behaviours = trials["behaviour"].astype(str).to_numpy()
    for prefix, key in (("obs", OBSERVATION), ("exe", EXECUTION)):
        values = recording.arrays[key]
        for what, labels, choices in (
            ("action", step_actions[prefix], ACTIONS),
            ("behaviour", behaviours, WORDS),
        ):
            tuning = (label_tuning(values, labels, choices) - base) * signs[prefix]
            tuning = np.where(np.isnan(tuning), -np.inf, tuning)
            out[f"{prefix}_preferred_{what}"] = np.asarray(choices, dtype=object)[
                np.argmax(tuning, axis=0)
            ]


def classify_units(
    recording: Any,
    *,
    alpha: float = 0.05,
    min_effect: float = 0.05,
    motor_rf: np.ndarray | None = None,
    cells: pd.DataFrame | None = None,
) -> pd.DataFrame:
    """Classify every HM unit as mirror, canonical, purely motor, visual or unmodulated.

    Parameters
    ----------
    recording
        A :class:`mirror_analysis.probing.probes.Recording` of every condition of
        :data:`~mirror_analysis.probing.units.modulation.CONDITION_TESTS` plus ``('execution',
        'motor.output')``.
    alpha
        False-discovery rate of the family of all units x cells x conditions.
    min_effect
        Smallest absolute median change (activation units) of a cell that counts.
    motor_rf
        Optional motor field mask
        (:func:`~mirror_analysis.probing.units.motor_fields.motor_receptive_fields`): adds
        ``rf_<action>`` and ``in_motor_rf`` columns.
    cells
        The recording's :func:`~mirror_analysis.probing.units.modulation.cell_modulation`, if
        already computed.

    Returns
    -------
    pandas.DataFrame
        One row per HM unit: ``seed, definition`` (``'field'``), ``unit, row, col, cls``, the
        per-condition columns of :func:`classes_from_cells`, ``obs_/exe_preferred_action``
        (observation: by the teacher's action; execution: by the action the network
        produced) and ``_behaviour``, ``overlap``
        (:func:`~mirror_analysis.probing.units.modulation.overlap_index`) and ``n_episodes``.
    """
    _check_recording(recording, [EXECUTION_MOTOR, OBSERVATION, EXECUTION, BASELINE])
    cells = cell_modulation(recording) if cells is None else cells
    classes = classes_from_cells(cells, alpha=alpha, min_effect=min_effect)
    n_units = recording.arrays[EXECUTION].shape[1]
    out = _units_frame(recording, n_units, "field")
    got = classes.drop(columns="seed").set_index("unit").reindex(out["unit"])
    if got["cls"].isna().any():
        raise ValueError("cells do not cover every unit of the recording")
    for col in got.columns:
        out[col] = got[col].to_numpy()
    signs = {
        "obs": np.where(out["observation_increment_change"].to_numpy() < 0, -1.0, 1.0),
        "exe": np.where(out["execution_change"].to_numpy() < 0, -1.0, 1.0),
    }
    _preferences(recording, out, signs)
    out["overlap"] = overlap_index(recording)
    out["n_episodes"] = recording.trials["episode"].nunique()
    if motor_rf is not None:
        for name, col in rf_columns(motor_rf, n_units).items():
            out[name] = col
    return out


# -- the previous definitions ----------------------------------------------------------------
def classify_pooled(
    recording: Any,
    *,
    alpha: float = 0.05,
    min_effect: float = 0.05,
    motor_rf: np.ndarray | None = None,
) -> pd.DataFrame:
    """The previous definitions, kept for comparison: one test per condition, pooled.

    Vision only (``HM.r``) and execution (``HM.r2``) are each tested against the baseline on
    the median over every episode of every behaviour pooled (two-sided Wilcoxon over
    episodes; Benjamini-Hochberg over units x both conditions): modulated in both ->
    ``mirror``, execution only -> ``execution_only``, vision only -> ``observation_only``.
    Returns ``seed, definition`` (``'previous'``), ``unit, row, col, cls``,
    ``obs_/exe_change``, ``_q`` and ``_modulated`` (and the motor field columns).
    """
    a = _check_alpha(alpha)
    effect = check_positive(min_effect, "min_effect", allow_zero=True)
    _check_recording(recording, [VISION_ONLY, EXECUTION, BASELINE])
    episodes = recording.trials["episode"].to_numpy()
    base = episode_means(recording.arrays[BASELINE], episodes)
    parts = {
        prefix: modulation(episode_means(recording.arrays[k], episodes) - base)
        for prefix, k in (("obs", VISION_ONLY), ("exe", EXECUTION))
    }
    n_units = base.shape[1]
    q = benjamini_hochberg(np.concatenate([parts["obs"]["p"], parts["exe"]["p"]]))
    out = _units_frame(recording, n_units, "previous")
    flags = {}
    for i, prefix in enumerate(("obs", "exe")):
        qs = q[i * n_units : (i + 1) * n_units]
        change = parts[prefix]["change"].to_numpy()
        flags[prefix] = (qs < a) & (np.abs(change) >= effect)
        out[f"{prefix}_change"], out[f"{prefix}_q"] = change, qs
        out[f"{prefix}_modulated"] = flags[prefix]
    obs_m, exe_m = flags["obs"], flags["exe"]
    cls = np.select(
        [obs_m & exe_m, exe_m & ~obs_m, obs_m & ~exe_m], list(PREVIOUS_CLASSES[:3]), "unmodulated"
    )
    out.insert(5, "cls", cls)
    if motor_rf is not None:
        for name, col in rf_columns(motor_rf, n_units).items():
            out[name] = col
    return out
