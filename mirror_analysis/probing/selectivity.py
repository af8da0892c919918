"""Selectivity maps of the HM area (F5) and the SOM area (F6), and the SOM's bindings.

Per unit and condition of a :class:`~mirror_analysis.probing.probes.Recording`:

- :func:`unit_selectivity`: the preferred behaviour (word) and preferred motor unit (action),
  a preference index on baseline-subtracted mean responses, and the eta-squared of a one-way
  ANOVA by label with its F test and Benjamini-Hochberg q-value. The ANOVA runs on trial
  means, as a single-unit tuning analysis does: one value per episode for the behaviour, one
  value per (episode, action) for the action, never on the autocorrelated steps. HM
  responses are the activations (``HM.r`` in observation and vision only, ``HM.r2`` in
  execution); SOM responses the graded activation ``-distance``.
- :func:`som_preferences`: the usual SOM labelling by winner hits (a unit's wins per label),
  with the purity of each unit's wins.
- :func:`som_quality`: quantisation and topographic error (Kohonen 2001; Kiviluoto 1996) of
  the SOM inputs the trials produce in each condition.
- :func:`winner_stability`: how the SOM winner and the action change when the instruction is
  removed from the performance input.
- :func:`behaviour_purity_test` and :func:`action_topography`: the quantities of the paper's
  statements that SOM units establish different behaviour-specific bindings and that their
  motor fields change gradually along the sheet (Fig. 4b), each against a permutation null
  (one seed; the test over seeds is the claims registry's, :mod:`mirror_analysis.stats.claims`).

Action labels: in the recognition conditions (observation, vision only) the teacher's action
of the step (what is seen); in the performance conditions (execution, language only, null)
the produced action, ``argmax`` of ``('<condition>', 'motor.output')``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd
from scipy import stats

from mirror_analysis._threads import single_blas_thread
from mirror_analysis._validation import (
    as_float_array,
    check_choice,
    check_int,
    check_rng,
    check_table,
)
from mirror_analysis.model.encoding import ACTIONS, WORDS, encode_vision, encode_word
from mirror_analysis.model.network import MirrorNetwork
from mirror_analysis.probing.probes import CONDITIONS, RECOGNITION_CONDITIONS, Recording

AREAS = ("HM", "SOM")
LABELS = ("behaviour", "action")
#: The recorded signal whose values are a unit's response, per area and condition.
RESPONSE_SIGNALS: dict[str, dict[str, str]] = {
    "HM": {
        "observation": "HM.r",
        "vision_only": "HM.r",
        "execution": "HM.r2",
        "language_only": "HM.r2",
    },
    "SOM": {c: "SOM.distance" for c in CONDITIONS if c != "null"},
}
#: The conditions of the maps (the brief's defaults).
DEFAULT_CONDITIONS: dict[str, tuple[str, ...]] = {
    "HM": ("observation", "vision_only", "execution"),
    "SOM": ("observation", "execution"),
}
#: Where the baseline of each area is recorded: every input silent.
BASELINE_SIGNALS = {"HM": ("null", "HM.r1"), "SOM": ("null", "SOM.distance")}


# -- what a recording offers ---------------------------------------------------------------
def _check_recording(recording: object) -> Recording:
    if not isinstance(recording, Recording):
        raise ValueError(f"recording must be a probes.Recording, got {type(recording)!r}")
    return recording


def _array(recording: Recording, condition: str, signal: str) -> np.ndarray:
    check_choice(condition, "condition", CONDITIONS)
    key = (condition, signal)
    if key not in recording.arrays:
        have = sorted({c for c, s in recording.arrays if s == signal})
        raise ValueError(
            f"the recording lacks {signal} in condition {condition!r}; it holds {signal} in "
            f"{have or 'no condition'} (record it with probes.record(..., conditions=...))"
        )
    return recording.arrays[key]


def responses(recording: Recording, area: str, condition: str) -> np.ndarray:
    """The units' responses ``(n_steps, n_units)`` (float64) of one area in one condition.

    HM: the activation (``HM.r`` in recognition, ``HM.r2`` in performance); SOM: the graded
    activation ``-distance`` (the nearer a unit's weights to the input, the stronger).
    """
    _check_recording(recording)
    check_choice(area, "area", AREAS)
    signals = RESPONSE_SIGNALS[area]
    check_choice(condition, f"condition for area {area}", tuple(signals))
    values = _array(recording, condition, signals[condition]).astype(np.float64)
    return -values if area == "SOM" else values


def baseline(recording: Recording, area: str) -> np.ndarray:
    """Each unit's response with every input silent (the ``null`` condition), ``(n_units,)``.

    HM: f(0) = 1/65 on every unit; SOM: ``-distance`` to the all-silent input.
    """
    _check_recording(recording)
    check_choice(area, "area", AREAS)
    condition, signal = BASELINE_SIGNALS[area]
    values = _array(recording, condition, signal).astype(np.float64).mean(axis=0)
    return -values if area == "SOM" else values


def step_labels(recording: Recording, condition: str, label: str) -> np.ndarray:
    """Each step's label: the behaviour (word), or the action of the step in ``condition``.

    Actions are the teacher's in recognition conditions and the produced ones (argmax of
    the motor output) in performance conditions.
    """
    _check_recording(recording)
    check_choice(label, "label", LABELS)
    check_choice(condition, "condition", CONDITIONS)
    if label == "behaviour":
        return recording.trials["behaviour"].astype(str).to_numpy()
    if condition in RECOGNITION_CONDITIONS:
        return recording.trials["action"].astype(str).to_numpy()
    motor = _array(recording, condition, "motor.output")
    return np.asarray(ACTIONS, dtype=object)[np.argmax(motor, axis=1)].astype(str)


def label_levels(label: str) -> tuple[str, ...]:
    """The possible values of a label, in canonical order (WORDS or ACTIONS)."""
    return WORDS if check_choice(label, "label", LABELS) == "behaviour" else ACTIONS


def _codes(values: np.ndarray, levels: Sequence[str]) -> np.ndarray:
    index = {v: i for i, v in enumerate(levels)}
    try:
        return np.fromiter((index[v] for v in values), dtype=np.int64, count=len(values))
    except KeyError as exc:
        raise ValueError(f"unknown label {exc.args[0]!r}; expected one of {tuple(levels)}") from exc


def episode_index(recording: Recording) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(index, episodes, behaviour)``: each step's episode index, the episode ids, and each
    episode's behaviour. Refuses episodes that mix behaviours (trials are single behaviours)."""
    trials = _check_recording(recording).trials
    ids, index = np.unique(trials["episode"].to_numpy(), return_inverse=True)
    behaviour = trials["behaviour"].astype(str).to_numpy()
    first = np.empty(len(ids), dtype=object)
    first[index[::-1]] = behaviour[::-1]
    mixed = ids[np.unique(index[behaviour != first[index]])]
    if len(mixed):
        raise ValueError(
            f"episodes {mixed[:5].tolist()} mix behaviours; each trial (episode) must be one "
            "behaviour"
        )
    return index, ids, first.astype(str)


