"""Congruence of mirror units: do observation and execution share a unit's effective labels?

A mirror unit's tuning in observation and in execution (over the teacher's or the produced
action, or over the behaviour) gives each an *effective set* of labels
(:func:`effective_sets`); the units are counted as strictly, broadly or not congruent
(Gallese et al. 1996) against a state-matched null that permutes the observation labels
among the steps of one bin of the robot state (:func:`state_bins`, :func:`permute_within`),
over all steps and over the steps where the action is not a function of the state
(:func:`ambiguous_steps`): :func:`congruence_counts`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from mirror_analysis._validation import (
    check_choice,
    check_int,
    check_positive,
    check_rng,
    check_table,
)
from mirror_analysis.model.encoding import ACTIONS, WORDS
from mirror_analysis.probing.units.classes import _check_classes
from mirror_analysis.probing.units.modulation import (
    BASELINE,
    EXECUTION,
    EXECUTION_MOTOR,
    OBSERVATION,
    _check_recording,
    label_tuning,
    produced_actions,
)

#: Congruence categories of mirror units (Gallese et al. 1996).
CONGRUENCE = ("strictly", "broadly", "non-congruent")
#: What mirror units are tuned over: teacher/produced motor actions, or behaviours (words).
TUNING_LABELS = {"action": ACTIONS, "behaviour": WORDS}
#: Bins per state variable (x, y, phi; quantile bins) of the state-matched null.
STATE_BINS = 4


# -- the state-matched null ------------------------------------------------------------------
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


# -- effective sets and categories -------------------------------------------------------------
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


# -- the counts against the null ----------------------------------------------------------------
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
