"""Failure mode 2 of the one-step architecture: the HM's language bias is the same everywhere.

In the one-step HM (:class:`~mirror_analysis.reproduction.onestep.OneStepHM`) a word's
bottom-up drive onto the hidden units, ``W_bu[:, language] @ word``, is one fixed vector
whatever the situation: :func:`language_bias` measures its size and its effect on the motor
output, :func:`word_motor_effect` the effect of each word on any model's motor output, and
:func:`language_bias_summary` how situation-dependent that effect is.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from mirror_analysis._validation import as_batch, as_float_array
from mirror_analysis.model.encoding import ACTIONS, WORDS, encode_word
from mirror_analysis.model.layout import N_LANGUAGE
from mirror_analysis.reproduction.onestep import OneStepHM


def language_bias(
    model_hm: OneStepHM, vision_codes: np.ndarray, words: tuple[str, ...] = WORDS
) -> pd.DataFrame:
    """The word's bottom-up drive on the one-step HM and what it does, state by state.

    For each state ``s`` and word ``w``: the word drive ``W_bu[:, language] @ w`` (one
    fixed vector per word, identical in every state), the vision drive
    ``W_bu[:, vision] @ v_s`` (the motor input is absent during performance), and the
    change the word makes against no word (language input 0): in the hidden code,
    ``|r(w, v_s) - r(0, v_s)|``, and in the motor output.

    Returns
    -------
    pandas.DataFrame
        Long form, one row per (state, word): ``state, word, word_drive, vision_drive``
        (L2 norms), ``drive_ratio`` (word / vision), ``r_change``, ``motor_change`` (L2),
        ``motor_change_<unit>`` (the signed change of each motor unit) and ``action``.
        Summarise across states with :func:`language_bias_summary`.
    """
    if not isinstance(model_hm, OneStepHM):
        raise ValueError(f"model_hm must be a OneStepHM, got {type(model_hm)!r}")
    v, _ = as_batch(vision_codes, "vision", model_hm.layout.n_vision)
    lay = model_hm.layout
    W = model_hm.hm.W_bu.astype(np.float64)
    vision_drive = np.linalg.norm(v @ W[:, lay.vision].T, axis=1)
    base = model_hm.perform(v, np.zeros((len(v), lay.n_language)))
    parts = []
    for w in words:
        code = encode_word(w, model_hm.config.codes)
        word_drive = float(np.linalg.norm(W[:, lay.language] @ code))
        perf = model_hm.perform(v, [w] * len(v))
        dm = np.asarray(perf.motor) - np.asarray(base.motor)
        part = pd.DataFrame(
            {
                "state": np.arange(len(v)),
                "word": w,
                "word_drive": word_drive,
                "vision_drive": vision_drive,
                "drive_ratio": word_drive / np.maximum(vision_drive, 1e-300),
                "r_change": np.linalg.norm(np.asarray(perf.hm_r) - np.asarray(base.hm_r), axis=1),
                "motor_change": np.linalg.norm(dm, axis=1),
                "action": np.asarray(perf.action).astype(str),
            }
        )
        for k, unit in enumerate(ACTIONS):
            part[f"motor_change_{unit}"] = dm[:, k]
        parts.append(part)
    return pd.concat(parts, ignore_index=True)


def word_motor_effect(
    model: Any, vision_codes: np.ndarray, words: tuple[str, ...] = WORDS
) -> pd.DataFrame:
    """The signed change of the motor output that each word causes, against no word.

    Works for any model whose ``perform`` accepts language codes (zeros = no word):
    :class:`~mirror_analysis.model.network.MirrorNetwork`,
    :class:`~mirror_analysis.reproduction.onestep.OneStepHM`,
    :class:`~mirror_analysis.reproduction.onestep.OneStepSOM`. Returns one row per (state, word)
    with ``motor_change`` (L2) and ``motor_change_<unit>``.
    """
    v = as_float_array(vision_codes, "vision_codes")
    if v.ndim != 2 or len(v) == 0:
        raise ValueError(f"vision_codes must have shape (n, n_vision) with n >= 1, got {v.shape}")
    base = np.asarray(model.perform(v, np.zeros((len(v), N_LANGUAGE))).motor, dtype=np.float64)
    parts = []
    for w in words:
        if w not in WORDS:
            raise ValueError(f"unknown word {w!r}; expected one of {WORDS}")
        dm = np.asarray(model.perform(v, [w] * len(v)).motor, dtype=np.float64) - base
        part = pd.DataFrame(
            {"state": np.arange(len(v)), "word": w, "motor_change": np.linalg.norm(dm, axis=1)}
        )
        for k, unit in enumerate(ACTIONS):
            part[f"motor_change_{unit}"] = dm[:, k]
        parts.append(part)
    return pd.concat(parts, ignore_index=True)


def language_bias_summary(effect: pd.DataFrame) -> pd.DataFrame:
    """How situation-dependent a word's effect on the motor output is, per word.

    ``effect`` is :func:`language_bias` or :func:`word_motor_effect` output. Per word:
    ``motor_change_mean`` and ``motor_change_sd`` (across states), ``direction_consistency``
    (mean cosine between each state's motor-change vector and the mean change vector: 1
    means the word pushes the motor units the same way in every situation, the paper's
    failure mode) and, where present, ``drive_ratio_mean``.
    """
    unit_cols = [f"motor_change_{u}" for u in ACTIONS]
    missing = [c for c in ["word", "motor_change", *unit_cols] if c not in effect.columns]
    if missing:
        raise ValueError(f"effect lacks columns {missing}; it has {list(effect.columns)}")
    if len(effect) == 0:
        raise ValueError("effect has no rows")
    rows = []
    for word, group in effect.groupby("word", sort=False):
        dm = group[unit_cols].to_numpy(np.float64)
        mean = dm.mean(axis=0)
        norms = np.linalg.norm(dm, axis=1) * np.linalg.norm(mean)
        ok = norms > 0
        cos = (dm[ok] @ mean) / norms[ok]
        row = {
            "word": word,
            "n_states": len(group),
            "motor_change_mean": float(group["motor_change"].mean()),
            "motor_change_sd": float(group["motor_change"].std(ddof=1)) if len(group) > 1 else 0.0,
            "direction_consistency": float(cos.mean()) if ok.any() else float("nan"),
        }
        if "drive_ratio" in group:
            row["drive_ratio_mean"] = float(group["drive_ratio"].mean())
        rows.append(row)
    return pd.DataFrame(rows)
