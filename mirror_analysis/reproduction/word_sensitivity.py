"""Word sensitivity (paper section 2.1): does the motor output change with the word alone?

:func:`word_sensitivity` performs every word in the same fixed visual states and compares the
actions and motor activations.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from mirror_analysis._validation import as_float_array
from mirror_analysis.model.encoding import WORDS


def word_sensitivity(
    model: Any, vision_codes: np.ndarray, words: Sequence[str] = WORDS
) -> pd.DataFrame:
    """Does the motor output change with the word in a fixed visual state?

    Parameters
    ----------
    model
        Anything with ``perform(vision_codes, words)`` returning ``.motor`` ``(n, 4)`` and
        ``.action`` ``(n,)``.
    vision_codes
        ``(n, n_vision)`` vision codes, one fixed state per row.
    words
        At least two distinct words of ``WORDS``.

    Returns
    -------
    pandas.DataFrame
        One row per state: ``state``, ``action_<word>`` for every word, ``n_actions``
        (distinct actions over the words), ``differs`` (``n_actions > 1``) and
        ``motor_distance``: the mean over word pairs of the L2 distance between the motor
        activation vectors.
    """
    words = list(words)
    if len(set(words)) < 2:
        raise ValueError(f"word_sensitivity needs at least two distinct words, got {words}")
    for w in words:
        if w not in WORDS:
            raise ValueError(f"unknown word {w!r}; expected one of {WORDS}")
    v = as_float_array(vision_codes, "vision_codes")
    if v.ndim != 2 or len(v) == 0:
        raise ValueError(f"vision_codes must have shape (n, n_vision) with n >= 1, got {v.shape}")
    motor, actions = {}, {}
    for w in words:
        perf = model.perform(v, [w] * len(v))
        motor[w] = np.atleast_2d(np.asarray(perf.motor, dtype=np.float64))
        actions[w] = np.asarray(perf.action, dtype=object).astype(str).reshape(len(v))
    out = pd.DataFrame({"state": np.arange(len(v))})
    for w in words:
        out[f"action_{w}"] = actions[w]
    stacked = np.stack([actions[w] for w in words], axis=1)
    out["n_actions"] = [len(set(row)) for row in stacked]
    out["differs"] = out["n_actions"] > 1
    pairs = list(itertools.combinations(words, 2))
    dist = np.mean([np.linalg.norm(motor[a] - motor[b], axis=1) for a, b in pairs], axis=0)
    out["motor_distance"] = dist
    return out
