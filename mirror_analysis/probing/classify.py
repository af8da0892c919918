"""HM ("F5") units classified as the field classifies recorded neurons (DESIGN.md section 8).

The model mapped onto a physiology experiment (Gallese et al. 1996; Rizzolatti & Luppino
2001; Umilta et al. 2001; Kraskov et al. 2009; Bonini et al. 2014):

- *execution* = performance, step 2 (``('execution', 'HM.r2')``, the activity that drives
  the motor output; step 1 is vision-only recognition by construction, tested as the scene);
- *execution without vision* = the instruction alone (``('language_only', 'HM.r2')``, the
  analogue of grasping in the dark);
- *scene / object presentation* = vision only (``('vision_only', 'HM.r')``) against the
  null input (f(0) = 1/65 on every unit, the explicit baseline);
- *action observation* = the paper's recognition (``('observation', 'HM.r')``: the observed
  motor command with the scene); its action-specific part is the *observation increment*,
  observation minus vision only on the same states;
- *the observed action without the scene* = motor input only (``('motor_only', 'HM.r')``),
  tested and reported; it does not enter the classes.

Each unit is tested where physiology tests it, in its effective condition: per behaviour x
action cell (the behaviour of the trial and the teacher's action at the step), with the
episodes of that behaviour as trials (the mean over the episode's steps in the cell), by a
two-sided Wilcoxon signed-rank test of the change; one Benjamini-Hochberg family holds
every unit x cell x condition of a seed (:func:`cell_modulation`). A unit is *modulated* in
a condition when any of its cells has ``q < alpha`` and ``|median change| >= min_effect``.

The classes (:func:`classes_from_cells`), with E = execution, D = execution without
vision, S = scene, I = observation increment:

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
that reports can show what changed. Besides the classes: congruence of mirror units with a
state-matched null (:func:`congruence_counts`), a per-unit overlap index, proportions under
both denominators and over a min-effect sweep, and the localisation tests behind the
paper's claims about F5. Everything returns long-form pandas DataFrames.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd
from scipy import stats

from mirror_analysis._validation import (
    check_choice,
    check_int,
    check_positive,
    check_rng,
    check_table,
)
from mirror_analysis.model.encoding import ACTIONS, WORDS
from mirror_analysis.stats.summary import benjamini_hochberg, odds_ratio

#: Unit classes of the field's definitions, in the order used in tables and plots.
CLASSES = ("mirror", "canonical", "purely_motor", "visual", "unmodulated")
#: Classes of the previous definitions (pooled median, vision only vs execution).
PREVIOUS_CLASSES = ("mirror", "execution_only", "observation_only", "unmodulated")
#: The two definitions a classification frame can hold (column ``definition``).
DEFINITIONS = ("field", "previous")
#: Congruence categories of mirror units (Gallese et al. 1996).
CONGRUENCE = ("strictly", "broadly", "non-congruent")
#: What mirror units are tuned over: teacher/produced motor actions, or behaviours (words).
TUNING_LABELS = {"action": ACTIONS, "behaviour": WORDS}
BASELINE = ("null", "HM.r1")
EXECUTION = ("execution", "HM.r2")
EXECUTION_MOTOR = ("execution", "motor.output")
OBSERVATION = ("observation", "HM.r")
VISION_ONLY = ("vision_only", "HM.r")
#: Each condition a unit is tested in: the recorded array and its reference (same steps).
CONDITION_TESTS: dict[str, tuple[tuple[str, str], tuple[str, str]]] = {
    "execution": (EXECUTION, BASELINE),
    "execution_dark": (("language_only", "HM.r2"), BASELINE),
    "scene": (VISION_ONLY, BASELINE),
    "observation_increment": (OBSERVATION, VISION_ONLY),
    "motor_only": (("motor_only", "HM.r"), BASELINE),
}
#: Fewest trials (episodes) of a cell for it to be tested: with 6 an exact two-sided
#: signed-rank test can reach p = 1/32.
MIN_TRIALS = 6
#: Standard deviation (activation units) under which a unit counts as constant.
CONSTANT_SD = 1e-6
TRIAL_NEEDS = ("episode", "action", "behaviour")
#: Largest number of episodes tested with the exact signed-rank distribution.
EXACT_MAX_EPISODES = 50
#: Bins per state variable (x, y, phi; quantile bins) of the state-matched null.
STATE_BINS = 4
CELL_COLUMNS = (
    "seed",
    "unit",
    "condition",
    "behaviour",
    "action",
    "n_trials",
    "change",
    "mean_change",
    "effect",
    "p",
    "q",
)


# -- input checks -------------------------------------------------------------------------------
def _check_alpha(alpha: float) -> float:
    a = float(alpha)
    if not 0.0 < a < 1.0:
        raise ValueError(f"alpha must lie strictly between 0 and 1, got {alpha!r}")
    return a


def _check_recording(recording: Any, keys: Sequence[tuple[str, str]]) -> None:
    arrays = getattr(recording, "arrays", None)
    trials = getattr(recording, "trials", None)
    if not isinstance(arrays, dict) or not isinstance(trials, pd.DataFrame):
        raise ValueError(
            f"recording must be a mirror_analysis.probing.probes.Recording, got {type(recording)!r}"
        )
    missing = [f"{c}/{p}" for c, p in keys if (c, p) not in arrays]
    if missing:
        have = sorted(f"{c}/{p}" for c, p in arrays)
        raise ValueError(
            f"recording lacks {missing}; record the conditions "
            f"{sorted({k.split('/')[0] for k in missing})} (it has {have})"
        )
    lacking = [c for c in TRIAL_NEEDS if c not in trials.columns]
    if lacking:
        raise ValueError(f"recording trials lack columns {lacking}")
    n = len(trials)
    if n == 0:
        raise ValueError("recording has no trial steps")
    bad = [f"{c}/{p}" for c, p in keys if arrays[(c, p)].shape[0] != n]
    if bad:
        raise ValueError(f"arrays {bad} do not have one row per trial step ({n})")
    hm = {arrays[k].shape[1] for k in keys if k[1].startswith("HM.")}
    if len(hm) > 1:
        raise ValueError(f"the HM arrays disagree on the number of units: {sorted(hm)}")


def _grid(recording: Any, n_units: int) -> tuple[int, int]:
    shape = getattr(recording, "shapes", {}).get("HM.r")
    if shape is None or shape[0] * shape[1] != n_units:
        side = round(float(np.sqrt(n_units)))
        shape = (side, n_units // side) if side * (n_units // side) == n_units else (1, n_units)
    return int(shape[0]), int(shape[1])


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


# -- per-unit statistics ------------------------------------------------------------------------
def episode_means(values: np.ndarray, episodes: np.ndarray) -> np.ndarray:
    """Mean of ``values`` ``(n_steps, n_units)`` over the steps of each episode (sorted ids).

    Returns ``(n_episodes, n_units)`` float64.
    """
    ids, inv = np.unique(np.asarray(episodes), return_inverse=True)
    sums = np.zeros((len(ids), values.shape[1]))
    np.add.at(sums, inv, np.asarray(values, dtype=np.float64))
    return sums / np.bincount(inv, minlength=len(ids))[:, None]


def modulation(changes: np.ndarray) -> pd.DataFrame:
    """Median and mean change, rank-biserial effect and the two-sided Wilcoxon signed-rank
    test per unit.

    Parameters
    ----------
    changes
        ``(n_trials, n_units)`` trial-mean activity minus its reference.

    Returns
    -------
    pandas.DataFrame
        One row per unit: ``change`` (median over trials), ``mean_change``, ``effect`` (the
        matched-pairs rank-biserial correlation, Kerby 2014: ``(R+ - R-) / (R+ + R-)`` of the
        ranked non-zero ``|change|``, in [-1, 1]), ``stat`` (the signed-rank statistic),
        ``p`` and ``sign`` (``'facilitation'``, ``'suppression'`` or ``'none'`` from the
        median). A unit whose changes are all zero has ``p = 1`` and ``effect = 0``.
    """
    d = np.asarray(changes, dtype=np.float64)
    n_units = d.shape[1]
    stat, p = np.zeros(n_units), np.ones(n_units)
    testable = np.any(d != 0, axis=0)
    # exact null distribution for small samples without ties or zeros, the normal
    # approximation (with tie correction) otherwise; never scipy's exhaustive permutations
    mags = np.sort(np.abs(d), axis=0)
    clean = np.all(mags > 0, axis=0) & np.all(np.diff(mags, axis=0) > 0, axis=0)
    exact = testable & clean & (d.shape[0] <= EXACT_MAX_EPISODES)
    for cols, method in ((exact, "exact"), (testable & ~exact, "approx")):
        if d.shape[0] >= 2 and cols.any():
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                res = stats.wilcoxon(d[:, cols], axis=0, method=method)
            stat[cols] = res.statistic
            p[cols] = np.where(np.isfinite(res.pvalue), res.pvalue, 1.0)
    ranks = stats.rankdata(np.where(d == 0, np.nan, np.abs(d)), axis=0, nan_policy="omit")
    ranks = np.nan_to_num(ranks)
    total = ranks.sum(axis=0)
    signed = (ranks * np.sign(d)).sum(axis=0)
    effect = np.divide(signed, total, out=np.zeros(n_units), where=total > 0)
    median = np.median(d, axis=0)
    sign = np.where(median > 0, "facilitation", np.where(median < 0, "suppression", "none"))
    return pd.DataFrame(
        {
            "change": median,
            "mean_change": d.mean(axis=0),
            "effect": effect,
            "stat": stat,
            "p": p,
            "sign": sign,
        }
    )


def label_tuning(values: np.ndarray, labels: Sequence[str], choices: Sequence[str]) -> np.ndarray:
    """Mean activity per label: ``(len(choices), n_units)``, NaN for labels never seen."""
    labels = np.asarray(labels, dtype=object)
    onehot = np.stack([labels == c for c in choices]).astype(np.float64)
    counts = onehot.sum(axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return (onehot @ np.asarray(values, dtype=np.float64)) / counts


def produced_actions(recording: Any) -> np.ndarray:
    """The network's action at each step of execution: argmax of the motor output."""
    _check_recording(recording, [EXECUTION_MOTOR])
    motor = recording.arrays[EXECUTION_MOTOR]
    return np.asarray(ACTIONS, dtype=object)[np.argmax(motor, axis=1)]


