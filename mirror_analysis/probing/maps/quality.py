"""The SOM (F6) on the inputs the trials give it: map quality and the role of language.

- :func:`som_inputs`: the SOM inputs ``[language, r]`` the trials produce in a condition;
- :func:`som_quality`: quantisation and topographic error (Kohonen 2001; Kiviluoto 1996) of
  those inputs in each condition;
- :func:`winner_stability`: how the SOM winner and the action change when the instruction is
  removed from the performance input.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from mirror_analysis._threads import single_blas_thread
from mirror_analysis._validation import check_choice
from mirror_analysis.model.encoding import WORDS, encode_vision, encode_word
from mirror_analysis.model.network import MirrorNetwork
from mirror_analysis.probing.maps.bindings import _winners, som_preferences
from mirror_analysis.probing.probes import CONDITIONS, RECOGNITION_CONDITIONS, Recording
from mirror_analysis.probing.responses import _array, _check_recording, step_labels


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