def sheet_position(recording: Recording, area: str, n_units: int) -> tuple[np.ndarray, ...]:
    """``(unit, row, col)`` of every unit of an area's sheet."""
    signal = "HM.r" if area == "HM" else "SOM.distance"
    cols = recording.shapes.get(signal, (1, n_units))[1]
    unit = np.arange(n_units)
    return unit, unit // cols, unit % cols


# -- one-way ANOVA, vectorised over units ---------------------------------------------------
def anova_by_label(X: np.ndarray, codes: np.ndarray, n_levels: int) -> dict[str, np.ndarray | int]:
    """One-way ANOVA of every column of ``X`` by the groups ``codes`` (0 .. n_levels-1).

    Returns the per-level means ``(n_levels, n_units)`` (NaN for absent levels), counts,
    ``eta_squared`` = SS_between / SS_total, ``F``, ``p_value`` and the degrees of freedom.
    Columns without variance, or fewer than two levels present, give NaN statistics.
    """
    X = as_float_array(X, "X", shape=(None, None))
    codes = np.asarray(codes, dtype=np.int64)
    if codes.shape != (len(X),):
        raise ValueError(f"codes must have shape ({len(X)},), got {codes.shape}")
    onehot = np.zeros((len(X), n_levels))
    onehot[np.arange(len(X)), codes] = 1.0
    counts = onehot.sum(axis=0)
    present = counts > 0
    with np.errstate(invalid="ignore", divide="ignore"):
        means = (onehot.T @ X) / counts[:, None]
    means[~present] = np.nan
    grand = X.mean(axis=0)
    ss_total = ((X - grand) ** 2).sum(axis=0)
    ss_between = (counts[present, None] * (means[present] - grand) ** 2).sum(axis=0)
    k, n = int(present.sum()), len(X)
    df_b, df_w = k - 1, n - k
    nan = np.full(X.shape[1], np.nan)
    if df_b < 1 or df_w < 1:
        return {
            "means": means,
            "counts": counts,
            "eta_squared": nan,
            "F": nan,
            "p_value": nan,
            "df_between": df_b,
            "df_within": df_w,
        }
    ss_within = np.maximum(ss_total - ss_between, 0.0)
    scale = np.maximum(np.abs(X).max(axis=0), 1e-300)
    flat = ss_total <= (1e-12 * scale) ** 2 * n
    with np.errstate(invalid="ignore", divide="ignore"):
        eta = np.where(flat, np.nan, ss_between / np.where(flat, 1.0, ss_total))
        F = (ss_between / df_b) / (ss_within / df_w)
    F = np.where(flat, np.nan, F)
    p = np.where(np.isnan(F), np.nan, stats.f.sf(np.where(np.isnan(F), 0.0, F), df_b, df_w))
    return {
        "means": means,
        "counts": counts,
        "eta_squared": np.clip(eta, 0.0, 1.0),
        "F": F,
        "p_value": p,
        "df_between": df_b,
        "df_within": df_w,
    }