def overlap_index(recording: Any) -> np.ndarray:
    """Per-unit Pearson correlation over steps of observation ``r`` and execution ``r2``.

    Steps are matched (same state of the same trial in both conditions). A unit whose
    activity is constant (standard deviation below ``CONSTANT_SD``) in either condition has
    no defined correlation: ``NaN``.
    """
    _check_recording(recording, [OBSERVATION, EXECUTION])
    a = np.asarray(recording.arrays[OBSERVATION], dtype=np.float64)
    b = np.asarray(recording.arrays[EXECUTION], dtype=np.float64)
    a, b = a - a.mean(axis=0), b - b.mean(axis=0)
    sa, sb = np.sqrt((a * a).mean(axis=0)), np.sqrt((b * b).mean(axis=0))
    ok = (sa >= CONSTANT_SD) & (sb >= CONSTANT_SD)
    out = np.full(a.shape[1], np.nan)
    out[ok] = (a[:, ok] * b[:, ok]).mean(axis=0) / (sa[ok] * sb[ok])
    return out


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


# -- the field's classification --------------------------------------------------------------
def cell_modulation(recording: Any, conditions: Sequence[str] | None = None) -> pd.DataFrame:
    """Every unit tested in every behaviour x action cell of every condition.

    Parameters
    ----------
    recording
        A :class:`mirror_analysis.probing.probes.Recording` holding the arrays of
        :data:`CONDITION_TESTS` for ``conditions``.
    conditions
        Names of :data:`CONDITION_TESTS` (default: all).

    Returns
    -------
    pandas.DataFrame
        :data:`CELL_COLUMNS`, one row per (condition, behaviour, action, unit) cell with at
        least :data:`MIN_TRIALS` episodes: ``n_trials`` (episodes with steps in the cell),
        ``change`` (median over them of the episode-mean change from the reference),
        ``mean_change``, ``effect`` (rank-biserial), ``p`` (two-sided Wilcoxon signed-rank)
        and ``q`` (Benjamini-Hochberg over every row of the frame: units x cells x
        conditions). ``action`` is the teacher's action at the step, the trial type.
    """
    names = list(CONDITION_TESTS) if conditions is None else list(conditions)
    for c in names:
        check_choice(c, "condition test", CONDITION_TESTS)
    keys = sorted({k for c in names for k in CONDITION_TESTS[c]})
    _check_recording(recording, keys)
    trials = recording.trials
    episodes = trials["episode"].to_numpy()
    behaviour = trials["behaviour"].astype(str).to_numpy()
    action = trials["action"].astype(str).to_numpy()
    cells = [
        (b, a, np.flatnonzero((behaviour == b) & (action == a))) for b in WORDS for a in ACTIONS
    ]
    cells = [(b, a, idx) for b, a, idx in cells if len(np.unique(episodes[idx])) >= MIN_TRIALS]
    seed = np.int64(getattr(recording, "seed", 0))
    parts = []
    for name in names:
        tested, reference = CONDITION_TESTS[name]
        diff = np.asarray(recording.arrays[tested], np.float64) - np.asarray(
            recording.arrays[reference], np.float64
        )
        n_units = diff.shape[1]
        for b, a, idx in cells:
            per_trial = episode_means(diff[idx], episodes[idx])
            m = modulation(per_trial)
            parts.append(
                pd.DataFrame(
                    {
                        "seed": seed,
                        "unit": np.arange(n_units),
                        "condition": name,
                        "behaviour": b,
                        "action": a,
                        "n_trials": per_trial.shape[0],
                        "change": m["change"].to_numpy(),
                        "mean_change": m["mean_change"].to_numpy(),
                        "effect": m["effect"].to_numpy(),
                        "p": m["p"].to_numpy(),
                    }
                )
            )
    if not parts:
        raise ValueError(
            f"no behaviour x action cell has {MIN_TRIALS} or more episodes; record more trials"
        )
    out = pd.concat(parts, ignore_index=True)
    out["q"] = benjamini_hochberg(out["p"].to_numpy())
    return out[list(CELL_COLUMNS)]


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
    """The field's class of every unit from its cell tests (:func:`cell_modulation`).

    Returns one row per (seed, unit): ``cls`` and, per condition ``c`` of the cells,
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
        :data:`CONDITION_TESTS` plus ``('execution', 'motor.output')``.
    alpha
        False-discovery rate of the family of all units x cells x conditions.
    min_effect
        Smallest absolute median change (activation units) of a cell that counts.
    motor_rf
        Optional motor field mask (:func:`motor_receptive_fields`): adds ``rf_<action>``
        and ``in_motor_rf`` columns.
    cells
        The recording's :func:`cell_modulation`, if already computed.

    Returns
    -------
    pandas.DataFrame
        One row per HM unit: ``seed, definition`` (``'field'``), ``unit, row, col, cls``, the
        per-condition columns of :func:`classes_from_cells`, ``obs_/exe_preferred_action``
        (observation: by the teacher's action; execution: by the action the network
        produced) and ``_behaviour``, ``overlap`` (:func:`overlap_index`) and ``n_episodes``.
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


# -- proportions ------------------------------------------------------------------------------
def _check_classes(classes: Any, needs: Sequence[str]) -> pd.DataFrame:
    return check_table(classes, needs, "classes")


def _classes_of(definition: str) -> tuple[str, ...]:
    return CLASSES if definition == "field" else PREVIOUS_CLASSES


def class_proportions(classes: pd.DataFrame) -> pd.DataFrame:
    """Counts and fractions of each class per seed and definition, under both denominators.

    Returns columns ``seed, definition, cls, n, fraction`` (of all units),
    ``fraction_modulated`` (of the modulated units; NaN for ``'unmodulated'`` and when no
    unit is modulated), ``n_modulated`` and ``n_units``.
    """
    c = _check_classes(classes, ["seed", "definition", "cls"])
    rows = []
    for (seed, definition), g in c.groupby(["seed", "definition"], sort=True):
        names = _classes_of(definition)
        counts = g["cls"].value_counts()
        n_mod = int(sum(counts.get(k, 0) for k in names[:-1]))
        for k in names:
            n = int(counts.get(k, 0))
            frac_mod = n / n_mod if (k != "unmodulated" and n_mod) else np.nan
            rows.append((seed, definition, k, n, n / len(g), frac_mod, n_mod, len(g)))
    return pd.DataFrame(
        rows,
        columns=[
            "seed",
            "definition",
            "cls",
            "n",
            "fraction",
            "fraction_modulated",
            "n_modulated",
            "n_units",
        ],
    )


def mirror_fraction(classes: pd.DataFrame) -> pd.DataFrame:
    """The mirror fraction among modulated units per seed and definition."""
    p = class_proportions(classes)
    m = p[p["cls"] == "mirror"][["seed", "definition", "fraction_modulated", "n_modulated"]]
    return m.rename(columns={"fraction_modulated": "mirror_fraction"}).reset_index(drop=True)


def class_transitions(classes: pd.DataFrame) -> pd.DataFrame:
    """How each unit's class under the previous definitions maps onto the field's.

    Returns columns ``seed, before`` (previous class), ``after`` (field class), ``n`` (every
    pair, zero counts included).
    """
    c = _check_classes(classes, ["seed", "definition", "unit", "cls"])
    for d in DEFINITIONS:
        if d not in set(c["definition"]):
            raise ValueError(f"classes hold no classification of definition {d!r}")
    wide = c.pivot_table(
        index=["seed", "unit"], columns="definition", values="cls", aggfunc="first"
    )
    rows = []
    for seed, g in wide.groupby(level="seed", sort=True):
        pair = pd.crosstab(g["previous"], g["field"]).reindex(
            index=PREVIOUS_CLASSES, columns=CLASSES
        )
        pair = pair.fillna(0).astype(int)
        rows.extend((seed, b, a, int(pair.loc[b, a])) for b in PREVIOUS_CLASSES for a in CLASSES)
    return pd.DataFrame(rows, columns=["seed", "before", "after", "n"])


def threshold_sweep(
    cells: pd.DataFrame, min_effects: Sequence[float], alpha: float = 0.05
) -> pd.DataFrame:
    """The field's class proportions for other ``min_effect`` thresholds (same cell tests).

    Returns ``seed, min_effect, cls, n, fraction, fraction_modulated, n_modulated,
    n_units`` (:func:`class_proportions` per threshold).
    """
    parts = []
    for m in min_effects:
        m = check_positive(m, "min_effect", allow_zero=True)
        cls = classes_from_cells(cells, alpha=alpha, min_effect=m)
        props = class_proportions(cls[["seed", "cls"]].assign(definition="field"))
        parts.append(props.drop(columns="definition").assign(min_effect=m))
    out = pd.concat(parts, ignore_index=True)
    return out[["seed", "min_effect", *[c for c in out.columns if c not in ("seed", "min_effect")]]]


# -- congruence -------------------------------------------------------------------------------
def state_bins(trials: pd.DataFrame, bins: int = STATE_BINS) -> np.ndarray:
    """Each step's bin of the robot state: quantile bins of ``vision_x``, ``vision_y`` and
    ``vision_phi`` (``bins`` each), combined into one integer label."""
    k = check_int(bins, "bins")
    check_table(trials, ["vision_x", "vision_y", "vision_phi"], "trials")
    label = np.zeros(len(trials), dtype=np.int64)
    for col in ("vision_x", "vision_y", "vision_phi"):
        v = trials[col].to_numpy(np.float64)
        edges = np.unique(np.quantile(v, np.linspace(0, 1, k + 1)[1:-1]))
        label = label * (k + 1) + np.searchsorted(edges, v, side="right")
    return label


def permute_within(labels: np.ndarray, groups: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """``labels`` randomly permuted among the steps of each group (a state-matched shuffle)."""
    order = np.lexsort((rng.random(len(labels)), groups))
    sorted_slots = np.argsort(groups, kind="stable")
    out = np.empty_like(labels)
    out[sorted_slots] = labels[order]
    return out


def ambiguous_steps(trials: pd.DataFrame, bins: np.ndarray) -> np.ndarray:
    """Steps in state bins where the teacher's action differs between behaviours: there
    the action is not a function of the state, so congruence cannot come from the state."""
    frame = pd.DataFrame(
        {"bin": bins, "behaviour": trials["behaviour"].astype(str), "action": trials["action"]}
    )
    per = frame.groupby(["bin", "behaviour"])["action"].agg(lambda s: s.mode().iloc[0])
    n_actions = per.groupby(level="bin").nunique()
    return frame["bin"].map(n_actions).to_numpy() > 1


def _tuning(
    values: np.ndarray,
    labels: np.ndarray,
    choices: Sequence[str],
    base: np.ndarray,
    sign: np.ndarray,
) -> np.ndarray:
    return (label_tuning(values, labels, choices) - base) * sign


def effective_sets(tuning: np.ndarray, level: float) -> np.ndarray:
    """Labels with a response ``>= level *`` the unit's best response (``(L, n)`` bool).

    A unit without any positive (signed) response has an empty set; NaN rows (labels never
    seen) are never effective.
    """
    t = np.where(np.isnan(tuning), -np.inf, tuning)
    top = t.max(axis=0, keepdims=True) if len(t) else np.zeros((1, t.shape[1]))
    return (t >= level * top) & (top > 0)


def _categories(obs: np.ndarray, exe: np.ndarray, axis: int = 0) -> np.ndarray:
    """Congruence from effective sets (labels along ``axis``): 0 strictly, 1 broadly, 2 non."""
    same = np.all(obs == exe, axis=axis) & obs.any(axis=axis)
    meet = np.any(obs & exe, axis=axis)
    return np.where(same, 0, np.where(meet, 1, 2))


def _check_level(level: float) -> float:
    lv = check_positive(level, "level")
    if lv > 1:
        raise ValueError(f"level must lie in (0, 1], got {level!r}")
    return lv


def congruence_counts(
    recording: Any,
    classes: pd.DataFrame,
    *,
    by: str = "action",
    level: float = 0.5,
    n_shuffles: int = 1000,
    rng: np.random.Generator,
) -> pd.DataFrame:
    """Mirror units per congruence category against a state-matched null (Gallese 1996).

    A mirror unit's tuning over ``by`` (``'action'``: the teacher's action in observation,
    the produced action in execution; ``'behaviour'``) is its mean activity per label
    minus baseline, signed so that its modulation is positive; a label is *effective* when
    its response reaches ``level`` of the best. ``'strictly'`` congruent: the effective sets
    of observation and execution are identical; ``'broadly'``: they share a label;
    ``'non-congruent'``: disjoint (or either empty).

    The teacher's action is a function of the state, so a unit tuned to the state would
    look congruent. The null therefore permutes the observation labels among the steps of
    the same state bin (:func:`state_bins`), keeping what the state explains; the counts are
    given over all steps (``states='all'``) and over the steps of :func:`ambiguous_steps`
    alone (``states='ambiguous'``, where different words produce different actions).

    Returns
    -------
    pandas.DataFrame
        One row per (states, category): ``seed, by, states, category, count, fraction,
        null_mean, null_low, null_high`` (2.5 and 97.5 percentiles of the count),
        ``p_greater`` (``(1 + #null >= count) / (1 + n_shuffles)``), ``n_units``,
        ``n_steps`` and ``n_shuffles``.
    """
    lv = _check_level(level)
    s = check_int(n_shuffles, "n_shuffles")
    check_rng(rng)
    check_choice(by, "tuning variable", TUNING_LABELS)
    _check_recording(recording, [OBSERVATION, EXECUTION, EXECUTION_MOTOR, BASELINE])
    c = _check_classes(classes, ["unit", "cls", "observation_increment_change", "execution_change"])
    c = c[c["cls"] == "mirror"].sort_values("unit")
    units = c["unit"].to_numpy(np.int64)
    trials = recording.trials
    choices = TUNING_LABELS[by]
    if by == "action":
        obs_labels = trials["action"].astype(str).to_numpy().astype(object)
        exe_labels = produced_actions(recording)
    else:
        obs_labels = exe_labels = trials["behaviour"].astype(str).to_numpy().astype(object)
    base = np.asarray(recording.arrays[BASELINE], np.float64)[:, units].mean(axis=0)
    obs_sign = np.where(c["observation_increment_change"].to_numpy() < 0, -1.0, 1.0)
    exe_sign = np.where(c["execution_change"].to_numpy() < 0, -1.0, 1.0)
    obs_v = np.asarray(recording.arrays[OBSERVATION], np.float64)[:, units]
    exe_v = np.asarray(recording.arrays[EXECUTION], np.float64)[:, units]
    bins = state_bins(trials)
    codes = {label: i for i, label in enumerate(choices)}
    rows = []
    ambiguous = ambiguous_steps(trials, bins)
    for states, mask in (("all", np.ones(len(trials), bool)), ("ambiguous", ambiguous)):
        exe_t = _tuning(exe_v[mask], exe_labels[mask], choices, base, exe_sign)
        e_exe = effective_sets(exe_t, lv)
        obs_codes = np.array([codes[x] for x in obs_labels[mask]], dtype=np.int64)
        draws = np.stack(
            [obs_codes] + [permute_within(obs_codes, bins[mask], rng) for _ in range(s)]
        )
        onehot = (draws[:, None, :] == np.arange(len(choices))[None, :, None]).astype(np.float32)
        with np.errstate(invalid="ignore", divide="ignore"):
            t = (onehot @ obs_v[mask].astype(np.float32)) / onehot.sum(axis=2, keepdims=True)
        t = (t - base.astype(np.float32)) * obs_sign.astype(np.float32)  # (1 + s, L, n)
        top = np.where(np.isnan(t), -np.inf, t).max(axis=1, keepdims=True)
        e_obs = (np.where(np.isnan(t), -np.inf, t) >= lv * top) & (top > 0)
        cats = _categories(e_obs, np.broadcast_to(e_exe, e_obs.shape), axis=1)  # (1 + s, n)
        tallies = (cats[..., None] == np.arange(3)).sum(axis=1)
        observed, null = tallies[0], tallies[1:]
        for i, name in enumerate(CONGRUENCE):
            dist = null[:, i]
            rows.append(
                {
                    "seed": np.int64(getattr(recording, "seed", 0)),
                    "by": by,
                    "states": states,
                    "category": name,
                    "count": int(observed[i]),
                    "fraction": observed[i] / len(units) if len(units) else np.nan,
                    "null_mean": float(dist.mean()),
                    "null_low": float(np.quantile(dist, 0.025)),
                    "null_high": float(np.quantile(dist, 0.975)),
                    "p_greater": float((1 + np.sum(dist >= observed[i])) / (1 + s)),
                    "n_units": len(units),
                    "n_steps": int(mask.sum()),
                    "n_shuffles": s,
                }
            )
    return pd.DataFrame(rows)


# -- the paper's claims about F5 ----------------------------------------------------------------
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


def rf_enrichment(classes: pd.DataFrame, cls: str = "canonical") -> pd.DataFrame:
    """Are units of class ``cls`` enriched in the union of the motor fields?

    Per seed (field definitions), the 2 x 2 table of modulated units: ``cls`` vs the other
    modulated classes, inside vs outside any motor unit's receptive field (column
    ``in_motor_rf``, see :func:`classify_units`' ``motor_rf``); Fisher's exact test
    (one-sided, enrichment) and the odds ratio (Haldane-corrected when a cell is 0).

    Returns columns ``seed, cls, a`` (cls in RF), ``b`` (cls outside), ``c`` (others in RF),
    ``d`` (others outside), ``odds_ratio``, ``p_value``, ``frac_cls_in_rf`` (``a / (a +
    b)``), ``frac_other_in_rf`` (``c / (c + d)``) and ``frac_rf_is_cls`` (``a / (a + c)``).
    """
    check_choice(cls, "class", CLASSES[:4])
    c = _check_classes(classes, ["seed", "definition", "cls", "in_motor_rf"])
    c = c[c["definition"] == "field"]
    rows = []
    for seed, g in c.groupby("seed", sort=True):
        g = g[g["cls"] != "unmodulated"]
        target, inside = (g["cls"] == cls).to_numpy(), g["in_motor_rf"].to_numpy(bool)
        a, b = int(np.sum(target & inside)), int(np.sum(target & ~inside))
        cc, d = int(np.sum(~target & inside)), int(np.sum(~target & ~inside))
        table = [[a, b], [cc, d]]
        rows.append(
            {
                "seed": seed,
                "cls": cls,
                "a": a,
                "b": b,
                "c": cc,
                "d": d,
                "odds_ratio": odds_ratio(table),
                "p_value": float(stats.fisher_exact(table, alternative="greater").pvalue),
                "frac_cls_in_rf": a / (a + b) if a + b else np.nan,
                "frac_other_in_rf": cc / (cc + d) if cc + d else np.nan,
                "frac_rf_is_cls": a / (a + cc) if a + cc else np.nan,
            }
        )
    return pd.DataFrame(rows)
