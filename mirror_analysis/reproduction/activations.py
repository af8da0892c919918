"""The activation sequences of Figs. 5 and 6: every area's activity step by step.

:func:`activation_frames` recognises (Fig. 5) or performs (Fig. 6) demonstration steps with a
hierarchy and returns each area's activations with its sheet shape, the input of
``plots.plot_activation_sequence``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from mirror_analysis._validation import check_table
from mirror_analysis.model.encoding import ACTIONS, WORDS, encode_motor
from mirror_analysis.reproduction.states import (
    STATE_COLUMNS,
    _check_values,
    _codes_of,
    _vision_codes,
)


def activation_frames(
    net: Any, demonstrations: pd.DataFrame, mode: str = "recognition", *, som_sigma: float = 1.0
) -> tuple[dict[str, np.ndarray], dict[str, tuple[int, int]]]:
    """Per-step activations of every area (input of ``plots.plot_activation_sequence``).

    Parameters
    ----------
    net
        A :class:`~mirror_analysis.model.network.MirrorNetwork`.
    demonstrations
        The steps to show, in order (e.g. ten steps of one 'go' episode).
    mode
        ``'recognition'`` (Fig. 5: rows HM, SOM, language = the winner's language weights)
        or ``'performance'`` (Fig. 6: rows HM step 1, SOM, HM step 2, motor), with the
        instruction taken from the ``behaviour`` column.
    som_sigma
        The SOM row shows the Gaussian ``T`` of this width around the winner (the winner
        alone would be a single dark pixel).

    Returns
    -------
    (frames, shapes)
        Area name -> ``(n_steps, n_units)`` and area name -> sheet shape.
    """
    if mode not in ("recognition", "performance"):
        raise ValueError(f"unknown mode {mode!r}; expected 'recognition' or 'performance'")
    cols = ["behaviour", *STATE_COLUMNS, "action"]
    demonstrations = check_table(demonstrations, cols, "demonstrations")
    _check_values(demonstrations["behaviour"], "behaviour", WORDS)
    _check_values(demonstrations["action"], "action", ACTIONS)
    codes = _codes_of(net)
    vision = _vision_codes(net, demonstrations)
    hm_shape, som_shape = tuple(net.hm.grid_shape), tuple(net.som.grid_shape)
    if mode == "recognition":
        rec = net.recognise(vision, encode_motor(list(demonstrations["action"]), codes))
        som = np.stack([net.som.neighbourhood(int(k), som_sigma) for k in rec.som_winner])
        frames = {"HM": np.asarray(rec.hm_r), "SOM": som, "language": np.asarray(rec.language)}
        shapes = {"HM": hm_shape, "SOM": som_shape, "language": (4, 20)}
        return frames, shapes
    perf = net.perform(vision, list(demonstrations["behaviour"].astype(str)))
    som = np.stack([net.som.neighbourhood(int(k), som_sigma) for k in perf.som_winner])
    frames = {
        "HM step 1": np.asarray(perf.hm_r1),
        "SOM": som,
        "HM step 2": np.asarray(perf.hm_r2),
        "motor": np.asarray(perf.motor),
    }
    shapes = {"HM step 1": hm_shape, "SOM": som_shape, "HM step 2": hm_shape, "motor": (1, 4)}
    return frames, shapes