def preference(
    means: np.ndarray, base: np.ndarray, counts: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Preferred level, preference index and preferred response of every unit.

    ``means`` are the per-level means ``(n_levels, n_units)``, ``counts`` the observations
    per level (levels with none are left out). ``R_l = max(mean_l - baseline, 0)``; the
    preferred level is the one of the largest mean (first on ties);
    ``PI = (R_pref - mean_{l != pref} R_l) / (R_pref + mean_{l != pref} R_l)`` lies in [0, 1]
    (1: a response to one label only; 0: equal responses, or none above baseline; NaN with
    fewer than two levels present).
    """
    present = np.asarray(counts) > 0
    R = np.maximum(means - base[None, :], 0.0)
    filled = np.where(present[:, None], means, -np.inf)
    pref = np.argmax(filled, axis=0)
    r_pref = R[pref, np.arange(R.shape[1])]
    n_other = present.sum() - 1
    if n_other < 1:
        return pref, np.full(R.shape[1], np.nan), r_pref
    others = (np.where(present[:, None], R, 0.0).sum(axis=0) - r_pref) / n_other
    total = r_pref + others
    with np.errstate(invalid="ignore", divide="ignore"):
        index = np.where(total > 0, (r_pref - others) / np.where(total > 0, total, 1.0), 0.0)
    return pref, index, r_pref


def trial_means(X: np.ndarray, index: np.ndarray, n_groups: int) -> np.ndarray:
    """Mean of the rows of ``X`` per group ``index`` (0 .. n_groups-1), ``(n_groups, n_units)``.

    Every group must hold at least one row.
    """
    X = np.asarray(X, dtype=np.float64)
    index = np.asarray(index, dtype=np.int64)
    counts = np.bincount(index, minlength=n_groups)
    if counts.size != n_groups or np.any(counts == 0):
        raise ValueError(
            f"every one of the {n_groups} groups needs at least one step; group indices must "
            f"lie in 0..{n_groups - 1}"
        )
    order = np.argsort(index, kind="stable")
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    return np.add.reduceat(X[order], starts, axis=0) / counts[:, None]


def episode_label_means(
    X: np.ndarray, episode: np.ndarray, codes: np.ndarray, n_levels: int
) -> tuple[np.ndarray, np.ndarray]:
    """Each episode's mean response per label, the unit of the action ANOVA.

    Parameters
    ----------
    X
        Responses ``(n_steps, n_units)``.
    episode
        Each step's episode index (:func:`episode_index`).
    codes
        Each step's label code (0 .. n_levels-1).
    n_levels
        Number of possible labels.

    Returns
    -------
    (means, cell_codes)
        ``(n_cells, n_units)``: one row per (episode, label) pair that occurs, the mean over
        its steps; and each row's label code. A label that an episode shows for 30 steps and
        one it shows for 2 weigh alike, as trials do in a tuning analysis.
    """
    episode = np.asarray(episode, dtype=np.int64)
    codes = np.asarray(codes, dtype=np.int64)
    if episode.shape != codes.shape or episode.shape != (len(X),):
        raise ValueError(
            f"episode and codes must have one entry per step ({len(X)}), got shapes "
            f"{episode.shape} and {codes.shape}"
        )
    cells, inverse = np.unique(episode * n_levels + codes, return_inverse=True)
    return trial_means(X, inverse.ravel(), cells.size), cells % n_levels


def _bh(p: np.ndarray) -> np.ndarray:
    """Benjamini-Hochberg q-values of the finite entries of ``p`` (NaN stays NaN)."""
    q = np.full(p.shape, np.nan)
    ok = np.isfinite(p)
    if ok.any():
        q[ok] = stats.false_discovery_control(p[ok], method="bh")
    return q


@single_blas_thread
def unit_selectivity(
    recording: Recording,
    area: str = "HM",
    conditions: Sequence[str] | None = None,
    labels: Sequence[str] = LABELS,
) -> pd.DataFrame:
    """Preferred label, preference index and eta-squared of every unit, per condition.

    Parameters
    ----------
    recording
        A recording holding the area's responses in ``conditions`` and the ``null``
        condition (the baseline); performance conditions also need ``motor.output``.
    area
        ``'HM'`` (activations) or ``'SOM'`` (graded activation ``-distance``).
    conditions
        Default: HM observation, vision only and execution; SOM observation and execution.
    labels
        ``'behaviour'`` and/or ``'action'``.

    Returns
    -------
    pandas.DataFrame
        One row per (unit, condition, label): ``seed, area, unit, row, col, condition, label,
        preferred, preference_index, response, eta_squared, F, p_value, q_value, df_between,
        df_within, n``. The ANOVA runs on trial means, not on steps (the steps of one
        episode are autocorrelated, so a step-level F test would count them as independent
        replicates): behaviour over the episodes (each episode's mean response; an episode
        is one behaviour), action over the (episode, action) cells (each episode's mean
        response while it shows or produces that action; :func:`episode_label_means`).
        ``n`` is the number of those means. ``response`` is the preferred label's
        baseline-subtracted mean (of those means); ``q_value`` the Benjamini-Hochberg q over
        the area's units within (condition, label).
    """
    _check_recording(recording)
    check_choice(area, "area", AREAS)
    conditions = list(DEFAULT_CONDITIONS[area] if conditions is None else conditions)
    if not conditions:
        raise ValueError(f"no condition given; expected some of {tuple(RESPONSE_SIGNALS[area])}")
    labels = list(labels)
    if not labels:
        raise ValueError(f"no label given; expected some of {LABELS}")
    for label in labels:
        check_choice(label, "label", LABELS)
    base = baseline(recording, area)
    ep_index, _, ep_behaviour = episode_index(recording)
    n_episodes = ep_behaviour.size
    parts = []
    for condition in conditions:
        X = responses(recording, area, condition)
        if X.shape[1] != base.size:
            raise ValueError(
                f"{area} responses in {condition!r} have {X.shape[1]} units, the baseline "
                f"{base.size}"
            )
        unit, row, col = sheet_position(recording, area, X.shape[1])
        for label in labels:
            levels = label_levels(label)
            if label == "behaviour":
                data = trial_means(X, ep_index, n_episodes)
                codes = _codes(ep_behaviour, levels)
            else:
                step_codes = _codes(step_labels(recording, condition, label), levels)
                data, codes = episode_label_means(X, ep_index, step_codes, len(levels))
            res = anova_by_label(data, codes, len(levels))
            pref, index, r_pref = preference(res["means"], base, res["counts"])
            parts.append(
                pd.DataFrame(
                    {
                        "seed": np.int32(recording.seed),
                        "area": area,
                        "unit": unit.astype(np.int32),
                        "row": row.astype(np.int16),
                        "col": col.astype(np.int16),
                        "condition": condition,
                        "label": label,
                        "preferred": np.asarray(levels, dtype=object)[pref],
                        "preference_index": index,
                        "response": r_pref,
                        "eta_squared": res["eta_squared"],
                        "F": res["F"],
                        "p_value": res["p_value"],
                        "q_value": _bh(res["p_value"]),
                        "df_between": np.int32(res["df_between"]),
                        "df_within": np.int32(res["df_within"]),
                        "n": np.int32(len(data)),
                    }
                )
            )
    return pd.concat(parts, ignore_index=True)


# -- the SOM: winner hits -------------------------------------------------------------------
def _winners(recording: Recording, condition: str) -> np.ndarray:
    return _array(recording, condition, "SOM.winner")[:, 0].astype(np.int64)


def _n_som_units(recording: Recording) -> int:
    for (_, signal), arr in recording.arrays.items():
        if signal == "SOM.distance":
            return arr.shape[1]
    rows, cols = recording.shapes.get("SOM.distance", (0, 0))
    if rows * cols == 0:
        raise ValueError("the recording holds no SOM.distance, so the SOM's size is unknown")
    return rows * cols


def win_counts(winners: np.ndarray, codes: np.ndarray, n_units: int, n_levels: int) -> np.ndarray:
    """Wins of every unit per label ``(n_units, n_levels)``."""
    flat = np.bincount(winners * n_levels + codes, minlength=n_units * n_levels)
    return flat.reshape(n_units, n_levels)


def _hit_labelling(counts: np.ndarray, levels: Sequence[str]) -> dict[str, np.ndarray]:
    total = counts.sum(axis=1)
    used = total > 0
    pref = np.argmax(counts, axis=1)
    n_pref = counts[np.arange(len(counts)), pref]
    others = (total - n_pref) / max(len(levels) - 1, 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        purity = np.where(used, n_pref / np.where(used, total, 1), np.nan)
        index = np.where(used, (n_pref - others) / np.where(used, n_pref + others, 1), np.nan)
    preferred = np.where(used, np.asarray(levels, dtype=object)[pref], None)
    return {"preferred": preferred, "purity": purity, "index": index}


def som_preferences(recording: Recording, condition: str = "execution") -> pd.DataFrame:
    """The usual SOM labelling: each unit's wins per behaviour and per action.

    Parameters
    ----------
    recording
        A recording holding ``SOM.winner`` in ``condition`` (and ``motor.output`` if it is a
        performance condition).
    condition
        Any recorded condition (default ``'execution'``).

    Returns
    -------
    pandas.DataFrame
        One row per SOM unit: ``seed, unit, row, col, condition, n_wins, wins_<word>...,
        preferred_behaviour, behaviour_purity, behaviour_index, wins_<action>...,
        preferred_action, action_purity, action_index``. The preferred label is the one with
        the most wins (first in WORDS/ACTIONS order on ties); purity is the fraction of the
        unit's wins from it; the index is ``(n_pref - mean n_others) / (n_pref + mean
        n_others)``. Units that never win have no preferred label and NaN purity.
    """
    _check_recording(recording)
    check_choice(condition, "condition", CONDITIONS)
    winners = _winners(recording, condition)
    n_units = _n_som_units(recording)
    unit, row, col = sheet_position(recording, "SOM", n_units)
    out = pd.DataFrame(
        {
            "seed": np.int32(recording.seed),
            "unit": unit.astype(np.int32),
            "row": row.astype(np.int16),
            "col": col.astype(np.int16),
            "condition": condition,
            "n_wins": np.bincount(winners, minlength=n_units).astype(np.int32),
        }
    )
    for label, name in (("behaviour", "behaviour"), ("action", "action")):
        levels = label_levels(label)
        counts = win_counts(
            winners, _codes(step_labels(recording, condition, label), levels), n_units, len(levels)
        )
        for i, level in enumerate(levels):
            out[f"wins_{level}"] = counts[:, i].astype(np.int32)
        lab = _hit_labelling(counts, levels)
        out[f"preferred_{name}"] = lab["preferred"]
        out[f"{name}_purity"] = lab["purity"]
        out[f"{name}_index"] = lab["index"]
    return out


# -- the SOM: map quality and the role of language -------------------------------------------
def _check_network(net: object, recording: Recording) -> MirrorNetwork:
    if not isinstance(net, MirrorNetwork):
        raise ValueError(f"net must be a MirrorNetwork, got {type(net)!r}")
    lay = net.layout
    for (condition, signal), arr in recording.arrays.items():
        want = {
            "HM.r": lay.n_hidden,
            "HM.r1": lay.n_hidden,
            "HM.r2": lay.n_hidden,
            "SOM.distance": net.som.n_units,
        }.get(signal)
        if want is not None and arr.shape[1] != want:
            raise ValueError(
                f"the recording's {signal} in {condition!r} has {arr.shape[1]} units, but the "
                f"network has {want}: record this network"
            )
    return net


def som_inputs(net: MirrorNetwork, recording: Recording, condition: str) -> np.ndarray:
    """The SOM inputs ``i = [language, r]`` the trials produced in ``condition``.

    Observation and vision only: ``[0, r]``; execution and language only: ``[word, r1]``;
    null: ``[0, r1]``; ``'training'`` (not a recording condition): ``[word, r]`` with ``r`` of
    the observation, the input distribution the SOM was trained on.
    """
    _check_recording(recording)
    _check_network(net, recording)
    check_choice(condition, "condition", (*CONDITIONS, "training"))
    n = len(recording.trials)
    word = encode_word(list(recording.trials["behaviour"].astype(str)), net.config.codes)
    zeros = np.zeros((n, net.layout.n_language))
    if condition == "training":
        language, r = word, _array(recording, "observation", "HM.r")
    elif condition in RECOGNITION_CONDITIONS:
        language, r = zeros, _array(recording, condition, "HM.r")
    else:
        language = word if condition in ("execution", "language_only") else zeros
        r = _array(recording, condition, "HM.r1")
    return np.concatenate([language, r.astype(np.float64)], axis=1)


@single_blas_thread
def som_quality(
    net: MirrorNetwork,
    recording: Recording,
    conditions: Sequence[str] = ("training", "observation", "vision_only", "execution"),
) -> pd.DataFrame:
    """Quantisation and topographic error of the SOM on the trials' inputs per condition.

    Returns
    -------
    pandas.DataFrame
        One row per condition: ``seed, condition, quantisation_error, qe_language, qe_hidden,
        topographic_error, n_steps, n_winners``. ``quantisation_error`` is the mean distance
        of each input to its winner (Kohonen 2001); ``qe_language`` and ``qe_hidden`` the
        mean distance of the language and the HM part of the input to the winner's weights
        of that part; ``topographic_error`` the fraction of inputs whose best and second-best
        units are not grid neighbours (8-neighbourhood; Kiviluoto 1996); ``n_winners`` the
        number of distinct winners.
    """
    _check_recording(recording)
    _check_network(net, recording)
    conditions = list(conditions)
    if not conditions:
        raise ValueError(f"no condition given; expected some of {(*CONDITIONS, 'training')}")
    lay, W = net.layout, net.som.W.astype(np.float64)
    rows = []
    for condition in conditions:
        inputs = som_inputs(net, recording, condition)
        winner = np.argmin(net.som.distances(inputs), axis=1)
        d_lang = np.linalg.norm(W[winner, lay.language] - inputs[:, lay.language], axis=1)
        d_hid = np.linalg.norm(W[winner, lay.hidden] - inputs[:, lay.hidden], axis=1)
        rows.append(
            {
                "seed": recording.seed,
                "condition": condition,
                "quantisation_error": net.som.quantisation_error(inputs),
                "qe_language": float(d_lang.mean()),
                "qe_hidden": float(d_hid.mean()),
                "topographic_error": net.som.topographic_error(inputs),
                "n_steps": len(inputs),
                "n_winners": int(np.unique(winner).size),
            }
        )
    return pd.DataFrame(rows)


STABILITY_MEASURES = (
    "same_winner",
    "same_preferred_behaviour",
    "instructed_preferred",
    "same_action",
)


@single_blas_thread
def winner_stability(net: MirrorNetwork, recording: Recording) -> pd.DataFrame:
    """What the instruction decides: execution with the word vs with a zero language code.

    For every execution step, the SOM winner and the action with the word (as recorded) are
    compared with those of ``net.perform(vision, zeros)``.

    Returns
    -------
    pandas.DataFrame
        Long form, one row per (behaviour or ``'all'``, measure): ``seed, behaviour, measure,
        value, n_steps``. Measures: ``same_winner`` (fraction of identical winners),
        ``same_preferred_behaviour`` (fraction whose winner without language has the same
        preferred behaviour, by execution hits, as the winner with it; a winner that never
        wins in execution has none and counts as a change), ``instructed_preferred`` (fraction
        whose winner without language prefers the instructed behaviour) and ``same_action``.
    """
    _check_recording(recording)
    _check_network(net, recording)
    trials = recording.trials
    with_word = _winners(recording, "execution")
    action_word = step_labels(recording, "execution", "action")
    vision = encode_vision(
        trials["vision_x"].to_numpy(float),
        trials["vision_y"].to_numpy(float),
        trials["vision_phi"].to_numpy(float),
        net.config.codes,
    )
    silent = net.perform(vision, np.zeros((len(trials), net.layout.n_language)))
    without = np.asarray(silent.som_winner, dtype=np.int64)
    preferred = som_preferences(recording, "execution")["preferred_behaviour"].to_numpy()
    behaviour = trials["behaviour"].astype(str).to_numpy()
    pref_with, pref_without = preferred[with_word], preferred[without]
    labelled = pd.notna(pref_without)
    measures = {
        "same_winner": with_word == without,
        "same_preferred_behaviour": labelled & (pref_without == pref_with),
        "instructed_preferred": labelled & (pref_without == behaviour),
        "same_action": np.asarray(silent.action).astype(str) == action_word,
    }
    rows = []
    for group in (*WORDS, "all"):
        mask = np.ones(len(trials), bool) if group == "all" else behaviour == group
        if not mask.any():
            continue
        for name, hit in measures.items():
            rows.append((recording.seed, group, name, float(hit[mask].mean()), int(mask.sum())))
    return pd.DataFrame(rows, columns=["seed", "behaviour", "measure", "value", "n_steps"])


# -- the SOM statements, one seed against a permutation null ---------------------------
def _permutation_summary(observed: float, null: np.ndarray) -> dict[str, float]:
    sd = float(null.std(ddof=1)) if null.size > 1 else float("nan")
    return {
        "observed": float(observed),
        "null_mean": float(null.mean()),
        "null_sd": sd,
        "null_q95": float(np.quantile(null, 0.95)),
        "p_value": float((1 + np.sum(null >= observed - 1e-12)) / (1 + null.size)),
        "z": float((observed - null.mean()) / sd) if sd > 0 else float("nan"),
        "n_permutations": int(null.size),
    }


def behaviour_purity_test(
    recording: Recording,
    condition: str = "execution",
    *,
    n_permutations: int = 1000,
    rng: np.random.Generator,
) -> pd.DataFrame:
    """Are SOM units behaviour-selective? Mean behaviour purity of the used units vs a null.

    The null permutes the behaviour labels between episodes (trials), keeping every episode's
    steps together: a unit that wins only within one episode is pure under the null too, so
    only pooling wins across the episodes of one behaviour counts as selectivity.

    Returns
    -------
    pandas.DataFrame
        One row: ``seed, condition, n_used_units, observed, null_mean, null_sd, null_q95,
        p_value, z, n_permutations``; ``p = (1 + #{null >= observed}) / (1 + n_permutations)``.
    """
    _check_recording(recording)
    check_int(n_permutations, "n_permutations")
    check_rng(rng)
    winners = _winners(recording, condition)
    n_units, L = _n_som_units(recording), len(WORDS)
    ep_index, _, ep_behaviour = episode_index(recording)
    ep_codes = _codes(ep_behaviour, WORDS)
    counts = win_counts(winners, ep_codes[ep_index], n_units, L)
    used = counts.sum(axis=1) > 0
    observed = float(np.mean(counts[used].max(axis=1) / counts[used].sum(axis=1)))
    null = np.empty(n_permutations)
    block = max(1, 2_000_000 // max(len(winners), 1))
    for start in range(0, n_permutations, block):
        m = min(block, n_permutations - start)
        perm = rng.permuted(np.tile(ep_codes, (m, 1)), axis=1)[:, ep_index]
        flat = (np.arange(m)[:, None] * n_units + winners[None, :]) * L + perm
        c = np.bincount(flat.ravel(), minlength=m * n_units * L).reshape(m, n_units, L)
        c = c[:, used]
        null[start : start + m] = (c.max(axis=2) / c.sum(axis=2)).mean(axis=1)
    row = {"seed": recording.seed, "condition": condition, "n_used_units": int(used.sum())}
    row.update(_permutation_summary(observed, null))
    return pd.DataFrame([row])


def neighbour_pairs(row: np.ndarray, col: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs ``(i, j)``, ``i < j``, of units that are grid neighbours (8-neighbourhood)."""
    row, col = np.asarray(row), np.asarray(col)
    cheb = np.maximum(np.abs(row[:, None] - row[None, :]), np.abs(col[:, None] - col[None, :]))
    i, j = np.nonzero(np.triu(cheb == 1, k=1))
    return i, j


def action_topography(
    preferences: pd.DataFrame,
    *,
    label: str = "preferred_action",
    stratify: str | None = "preferred_behaviour",
    n_permutations: int = 1000,
    rng: np.random.Generator,
) -> pd.DataFrame:
    """Do neighbouring SOM units share their preferred action more often than chance?

    Neighbour agreement (a join-count statistic): among pairs of labelled grid neighbours
    (8-neighbourhood), the fraction with the same ``label``. The null permutes the labels
    among the labelled units, within strata of ``stratify`` (default: units of the same
    preferred behaviour, so the behaviour partition of the map alone cannot create
    agreement); ``stratify=None`` permutes over the whole map.

    Parameters
    ----------
    preferences
        :func:`som_preferences` of one seed and condition.

    Returns
    -------
    pandas.DataFrame
        One row for all labelled units and one per preferred behaviour (pairs within it):
        ``seed, condition, units, n_units, n_pairs, observed, null_mean, null_sd, null_q95,
        p_value, z, n_permutations``. With fewer than two labelled units, one row ``'all'``
        whose statistics are NaN.
    """
    need = ["seed", "condition", "row", "col", label] + ([stratify] if stratify else [])
    check_table(preferences, need, "preferences")
    if preferences["seed"].nunique() != 1 or preferences["condition"].nunique() != 1:
        raise ValueError("preferences must hold one seed and one condition")
    check_int(n_permutations, "n_permutations")
    check_rng(rng)
    rows = preferences[preferences[label].notna()].reset_index(drop=True)
    seed, condition = int(preferences["seed"].iloc[0]), str(preferences["condition"].iloc[0])
    if len(rows) < 2:  # a map that uses one unit has no topography to measure
        nan = float("nan")
        return pd.DataFrame(
            [
                {
                    "seed": seed,
                    "condition": condition,
                    "units": "all",
                    "n_units": len(rows),
                    "n_pairs": 0,
                    **dict.fromkeys(("observed", "null_mean", "null_sd", "null_q95"), nan),
                    "p_value": nan,
                    "z": nan,
                    "n_permutations": n_permutations,
                }
            ]
        )
    values = rows[label].astype(str).to_numpy()
    strata = rows[stratify].astype(str).to_numpy() if stratify else np.zeros(len(rows), dtype=str)
    i, j = neighbour_pairs(rows["row"].to_numpy(), rows["col"].to_numpy())
    perms = np.tile(np.arange(len(rows)), (n_permutations, 1))
    for s in np.unique(strata):
        idx = np.flatnonzero(strata == s)
        perms[:, idx] = idx[rng.permuted(np.tile(np.arange(idx.size), (n_permutations, 1)), axis=1)]
    permuted = values[perms]
    behaviour = (
        rows["preferred_behaviour"].astype(str).to_numpy()
        if ("preferred_behaviour" in rows)
        else np.full(len(rows), "all")
    )
    out = []
    for subset in ("all", *WORDS):
        keep = (
            np.ones(i.size, bool)
            if subset == "all"
            else ((behaviour[i] == subset) & (behaviour[j] == subset))
        )
        n_units = len(rows) if subset == "all" else int(np.sum(behaviour == subset))
        if not keep.any():
            continue
        ii, jj = i[keep], j[keep]
        observed = float(np.mean(values[ii] == values[jj]))
        null = np.mean(permuted[:, ii] == permuted[:, jj], axis=1)
        row = {
            "seed": seed,
            "condition": condition,
            "units": subset,
            "n_units": n_units,
            "n_pairs": int(keep.sum()),
        }
        row.update(_permutation_summary(observed, null))
        out.append(row)
    return pd.DataFrame(out)
