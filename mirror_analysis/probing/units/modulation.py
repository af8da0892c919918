"""How HM ("F5") units respond in each tested condition: signed-rank tests of the change.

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

Here: the tested conditions and their references (:data:`CONDITION_TESTS`), the checks of a
recording, the per-unit statistics (:func:`episode_means`, :func:`modulation`,
:func:`label_tuning`, :func:`produced_actions`, :func:`overlap_index`) and the cell tests of
every unit (:func:`cell_modulation`). The classes built on them are in
:mod:`mirror_analysis.probing.units.classes`.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd
from scipy import stats

from mirror_analysis._validation import check_choice
from mirror_analysis.model.encoding import ACTIONS, WORDS
from mirror_analysis.stats.summary import benjamini_hochberg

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


# -- every unit in every behaviour x action cell ------------------------------------------------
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
